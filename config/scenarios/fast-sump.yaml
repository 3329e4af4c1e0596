# paper-sump.yaml twenty times faster, with alarm floats and a storm, for the demo
# (scripts/demo --sump) where abcd runs in real time against abcd-plant. The pit fills towards
# z = 265 mm with the pump off (it starts above the band); at 40 s the inflow grows (z = 290 mm: 7.11 V holds y*), and
# from 70 s to 85 s a storm brings more than the pump can take out (z = 350 mm), so the level
# rises over the high float (wet at 257 mm), which runs the pump at full speed until the
# storm has passed. The low float (dry below 195 mm) stops a pump that would run the pit dry.
name: fast-sump
duration: 120
duty: empty
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
  high: {w: 255, h: 2}
  low: {w: 200, h: 5}
plant:
  model: first-order
  T: 2.7
  k: 8.09
  z: 265
  y0: 252
events:
  - {t: 40, z: 290}
  - {t: 70, z: 350}
  - {t: 85, z: 290}
power: {idle_W: 70, rated_W: 180, exponent: 3}
