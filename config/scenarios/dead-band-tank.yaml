# The seed's laboratory tank with Torricelli outflow (paper-tank-sqrt.yaml) and a pump that,
# against its static head, moves nothing at or below 3 V. Nobody told the controller: the
# actuator has no min_effective. The pump needs about 4 V to hold the level. At 4000 s the
# outflow valve opens further, which takes the level below the band and needs about 4.3 V.
name: dead-band-tank
duration: 8000
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: tank
  outlet_level: 192.05
  outflow_coefficient: 0.2356
  max_inflow: 10.49
  dead_input: 3
  y0: 200
events:
  - {t: 4000, outflow_coefficient: 0.32}
power: {idle_W: 70, rated_W: 180, exponent: 3}
