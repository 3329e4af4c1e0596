# A storm on the pit of sump-pit.yaml: for an hour (2000-5600 s) 1.2 mm/s flows in, more than
# the pump's 1.0 mm/s at full speed, so no controller can keep the level in the band. The
# pit has alarm floats: high at 265 mm (wet above 266), where the pump is forced to full
# speed whatever the controller thinks, and low at 200 mm (dry below 199), where it is
# stopped. After the storm the inflow is 0.4 mm/s again and the level comes back down.
name: sump-storm
duration: 10000
duty: empty
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
  low: {w: 200, h: 1}
  high: {w: 265, h: 1}
plant:
  model: tank
  inflow: 0.4
  max_outflow: 1.0
  y0: 230
events:
  - {t: 2000, inflow: 1.2}
  - {t: 5600, inflow: 0.4}
power: {idle_W: 70, rated_W: 180, exponent: 3}
