# A lift station with two pumps of one type, each on a CiA 401 module of its own on can0:
# node 3 has the control floats (inputs 1 and 2), the high-level float (input 3), pump P1's
# drive on analog output 1 and its fault relay on input 5; node 4 has pump P2's drive on
# analog output 1 and its fault relay on input 6. The duty alternates by run hours; the
# other pump assists in a storm and takes over when the duty pump trips or its module is
# lost. Copy it to /etc/abcd/abcd.yaml and set what differs on site (docs/configuration.md,
# "Pump stations"; docs/operations.md, "A station of two or more pumps").
interface: can0
log_level: info
loops:
  - name: pit
    node_id: 3
    duty: empty
    # What holds the pit while abcd cannot: the duty pump at a speed above the average
    # inflow, the other pump standing still.
    safe_output: 7
    alarms:
      high: {output: 10}   # the high float wet: every healthy pump at full speed
    pump_protection:
      max_starts_per_hour: 12   # for the station as a whole
      restart_delay_s: 20       # after a power return, a random wait up to this
    station:
      alternation: run-hours
      alternate_every: 12       # run hours of the duty pump
      assist_delay_s: 60
      exercise_after_h: 72      # a pump idle for three days runs for two minutes
      exercise_s: 120
      max_starts_per_hour: 8    # per pump
      pumps:
        - {name: P1, min_effective: 2, fault: {bit: 4}}
        - {name: P2, node: 4, fault: {bit: 5}}
