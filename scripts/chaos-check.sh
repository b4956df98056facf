#!/usr/bin/env bash
# scripts/chaos-check.sh [SEED]
#
# Kills `reproduce --quick` at random and inside its writes, resumes it each
# time, and checks that the outputs of the final resume are those of an
# uninterrupted run (issue 29, item 3):
#   1. an uninterrupted `reproduce --quick` into a fresh folder (the reference;
#      its wall time T bounds the kill moments);
#   2. into another fresh folder, KILLS (default 6) runs each killed with
#      SIGKILL at a moment after its start drawn uniformly from
#      [0.3 s, T / KILLS) by a generator seeded with SEED (printed, so a
#      failure can be replayed), every run resuming what the one before
#      left; at least 5 kills must land in a running process;
#   3. two runs aborted inside a write by the fault hook (DISCO_FAULT,
#      off by default): one in the middle of an atomic write (part of the
#      file, a table, figure or record, in its temporary), one in a
#      recording's finish (the .rrd.partial whole, not moved into place);
#      the write's and the recording's numbers come from SEED too (which
#      file that is depends on the thread timing: a seed replays the kill
#      moments, not the exact state each kill finds);
#   4. a final resume to the end.
# Then every file of the two folders must be the same, byte for byte, but
# for the recordings (a resumed recording logs the runs it found on disk in
# bulk and those it trains point by point, so its chunks differ by design:
# they must exist under the same names) and the run records' `seconds` (each
# run's wall time): the records must be equal with it left out. No `.tmp` or
# `.partial` file may be left.
#
# Environment: DISCO_CHAOS_KILLS (default 6), DISCO_CHAOS_THREADS (default 2).
set -euo pipefail
seed=${1:-$(( $(date +%s) % 100000 ))}
kills=${DISCO_CHAOS_KILLS:-6}
threads=${DISCO_CHAOS_THREADS:-2}
here=$(cd "$(dirname "$0")/.." && pwd)
echo "chaos-check: seed $seed, $kills random kills, $threads threads (replay: scripts/chaos-check.sh $seed)"

bin=$(cd "$here" && cargo build -q --bin reproduce --message-format=json \
  | python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable"):
        print(m["executable"])' | tail -n 1)
[ -x "$bin" ] || { echo "chaos-check: could not build reproduce" >&2; exit 1; }

work=$(mktemp -d "${TMPDIR:-/tmp}/disco-chaos.XXXXXX")
# Kept on failure (its run logs say what happened), removed on success.
trap 'rc=$?; if [ $rc -eq 0 ]; then rm -rf "$work"; else echo "chaos-check: failed; the runs are in $work" >&2; fi' EXIT
ulimit -c 0  # an aborted run leaves no core file among the outputs
mkdir -p "$work/ref" "$work/chaos"
args=(--quick --threads "$threads" --out-dir out --recordings-dir recordings)
start=$(date +%s)

t0=$(date +%s.%N)
(cd "$work/ref" && "$bin" "${args[@]}" >run.log 2>&1) || { cat "$work/ref/run.log"; echo "chaos-check: the reference run failed" >&2; exit 1; }
t_ref=$(python3 -c "import time; print(f'{time.time() - $t0:.1f}')")
echo "chaos-check: uninterrupted run $t_ref s"

# Each run is killed U(0.3 s, T / KILLS) after its start, so the kills land
# while work is left (their sum is about T / 2) and every stage can be hit.
moments=$(python3 -c "import random; r = random.Random($seed); print(' '.join(f'{r.uniform(0.3, $t_ref / $kills):.2f}' for _ in range($kills)))")
landed=0
i=0
for m in $moments; do
  i=$((i + 1))
  (cd "$work/chaos" && exec "$bin" "${args[@]}" >>run.log 2>&1) &
  pid=$!
  sleep "$m"
  kill -9 "$pid" 2>/dev/null || true
  rc=0
  wait "$pid" 2>/dev/null || rc=$?
  case $rc in
    137) landed=$((landed + 1)); echo "chaos-check: kill $i of $kills at $m s" ;;
    0) echo "chaos-check: kill $i of $kills at $m s: the run had finished" ;;
    *) tail -n 30 "$work/chaos/run.log"; echo "chaos-check: run $i failed (exit $rc) before its kill" >&2; exit 1 ;;
  esac
done

need=$(( kills < 5 ? kills : 5 ))
[ "$landed" -ge "$need" ] || { echo "chaos-check: only $landed of the kills landed in a running process (need $need)" >&2; exit 1; }

# Inside a write: the fault hook aborts the process half-way through its
# K-th atomic write and in its J-th recording's finish (K in 1..25 and J in
# 1..8, from the seed: a resumed run makes more writes and recordings than
# that whatever the kills left).
faults=$(python3 -c "import random; r = random.Random($seed + 1); print(f'write:{r.randint(1, 25)} recording:{r.randint(1, 8)}')")
for fault in $faults; do
  rc=0
  # (The braces' redirection keeps bash's own "Aborted" line out of the log.)
  { (cd "$work/chaos" && DISCO_FAULT=$fault exec "$bin" "${args[@]}" >fault.log 2>&1) || rc=$?; } 2>/dev/null
  cat "$work/chaos/fault.log" >>"$work/chaos/run.log"
  rm -f "$work/chaos/fault.log"
  # 134: killed by SIGABRT, from the hook (its line names the event).
  if [ "$rc" -ne 134 ] || ! grep -q "DISCO_FAULT=$fault: aborting" "$work/chaos/run.log"; then
    tail -n 30 "$work/chaos/run.log"
    echo "chaos-check: DISCO_FAULT=$fault did not abort the run inside its write (exit $rc)" >&2
    exit 1
  fi
  echo "chaos-check: aborted inside a write (DISCO_FAULT=$fault)"
done
partials=$(find "$work/chaos" \( -name '*.tmp' -o -name '*.partial' \) | wc -l)
echo "chaos-check: $partials temporary and partial files left by the kills"

(cd "$work/chaos" && "$bin" "${args[@]}" >>run.log 2>&1) || { tail -n 30 "$work/chaos/run.log"; echo "chaos-check: the final resume failed" >&2; exit 1; }

python3 - "$work/ref" "$work/chaos" <<'PY'
import json, os, sys
ref, chaos = sys.argv[1], sys.argv[2]
def tree(root):
    out = {}
    for d, _, names in os.walk(root):
        for n in names:
            p = os.path.join(d, n)
            rel = os.path.relpath(p, root)
            if rel != "run.log":
                out[rel] = p
    return out
a, b = tree(ref), tree(chaos)
left = sorted(r for r in b if r.endswith(".tmp") or r.endswith(".partial"))
if left:
    sys.exit(f"chaos-check: left behind: {left}")
if sorted(a) != sorted(b):
    sys.exit(f"chaos-check: different files: only in the reference {sorted(set(a) - set(b))}, only after the kills {sorted(set(b) - set(a))}")
def record(p):
    r = json.load(open(p))
    r.pop("seconds", None)
    return r
compared = 0
for rel in sorted(a):
    if rel.endswith(".rrd"):
        if os.path.getsize(b[rel]) == 0:
            sys.exit(f"chaos-check: empty recording {rel}")
        continue
    x, y = open(a[rel], "rb").read(), open(b[rel], "rb").read()
    same = x == y
    if not same and "/data/runs/" in rel and rel.endswith(".json"):
        same = record(a[rel]) == record(b[rel])
    if not same:
        sys.exit(f"chaos-check: {rel} differs from the uninterrupted run's")
    compared += 1
print(f"chaos-check: {compared} outputs identical to the uninterrupted run's, {sum(r.endswith('.rrd') for r in a)} recordings present, nothing temporary left")
PY
echo "chaos-check: passed in $(( $(date +%s) - start )) s ($landed kills, 2 faults inside writes)"
