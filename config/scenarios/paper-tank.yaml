# The seed paper's laboratory (section 5): a storage tank with a variable-speed pump, two
# float switches at 217.5 mm and 247.5 mm with 2.5 mm hysteresis, 0-10 V pump input, a
# 50-minute run with the tank's outflow increased at 800 s.
#
# The lab plant is identified here as the first-order model T·y' = -y + k·u + z with
# T = 54 s, k = 8.09 mm/V, z = 192.05 mm: it gives the seed's timings (about 50 s per
# half-cycle at full range, 0.5·t_p near 100 s, μ* = 5 V). The larger outflow lowers z by
# 20 mm, which takes the level out of the band and forces a relearn.
name: paper-tank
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
  # The seed's run starts with 10 V until the upper switch: the level began below the band.
  y0: 200
events:
  - {t: 800, z: 172.05}
power: {idle_W: 70, rated_W: 180, exponent: 3}
