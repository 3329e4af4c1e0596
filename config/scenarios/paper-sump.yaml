# The seed's tank turned into a sump (duty: empty): the same pump, switches and dynamics,
# but the pump takes the liquid out, T·y' = -y - k·u + z, with z = 265 mm the level the pit
# would reach with the pump off. Holding y* = 232.5 mm needs μ* = (265 - 232.5)/8.09 = 4.02 V.
# The pit starts full (both switches wet). At 800 s the inflow grows: z rises by 25 mm, the
# level climbs past the upper switch, and holding y* needs 7.11 V.
name: paper-sump
duration: 3000
duty: empty
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: first-order
  T: 54
  k: 8.09
  z: 265
  y0: 260
events:
  - {t: 800, z: 290}
power: {idle_W: 70, rated_W: 180, exponent: 3}
