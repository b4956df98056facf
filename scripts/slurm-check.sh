#!/usr/bin/env bash
# A real Slurm for the book's job array: installs Debian's Slurm (slurm-wlm,
# munge) when missing, starts a one-node cluster on loopback, submits the
# sbatch job array of docs/src/sweeps.md *as written* (the block under "A Slurm job array",
# with `--quick` added, `--array=1-2`, and this machine's paths), waits,
# submits the book's final merge step, and checks that Table 4, the claims
# and every run record (less its wall time) equal those of the same sweep run
# unsharded. Exits non-zero on any difference. Needs root (it starts daemons).
#
#   bash scripts/slurm-check.sh            # about 3-4 minutes on 2 cores
#
# Environment: CARGO_TARGET_DIR (as .ci/run), SLURM_CHECK_DIR (default: a
# fresh temporary folder, removed at the end unless KEEP=1).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-/root/.cache/disco-target}"
work="${SLURM_CHECK_DIR:-$(mktemp -d /tmp/disco-slurm.XXXXXX)}"
mkdir -p "$work"
say() { echo "== slurm-check: $*"; }

# 1. Slurm and munge, from Debian's packages.
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurm-wlm and munge"
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q slurm-wlm munge >/dev/null 2>&1 ||
        { apt-get update -q >/dev/null && apt-get install -y -q slurm-wlm munge >/dev/null; }
fi

# 2. A one-node cluster on loopback: munge, slurmctld, slurmd, as root, no cgroups.
host=$(hostname -s)
cpus=$(nproc)
mem=$(awk '/MemTotal/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)
mkdir -p "$work/spool" "$work/state" "$work/log" /run/munge /var/log/munge /var/lib/munge /etc/munge
[ -s /etc/munge/munge.key ] || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
chown -R munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
chmod 0400 /etc/munge/munge.key
pgrep -x munged >/dev/null || runuser -u munge -- munged --force
conf="$work/slurm.conf"
cat >"$conf" <<CONF
ClusterName=disco-check
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=check Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$conf"
cleanup() {
    local pids=()
    for f in "$work/slurmd.pid" "$work/slurmctld.pid"; do
        [ -f "$f" ] && pids+=("$(cat "$f")")
    done
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    # slurmctld saves its state as it stops: wait for both daemons to exit
    # before removing their folder (an rm racing that save failed the check).
    for _ in $(seq 50); do
        local alive=0
        for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
        [ "$alive" = 0 ] && break
        sleep 0.2
    done
    if [ "${KEEP:-0}" != 1 ] && [ -z "${SLURM_CHECK_DIR:-}" ]; then
        rm -rf "$work" 2>/dev/null || { sleep 1; rm -rf "$work" || echo "slurm-check: could not remove $work" >&2; }
    fi
}
trap cleanup EXIT
slurmctld -c -f "$conf"
slurmd -f "$conf"
for _ in $(seq 60); do
    sinfo -h -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)' && break
    sleep 1
done
sinfo -h -o '%P %t %c' | grep -qE 'idle|mix|alloc' || { cat "$work/log/"*.log; echo "slurm-check: the node did not come up" >&2; exit 1; }
say "cluster up: $(sinfo -h -o '%P %D node(s) %c cpus %t')"

# 3. The binary, once (the book's build line).
cargo build -q --bin reproduce
bin="$CARGO_TARGET_DIR/debug/reproduce"

# 4. The book's job array and merge step, as written, with --quick and two slices.
block=$(awk '/A Slurm job array:$/ { found = 1 } found && /^```sh/ { inside = 1; next } inside && /^```/ { exit } inside { print }' docs/src/sweeps.md)
[ -n "$block" ] || { echo "slurm-check: no Slurm block in docs/src/sweeps.md" >&2; exit 1; }
script=$(printf '%s\n' "$block" |
    grep -v '^cargo build' |
    sed -e "s#\./target/debug/reproduce#$bin --quick#g" \
        -e "s#/shared/disco#$work/sharded#g" \
        -e 's/--array=1-8/--array=1-2/' \
        -e "s#^jobid=\\\$(sbatch --parsable #jobid=\$(sbatch --parsable --chdir=$work --output=$work/slurm-%A_%a.out #" \
        -e "s#^sbatch --dependency#sbatch --wait --chdir=$work --output=$work/slurm-merge.out --dependency#")
grep -q -- '--quick' <<<"$script" || { echo "slurm-check: the book's block no longer names ./target/debug/reproduce" >&2; exit 1; }
say "submitting the book's job array (2 slices, --quick) and its merge step"
(cd "$work" && bash -euo pipefail -c "$script")
for f in "$work"/slurm-*.out; do echo "--- $(basename "$f")"; tail -3 "$f"; done
state=$(sacct -n -X -o State 2>/dev/null | sort -u | tr -s ' \n' ' ' || true)
say "job states: ${state:-(no accounting)}"
[ -s "$work/sharded/analysis/table4.md" ] || { echo "slurm-check: the merge step wrote no Table 4" >&2; exit 1; }

# 5. The same sweep unsharded, and the comparison.
say "the same sweep, unsharded"
"$bin" --quick --out-dir "$work/whole/analysis" --recordings-dir "$work/whole/recordings" >"$work/whole.out"
python3 "$repo/scripts/compare_runs.py" "$work/whole/analysis" "$work/sharded/analysis"
say "Table 4, the claims and every run record equal those of the unsharded sweep"
