# A lift-station pit (duty: empty, model: tank): sewage flows in whatever the level, y' =
# q_in - q_out(u), an integrating plant, and the pump moves nothing at or below 2 V, which
# nobody configured. Six quiet hours at 0.3 mm/s (the learnt model must hold them without
# one exit from constant output), then a day's pattern of inflow steps, night to morning
# peak. Shows: the pit is identified as integrating with its dead input (not first-order
# with an invented T), and each step is answered by correcting μ* from how the level drifted
# to a switch, without learning again from the full range.
name: lift-station-pit
duration: 100000
duty: empty
actuator: {min: 0, max: 10}
switches:
  lower: {w: 310, h: 10}
  upper: {w: 890, h: 10}
plant:
  model: tank
  inflow: 0.3
  max_outflow: 1.0
  dead_input: 2.0
  y0: 600
events:
  - {t: 21600, inflow: 0.12}
  - {t: 28800, inflow: 0.55}
  - {t: 39600, inflow: 0.3}
  - {t: 61200, inflow: 0.42}
  - {t: 72000, inflow: 0.2}
power: {idle_W: 70, rated_W: 180, exponent: 3}
