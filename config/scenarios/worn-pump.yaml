# The pit of sump-pit.yaml (0.4 mm/s in, the pump removes up to 1.0 mm/s at 10 V) whose pump
# wears: at 3000 s it moves 20 % less at every speed (max_outflow 0.8 mm/s), at 6000 s the
# inflow rises to 0.5 mm/s. What it shows: the capacity warning names the worn pump once the
# level has left the band and the loop has learnt again, and the inflow step that follows is
# not taken for another pump change (docs/algorithm.md, "Flows from the learned model").
name: worn-pump
duration: 12000
duty: empty
actuator: {min: 0, max: 10}
switches:
  lower: {w: 217.5, h: 2.5}
  upper: {w: 247.5, h: 2.5}
plant:
  model: tank
  inflow: 0.4
  max_outflow: 1.0
  y0: 230
events:
  - {t: 3000, max_outflow: 0.8}
  - {t: 6000, inflow: 0.5}
power: {idle_W: 70, rated_W: 180, exponent: 3}
