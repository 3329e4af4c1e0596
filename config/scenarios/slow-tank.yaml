# The seed's tank slowed to a time constant of three hours (T = 10800 s instead of 54 s, all
# else equal), with the seed's outflow step after two days. What it shows: waits that scale
# with T (settling, identification, the half-cycle deadlines) never keep the level out of the
# band longer than the envelope's bound (abcd-sim config/scenarios/slow-tank.yaml).
name: slow-tank
duration: 864000
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: first-order
  T: 10800
  k: 8.09
  z: 192.05
  y0: 200
events:
  - {t: 172800, z: 172.05}
power: {idle_W: 70, rated_W: 180, exponent: 3}
