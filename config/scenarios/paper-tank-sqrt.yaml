# The seed's laboratory with a physical tank instead of the first-order model: outflow by
# Torricelli's law through an outlet at 192.05 mm and a pump that moves nothing below 1 V.
# The coefficients make the tank linearised at y* = 232.5 mm hold there with 5 V and have a
# local time constant of 54 s, like paper-tank.yaml; away from y* it is not first order,
# which is the plant-model mismatch the seed saw ("a slight offset to y*"). At 800 s the
# outflow valve opens 36 % further, which takes the level below the band.
name: paper-tank-sqrt
duration: 3000
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: tank
  outlet_level: 192.05
  outflow_coefficient: 0.2356
  max_inflow: 3.37
  dead_input: 1.0
  y0: 200
events:
  - {t: 800, outflow_coefficient: 0.32}
power: {idle_W: 70, rated_W: 180, exponent: 3}
