# The seed's tank with demand that steps again while the last step is being learnt: the
# outflow rises at 800 s, again at 1000 s, falls at 1900 s and rises at 2050 s. What it
# shows: a re-identification that a second step cuts short keeps the model it started from,
# and the level stays in the band as on-off control keeps it
# (abcd-sim config/scenarios/consecutive-steps.yaml).
name: consecutive-steps
duration: 6000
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
  - {t: 800, z: 180.05}
  - {t: 1000, z: 170.05}
  - {t: 1900, z: 185.05}
  - {t: 2050, z: 176.05}
power: {idle_W: 70, rated_W: 180, exponent: 3}
