#!/usr/bin/env python3
"""Compares two result folders (`<out>/analysis`) of the same sweep, as
`scripts/slurm-check.sh` needs: table4.md and claims.md (with each folder's
own path, which they name, replaced), every figure table byte for byte, and every run record (`data/runs/*/*.json`) field for field
except its wall time (`seconds`). Exits 1 naming every difference.

    python3 scripts/compare_runs.py A/analysis B/analysis
"""
import json
import sys
from pathlib import Path


def main(a: Path, b: Path) -> int:
    problems = []
    for name in ["table4.md", "claims.md"]:
        # They name the folder they were made from: compare with it replaced.
        ta = (a / name).read_text().replace(str(a), "<out>")
        tb = (b / name).read_text().replace(str(b), "<out>")
        if ta != tb:
            problems.append(f"{name} differs")
    tables_a = sorted(p.relative_to(a) for p in (a / "data").glob("*.csv"))
    tables_b = sorted(p.relative_to(b) for p in (b / "data").glob("*.csv"))
    if tables_a != tables_b:
        problems.append(f"figure tables differ in name: {tables_a} vs {tables_b}")
    for t in tables_a:
        if (b / t).exists() and (a / t).read_bytes() != (b / t).read_bytes():
            problems.append(f"{t} differs")
    records_a = sorted(p.relative_to(a) for p in (a / "data" / "runs").glob("*/*.json"))
    records_b = sorted(p.relative_to(b) for p in (b / "data" / "runs").glob("*/*.json"))
    if records_a != records_b:
        problems.append(f"run records differ in name ({len(records_a)} vs {len(records_b)})")
    for r in records_a:
        if not (b / r).exists():
            continue
        ra, rb = json.loads((a / r).read_text()), json.loads((b / r).read_text())
        ra.pop("seconds", None)
        rb.pop("seconds", None)
        if ra != rb:
            keys = sorted(k for k in set(ra) | set(rb) if ra.get(k) != rb.get(k))
            problems.append(f"{r} differs in {keys}")
    if not records_a:
        problems.append("no run records")
    for p in problems:
        print("DIFFERENT:", p)
    print(f"compared table4.md, claims.md, {len(tables_a)} figure tables and {len(records_a)} run records")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2])))
