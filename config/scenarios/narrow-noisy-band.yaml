# The seed's tank (paper-tank.yaml) held in a narrow band by noisy switches: the band is
# 1.4 mm (231.8-233.2 mm), each switch has 0.2 mm hysteresis, and the level at which a
# switch changes state jitters by 0.05 mm (σ) from one switching to the next. A half-cycle
# at full range lasts about 2 s, so its curvature, which is all that tells the time constant
# (54 s) apart from an integrator, is 2 % of it: the size of the noise. At 1500 s the
# outflow grows and takes the level out of the band.
name: narrow-noisy-band
duration: 3000
actuator: {min: 0, max: 10}
switches:
  lower: {w: 232.0, h: 0.2}
  upper: {w: 233.0, h: 0.2}
noise: {level_std: 0.05, seed: 1}
plant:
  model: first-order
  T: 54
  k: 8.09
  z: 192.05
  y0: 200
events:
  - {t: 1500, z: 182.05}
power: {idle_W: 70, rated_W: 180, exponent: 3}
