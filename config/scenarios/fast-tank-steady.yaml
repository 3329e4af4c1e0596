# fast-tank.yaml without its disturbance, for as long as anyone watches: the plant that the
# vcan tests, the benchmarks, the power-cut and the systemd tests run abcd against.
name: fast-tank-steady
duration: 100000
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
power: {idle_W: 70, rated_W: 180, exponent: 3}
