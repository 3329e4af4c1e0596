# paper-tank.yaml with waves at the upper float: from 1500 s, when the controller holds a
# constant output, the upper switch's report flips every 0.2 s for 30 s, faster than
# debounce_s (0.5 s) and with the pump's output unchanged in between.
name: float-chatter
duration: 3000
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: first-order
  T: 54
  k: 8.09
  z: 192.05
  y0: 200
events:
  - {t: 1500, chatter: {switch: upper, period_s: 0.2, for_s: 30}}
power: {idle_W: 70, rated_W: 180, exponent: 3}
