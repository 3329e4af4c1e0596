# paper-sump.yaml with alarm floats, and a lower float that sticks wet at 1500 s (hung up on
# its cable). At 1600 s the inflow falls (z = 220 mm): under the learned 4.02 V the pit drains
# past the lower switch, which goes on saying wet, down to the low alarm float. The float's
# contradiction puts the loop at its safe output (the pump stops), the pit fills over the low
# float again, and the float diagnosis names the lower float stuck.
name: stuck-float
duration: 3000
duty: empty
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
  high: {w: 255, h: 2}
  low: {w: 200, h: 5}
plant:
  model: first-order
  T: 54
  k: 8.09
  z: 265
  y0: 260
events:
  - {t: 1500, stuck: lower}
  - {t: 1600, z: 220}
power: {idle_W: 70, rated_W: 180, exponent: 3}
