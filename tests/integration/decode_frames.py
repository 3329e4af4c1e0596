#!/usr/bin/python3
"""Decodes a `candump -L` log through a DBC with canmatrix (a decoder abcd did not write) and
prints one JSON object per frame: {"name": frame name, "signals": {signal: physical value}}.

usage: decode_frames.py CANDUMP_LOG DBC
"""
import json
import sys

import canmatrix
import canmatrix.formats


def main(log_path, dbc_path):
    db = canmatrix.formats.loadp_flat(dbc_path)
    with open(log_path) as log:
        for line in log:
            parts = line.split()
            if len(parts) != 3 or "#" not in parts[2]:
                continue
            ident, data = parts[2].split("#", 1)
            arbitration = canmatrix.ArbitrationId(int(ident, 16), extended=len(ident) > 3)
            frame = db.frame_by_id(arbitration)
            if frame is None:
                print(json.dumps({"name": None, "id": ident}))
                continue
            values = frame.decode(bytes.fromhex(data))
            print(json.dumps({"name": frame.name,
                              "signals": {k: float(v.phys_value) for k, v in values.items()}}))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
