# A lift station with two pumps (duty empty, model tank: an integrating pit). p2 moves 15 %
# less than p1 at full speed and nothing at or below 2 V; nobody configured either. A day of
# sewage inflow, night to morning peak, and a one-hour storm that one pump cannot hold but
# two can. The duty alternates every 3 run hours. Shows: each pump learns once, at its first
# duty; every later alternation holds the other pump's μ* at once (0 relearns after a change
# of pump); the second pump assists only in the storm; a tripped pump hands over at once.
name: two-pump-lift-station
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
  y0: 600
station:
  alternation: run-hours
  alternate_every: 3
  assist_delay_s: 90
  pumps:
    - {name: p1, capacity: 1.0}
    - {name: p2, capacity: 0.85, dead_input: 2.0, min_effective: 2.0}
events:
  - {t: 21600, inflow: 0.12}
  - {t: 28800, inflow: 0.55}
  - {t: 39600, inflow: 0.3}
  - {t: 50400, inflow: 1.4}
  - {t: 54000, inflow: 0.42}
  - {t: 72000, inflow: 0.2}
power: {idle_W: 70, rated_W: 180, exponent: 3}
