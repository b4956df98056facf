#!/usr/bin/env bash
# Peak memory of `reproduce` at 20 seeds against 5 seeds (issue 29's
# "memory flat in the seed count"): both made from the published default
# and beyond-the-paper runs (imported with --resume-from, nothing trained), each measured with
# `/usr/bin/time -v` (maximum resident set size), the second run of each
# measured (the first imports). Prints both peaks and their ratio, and exits
# non-zero when 20 seeds take more than 1.25 times the memory of 5.
#
#   scripts/memory-check.sh [WORK_DIR]     # about 2 minutes warm
#
# Uses the built `reproduce` (cargo build --bins first); WORK_DIR defaults to
# a fresh temporary folder.
set -euo pipefail
cd "$(dirname "$0")/.."
target=$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
bin="$target/debug/reproduce"
[ -x "$bin" ] || { echo "memory-check: no $bin (run cargo build --bins first)" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "memory-check: needs GNU time at /usr/bin/time" >&2; exit 2; }
work=${1:-$(mktemp -d)}
declare -A peak
for seeds in 5 20; do
    out="$work/s$seeds"
    mkdir -p "$out"
    # The first run imports the published runs and writes every output; the
    # second finds them all on disk, as a resumed or repeated reproduce does.
    "$bin" --seeds "$seeds" --resume-from analysis/runs/defaults --resume-from analysis/runs/beyond --out-dir "$out/analysis" \
        --recordings-dir "$out/rec" --threads 1 > "$out.import.log" 2>&1
    /usr/bin/time -v "$bin" --seeds "$seeds" --out-dir "$out/analysis" --recordings-dir "$out/rec" \
        --threads 1 > "$out.log" 2> "$out.time"
    peak[$seeds]=$(awk '/Maximum resident/ {print $6}' "$out.time")
    echo "reproduce --seeds $seeds: $((peak[$seeds] / 1024)) MB peak resident"
done
python3 - "${peak[5]}" "${peak[20]}" <<'EOF'
import sys
five, twenty = (int(x) for x in sys.argv[1:])
ratio = twenty / five
print(f"20 seeds / 5 seeds: {ratio:.2f}x (target <= 1.25x, and under 400 MB)")
sys.exit(0 if ratio <= 1.25 and twenty < 400 * 1024 else 1)
EOF
