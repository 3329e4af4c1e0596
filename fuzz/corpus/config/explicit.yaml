interface: can0
loops:
  - name: a
    signals:
      lower: {id: 0x200, start_bit: 7, byte_order: motorola, invert: true}
      upper: {id: 0x200, start_bit: 6, byte_order: motorola}
      pump: {id: 0x1ABC0001, length: 16, factor: 0.01}
  - {name: b, node_id: 2, controller: {kappa: 1.2, rejection: gain}, pump_protection: {max_starts_per_hour: 6}}
