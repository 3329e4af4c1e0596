# abcd-bridge: abcd's state to MQTT and, when allowed, commands back (docs/bridge.md).
interface: can0
# abcd's loops in the order of its configuration (the loop index on the bus), by name.
loops:
  - {name: tank}
mqtt:
  host: localhost
  port: 1883
  # username: abcd
  # password: secret
  # ca_file: /etc/ssl/certs/broker-ca.pem   # TLS, the broker checked against this CA
  base_topic: abcd
  discovery_prefix: homeassistant   # empty: no Home Assistant discovery
  commands: false                   # true: MQTT may set the mode, relearn and clear faults
