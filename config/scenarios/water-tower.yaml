# A water tower: a pump against the static head (nothing moves below 1 V) fills it, the town
# drains it through Torricelli's law, y' = q(u) - c*sqrt(y), with the usual two-peak day:
# night 0.5, morning peak 1.6 from 06:00, evening peak 1.5 from 17:00 (times the daytime
# demand c = 0.02). The band is a metre (9 to 10 m), the local time constant 2*sqrt(y)/c about
# 2.7 hours; three days and a night. What it shows: after each demand change the learning
# phases meet the level outside the band, and the envelope brings it back as on-off control
# would, where abcd used to hold a fixed output for hours (91 000 s out of the band, the level
# ten bands past a switch). abcd-sim config/scenarios/water-tower.yaml
name: water-tower
duration: 302400
actuator: {min: 0, max: 10}
switches:
  lower: {w: 9050, h: 50}
  upper: {w: 9950, h: 50}
plant:
  model: tank
  outflow_coefficient: 0.01
  max_inflow: 6.0
  dead_input: 1.0
  y0: 9500
events:
  - {t: 21600, outflow_coefficient: 0.0320}
  - {t: 32400, outflow_coefficient: 0.0200}
  - {t: 43200, outflow_coefficient: 0.0240}
  - {t: 50400, outflow_coefficient: 0.0180}
  - {t: 61200, outflow_coefficient: 0.0300}
  - {t: 75600, outflow_coefficient: 0.0180}
  - {t: 82800, outflow_coefficient: 0.0100}
  - {t: 86400, outflow_coefficient: 0.0100}
  - {t: 108000, outflow_coefficient: 0.0320}
  - {t: 118800, outflow_coefficient: 0.0200}
  - {t: 129600, outflow_coefficient: 0.0240}
  - {t: 136800, outflow_coefficient: 0.0180}
  - {t: 147600, outflow_coefficient: 0.0300}
  - {t: 162000, outflow_coefficient: 0.0180}
  - {t: 169200, outflow_coefficient: 0.0100}
  - {t: 172800, outflow_coefficient: 0.0100}
  - {t: 194400, outflow_coefficient: 0.0320}
  - {t: 205200, outflow_coefficient: 0.0200}
  - {t: 216000, outflow_coefficient: 0.0240}
  - {t: 223200, outflow_coefficient: 0.0180}
  - {t: 234000, outflow_coefficient: 0.0300}
  - {t: 248400, outflow_coefficient: 0.0180}
  - {t: 255600, outflow_coefficient: 0.0100}
power: {idle_W: 70, rated_W: 2000, exponent: 3}
pi: {tau_c_factor: 0.05, sample_time: 1}
