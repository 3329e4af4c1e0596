# A pit emptied by a pump whose outflow does not depend on the level (duty: empty, model:
# tank): y' = q_in - q_out(u), an integrating plant. 0.4 mm/s flows in; the pump removes up
# to 1.0 mm/s at 10 V, so holding the level needs 4 V. At 1500 s the inflow rises to
# 0.6 mm/s (6 V).
name: sump-pit
duration: 4000
duty: empty
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: tank
  inflow: 0.4
  max_outflow: 1.0
  y0: 230
events:
  - {t: 1500, inflow: 0.6}
power: {idle_W: 70, rated_W: 180, exponent: 3}
