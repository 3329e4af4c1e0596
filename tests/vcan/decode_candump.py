#!/usr/bin/python3
"""Decodes a `candump -L` log through docs/abcd.dbc with canmatrix (a DBC decoder abcd did
not write) and checks it against the values abcd-plant logged in its CSV.

usage: decode_candump.py CANDUMP_LOG PLANT_CSV DBC
"""
import csv
import os
import sys

import canmatrix.formats

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "integration"))
from decode_frames import decoded_frames  # noqa: E402 (after the path it is found on)


def main(log_path, csv_path, dbc_path):
    db = canmatrix.formats.loadp_flat(dbc_path)
    decoded = {"LevelSwitches": [], "PumpSetpoint": [], "PlantLevel1": []}
    for _, frame, signals in decoded_frames(log_path, db):
        if frame is not None and frame.name in decoded:
            decoded[frame.name].append(signals)

    with open(csv_path) as f:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]

    failures = []
    levels = decoded["PlantLevel1"]
    if len(levels) < 20:
        failures.append(f"only {len(levels)} PlantLevel frames")
    logged_levels = sorted(r["y"] for r in rows)
    for entry in levels:
        if not any(abs(entry["Level"] - y) <= 0.0006 for y in logged_levels):
            failures.append(f"PlantLevel {entry['Level']} matches no logged level")
            break

    def transitions(states):
        out = []
        for s in states:
            if not out or out[-1] != s:
                out.append(s)
        return out

    seen = transitions([(int(d["LowerSwitch"]), int(d["UpperSwitch"]))
                        for d in decoded["LevelSwitches"]])
    logged = transitions([(int(r["s1"]), int(r["s2"])) for r in rows])
    if seen != logged:
        failures.append(f"switch states on the bus {seen} differ from the log {logged}")
    if len(seen) < 3:
        failures.append(f"the switches changed only {len(seen)} times")

    logged_inputs = {round(r["u"], 3) for r in rows}
    for entry in decoded["PumpSetpoint"]:
        if round(entry["PumpSetpoint"], 3) not in logged_inputs:
            failures.append(f"PumpSetpoint {entry['PumpSetpoint']} is not a logged input")
            break

    print(f"decoded {len(levels)} PlantLevel, {len(decoded['LevelSwitches'])} LevelSwitches and "
          f"{len(decoded['PumpSetpoint'])} PumpSetpoint frames through {dbc_path}; "
          f"switch sequence {seen}")
    for failure in failures:
        print("FAIL:", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
