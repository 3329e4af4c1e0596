interface: can0
loops:
  - name: a
    node_id: 3
    safe_output: 1.5
    canopen:
      heartbeat_s: 0.25
      rpdo_deadline_s: 0.75
      communication_error: stopped
      vendor_id: 0x12E
      product_code: 0x191
      writes:
        - {index: 0x2000, subindex: 1, type: i32, value: -7, name: filter}
  - name: b
    signals:
      lower: {id: 0x183, start_bit: 4}
      upper: {id: 0x183, start_bit: 5}
      pump: {id: 0x303, start_bit: 16, length: 16}
    canopen: {node: 3, analog_output: 2, heartbeat_s: 0.25, rpdo_deadline_s: 0.75,
              communication_error: stopped, vendor_id: 0x12E, product_code: 0x191,
              writes: [{index: 0x2000, subindex: 1, type: i32, value: -7, name: filter}]}
