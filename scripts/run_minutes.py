#!/usr/bin/env python3
"""Wall minutes per run of a published set, per experiment and unit.

    python3 scripts/run_minutes.py analysis/runs/switch4.runs.csv.xz

Reads the set's `seconds` column (each run's wall time as trained, beside
whatever else the machine ran) and its configuration's iterations, and
prints, per experiment and unit, the runs' minimum, median and maximum
minutes and the iterations per second those imply.
"""
import csv
import lzma
import json
import statistics
import sys


def main(path: str) -> None:
    csv.field_size_limit(sys.maxsize)
    cells: dict[tuple[str, str], list[tuple[float, int]]] = {}
    with lzma.open(path, "rt", newline="") as f:
        for row in csv.DictReader(f):
            iterations = json.loads(row["key"])["train"]["iterations"]
            cells.setdefault((row["experiment"], row["unit"]), []).append((float(row["seconds"]), iterations))
    print("| experiment | unit | runs | minutes (min, median, max) | iterations/s (median run) |")
    print("|---|---|---|---|---|")
    for (experiment, unit), runs in sorted(cells.items()):
        minutes = sorted(s / 60 for s, _ in runs)
        median = statistics.median(minutes)
        rate = runs[0][1] / (median * 60)
        print(f"| {experiment} | {unit} | {len(runs)} | {minutes[0]:.1f}, {median:.1f}, {minutes[-1]:.1f} | {rate:.0f} |")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: run_minutes.py SET.runs.csv.xz")
    main(sys.argv[1])
