# abcd's configuration (docs/configuration.md, "Daemon"). This default runs one tank whose
# float switches and pump are wired to a CiA 401 I/O module with node-ID 1 on can0.
interface: can0
log_level: info
loops:
  - name: tank
    node_id: 1
    actuator: {min: 0, max: 10}
    duty: fill         # empty: the pump lowers the level (a sump); then set safe_output
    safe_output: 0     # with care: pump off floods a sump (docs/operations.md)
