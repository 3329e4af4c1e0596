# A lift station (a waste-water or drainage pit) on a CiA 401 module with node-ID 3 on can0:
# the pump lowers the level (duty: empty), the two control floats on inputs 1 and 2, a
# high-level alarm float on input 3 and a dry-run float on input 4, the pump's drive on
# analog output 1 (0-10 V). Copy it to /etc/abcd/abcd.yaml and set what differs on site
# (docs/operations.md, "Filling or emptying" and "Alarm floats"; docs/configuration.md).
interface: can0
log_level: info
loops:
  - name: pit
    node_id: 3
    duty: empty
    # A submersible pump against a static head moves nothing below 2 V or so: say it, or
    # abcd finds it from the switching times.
    actuator: {min: 0, max: 10, min_effective: 2}
    # A pit must not fill while abcd cannot see it: a speed above the average inflow, one
    # the pump can run for hours. (safe_output: learned holds what held the level instead.)
    safe_output: 7
    alarms:
      high: {output: 10}   # the high float wet: full speed, whatever else wants
      low: {output: 0}     # the dry-run float dry: pump off
    pump_protection:
      max_starts_per_hour: 12   # the motor's rating; starts beyond it are refused
      min_run_time_s: 30
      max_run_time_s: 3600      # an hour at full speed without a break: no progress
    no_progress:
      action: stop              # a blocked or dry-running pump stops, is retried, then
      retry_after_s: 900        # locked out until clear-fault (AbcdCommand 4)
      max_tries: 3
    # A third-party module: name its EDS (docs/operations.md, "A module other than the
    # textbook one"). The textbook CiA 401 module needs none.
    # canopen: {eds: /etc/abcd/coupler.eds}
