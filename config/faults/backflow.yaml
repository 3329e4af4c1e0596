# paper-sump.yaml with a check valve that starts leaking at 160 s: 0.3 s after every stop the
# column in the rising main has run back and lifted the level by 10 mm, over the lower
# switch's 5 mm zone (the pump alone lets the level rise through it in 5.7 s). The learning cycles stop the pump at the lower switch (at 48 s and 154 s before
# the leak, at 271 s after it).
name: backflow
duration: 3000
duty: empty
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: first-order
  T: 54
  k: 8.09
  z: 265
  y0: 260
events:
  - {t: 160, backflow: {level: 10, after_s: 0.3}}
  - {t: 800, z: 290}
power: {idle_W: 70, rated_W: 180, exponent: 3}
