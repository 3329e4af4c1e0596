# paper-tank.yaml twenty times faster (T = 2.7 s instead of 54 s, the disturbance at 40 s
# instead of 800 s): the same experiment in minutes instead of an hour, for the vcan tests
# and the demo, where abcd runs in real time against abcd-plant.
name: fast-tank
duration: 90
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: first-order
  T: 2.7
  k: 8.09
  z: 192.05
  y0: 200
events:
  - {t: 40, z: 172.05}
power: {idle_W: 70, rated_W: 180, exponent: 3}
