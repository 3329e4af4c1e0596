#!/usr/bin/python3
"""Decodes a `candump -L` log through a DBC with canmatrix (a decoder abcd did not write) and
prints one JSON object per frame: {"name": frame name, "signals": {signal: physical value}}.

usage: decode_frames.py CANDUMP_LOG DBC
"""
import json
import sys

import canmatrix
import canmatrix.formats


def decoded_frames(log_path, db):
    """Each frame of a `candump -L` log: its identifier (hex text), its DBC frame (None when
    the DBC has none) and its signals' physical values."""
    with open(log_path) as log:
        for line in log:
            parts = line.split()
            if len(parts) != 3 or "#" not in parts[2]:
                continue
            ident, data = parts[2].split("#", 1)
            frame = db.frame_by_id(canmatrix.ArbitrationId(int(ident, 16), extended=len(ident) > 3))
            if frame is None:
                yield ident, None, {}
                continue
            values = frame.decode(bytes.fromhex(data))
            yield ident, frame, {k: float(v.phys_value) for k, v in values.items()}


def main(log_path, dbc_path):
    db = canmatrix.formats.loadp_flat(dbc_path)
    for ident, frame, signals in decoded_frames(log_path, db):
        if frame is None:
            print(json.dumps({"name": None, "id": ident}))
        else:
            print(json.dumps({"name": frame.name, "signals": signals}))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
