#!/usr/bin/env bash
# Single-node Slurm test of sharding: a 2-task job array runs `bimanus run` (each task picks
# its shard from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT), `bimanus merge` joins the
# shards, and the merged tables must equal an unsharded run's.
#
# Needs root (installs slurm-wlm and munge with apt-get when missing). When Slurm cannot be
# installed or started it prints the error and "SKIPPED: slurm unavailable: <reason>", and
# still tests the environment-variable path: the two shards run as plain processes with
# SLURM_ARRAY_TASK_ID=0/1 SLURM_ARRAY_TASK_COUNT=2 set by hand. Exits 0 then; any table
# mismatch or failed run exits non-zero.
#
# Environment: BIMANUS (the binary; default $CARGO_TARGET_DIR/release/bimanus or
# target/release/bimanus), PYTHON (an interpreter with pyarrow; default .ci/venv/bin/python,
# else python3), SLURM_TEST_TIMEOUT (seconds to wait for the array job, default 240).
set -euo pipefail
exec </dev/null
cd "$(dirname "$0")/../.."
repo="$PWD"

log() { printf '[slurm-test %s] %s\n' "$(date +%T)" "$*"; }
die() { printf '[slurm-test] FAIL: %s\n' "$*" >&2; exit 1; }

bin="${BIMANUS:-${CARGO_TARGET_DIR:-$repo/target}/release/bimanus}"
[ -x "$bin" ] || die "no bimanus binary at $bin (build with cargo build --release, or set BIMANUS)"
bin="$(cd "$(dirname "$bin")" && pwd)/$(basename "$bin")"

work="$(mktemp -d "${TMPDIR:-/tmp}/bimanus-slurm.XXXXXX")"
chmod 755 "$work"
slurm_started=0
job=""
cleanup() {
  local rc=$?
  if [ "$slurm_started" = 1 ]; then
    if [ -n "$job" ]; then scancel --quiet "$job" 2>/dev/null || true; fi
    for pidfile in "$work/slurm/slurmd.pid" "$work/slurm/slurmctld.pid" "$work/munge/munged.pid"; do
      if [ -s "$pidfile" ]; then kill "$(cat "$pidfile")" 2>/dev/null || true; fi
    done
    sleep 1
  fi
  if [ "$rc" = 0 ] || [ -z "${KEEP_SLURM_TEST_DIR:-}" ]; then rm -rf "$work"; else log "kept $work"; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 143' TERM INT

# ---------------------------------------------------------------- inputs
python="${PYTHON:-}"
if [ -z "$python" ]; then
  if [ -x .ci/venv/bin/python ] && .ci/venv/bin/python -c 'import pyarrow' 2>/dev/null; then
    python=.ci/venv/bin/python
  elif python3 -c 'import pyarrow' 2>/dev/null; then
    python=python3
  else
    log "no python with pyarrow: making a venv in $work/venv"
    python3 -m venv "$work/venv" && "$work/venv/bin/pip" install --quiet --disable-pip-version-check pyarrow \
      || die "cannot get pyarrow (set PYTHON to an interpreter that has it)"
    python="$work/venv/bin/python"
  fi
fi
"$python" -c 'import pyarrow' || die "$python has no pyarrow"

# The bundled objects' ids all fall in shard 1 of 2: add copies named to land in both shards.
objects="$work/objects"
mkdir -p "$objects"
cp assets/objects/*.obj "$objects/"
"$python" - "$objects" <<'EOF'
# Copies of the bowl under ids that bimanus puts in shard 0 and shard 1 of 2: shard_of(id, 2)
# = derive_seed(0, id, "shard", 0) % 2 (FNV-1a then splitmix64, src/seed.rs). Whether the
# shards really got objects is checked from their manifests, so a drift here fails loudly.
import shutil, sys, pathlib
M = (1 << 64) - 1
def fnv(h, bs):
    for b in bs:
        h = ((h ^ b) * 0x100000001B3) & M
    return h
def mix(z):
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M
    return z ^ (z >> 31)
def shard_of(i, n):
    h = fnv(0xCBF29CE484222325, (0).to_bytes(8, "little"))
    h = fnv(fnv(fnv(h, i.encode()), b"\xff"), b"shard")
    return mix(fnv(h, (0).to_bytes(8, "little"))) % n
d = pathlib.Path(sys.argv[1])
picked = {}
for k in range(200):
    picked.setdefault(shard_of(f"bowl_{k}", 2), f"bowl_{k}")
for name in picked.values():
    shutil.copy(d / "bowl.obj", d / f"{name}.obj")
print("objects by shard of 2:", {p.stem: shard_of(p.stem, 2) for p in sorted(d.glob("*.obj"))})
EOF
cat > "$work/schedule.toml" <<'EOF'
[sample_points]
points_per_side = 8

[shake_test]
enabled = false
EOF
run_args=(run --objects "$objects" --hands "$repo/assets/hands/rh8d" --schedule "$work/schedule.toml" --seed 5 --jobs 1)

# ---------------------------------------------------------------- comparison
compare() { # compare DIR_A DIR_B LABEL
  "$python" - "$1" "$2" "$3" <<'EOF'
import pathlib, sys
import pyarrow as pa
import pyarrow.parquet as pq
def ipc(table):
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as w:
        w.write_table(table.combine_chunks())
    return sink.getvalue().to_pybytes()
a, b, label = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3]
def files(root):
    return sorted(p.relative_to(root) for p in root.rglob("*.parquet") if ".staging" not in p.parts)
fa, fb = files(a), files(b)
if not fa:
    sys.exit(f"{label}: no Parquet files in {a}")
if fa != fb:
    sys.exit(f"{label}: different Parquet files:\n only in {a}: {sorted(set(fa)-set(fb))}\n only in {b}: {sorted(set(fb)-set(fa))}")
ma = sorted(p.name for p in (a / "_complete").glob("*.json"))
mb = sorted(p.name for p in (b / "_complete").glob("*.json"))
if ma != mb:
    sys.exit(f"{label}: different complete objects: {ma} vs {mb}")
rows = 0
for rel in fa:
    ta, tb = pq.read_table(a / rel), pq.read_table(b / rel)
    if ta.schema != tb.schema:
        sys.exit(f"{label}: {rel}: schemas differ:\n{ta.schema}\n---\n{tb.schema}")
    for name in ta.column_names:
        ca, cb = ta.column(name), tb.column(name)
        # equals() says NaN != NaN (the shake columns are NaN with the shake test off):
        # then compare the columns bit for bit, as Arrow IPC bytes.
        if not ca.equals(cb) and ipc(ta.select([name])) != ipc(tb.select([name])):
            sys.exit(f"{label}: {rel}: column {name} differs")
    rows += ta.num_rows
grasps = sum(pq.read_table(a / r).num_rows for r in fa if r.parts[0] == "grasps")
if grasps == 0:
    sys.exit(f"{label}: no grasp rows: the comparison is vacuous")
print(f"{label}: {len(fa)} Parquet files, {rows} rows ({grasps} grasps), {len(ma)} objects: equal")
EOF
}

check_shards() { # check_shards DIR: both shard manifests exist and both shards got objects
  "$python" - "$1" <<'EOF'
import json, pathlib, sys
d = pathlib.Path(sys.argv[1])
n = []
for i in range(2):
    m = d / f"manifest-shard-{i}-of-2.json"
    if not m.exists():
        sys.exit(f"no {m.name} in {d}: a task did not run as shard {i} of 2")
    j = json.loads(m.read_text())
    if j["failures"]:
        sys.exit(f"shard {i}: failures {j['failures']}")
    n.append(len(j["objects"]))
if min(n) == 0:
    sys.exit(f"a shard processed no objects ({n}): the sharded comparison is vacuous")
print(f"shards processed {n[0]} + {n[1]} objects")
EOF
}

start=$SECONDS
log "unsharded reference run -> $work/single"
"$bin" "${run_args[@]}" --out "$work/single" --quiet
log "reference run took $((SECONDS - start)) s"

# ---------------------------------------------------------------- shards by hand (env vars)
env_path_test() {
  local out="$work/env-out" t=$SECONDS
  log "env-var path: two processes with SLURM_ARRAY_TASK_ID=0,1 SLURM_ARRAY_TASK_COUNT=2 -> $out"
  for i in 0 1; do
    env -u SLURM_ARRAY_TASK_MIN -u JOB_COMPLETION_INDEX SLURM_ARRAY_TASK_ID=$i SLURM_ARRAY_TASK_COUNT=2 \
      "$bin" "${run_args[@]}" --out "$out" --quiet || die "shard $i (env vars) exited $?"
  done
  check_shards "$out" || die "env-var shards"
  "$bin" merge "$out" || die "bimanus merge $out exited $?"
  compare "$out" "$work/single" "env-var shards + merge vs unsharded" || die "env-var shards differ from the unsharded run"
  log "env-var path took $((SECONDS - t)) s"
}

skip() {
  printf 'SKIPPED: slurm unavailable: %s\n' "$*"
  env_path_test
  log "PASSED (without real Slurm)"
  exit 0
}

# ---------------------------------------------------------------- slurm setup
if [ "$(id -u)" != 0 ]; then skip "not root: cannot install or start slurm daemons"; fi
t=$SECONDS
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
  log "installing slurm-wlm and munge with apt-get"
  if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge; } >"$work/apt.log" 2>&1; then
    tail -n 20 "$work/apt.log"
    skip "apt-get install slurm-wlm munge failed: $(grep -E '^(E|Err):' "$work/apt.log" | head -n 1)"
  fi
  log "installed in $((SECONDS - t)) s"
fi
for c in slurmctld slurmd munged sbatch sinfo squeue sacct; do
  command -v "$c" >/dev/null || skip "$c not found after installing slurm-wlm and munge"
done
log "$(slurmctld -V)"

# munge: a fresh key and a private socket, so a system munged (if any) is left alone.
mkdir -p "$work/munge"
chmod 700 "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$work/munge/munge.key"
export MUNGE_SOCKET="$work/munge/munge.socket"
if ! munged --force --key-file="$work/munge/munge.key" --socket="$MUNGE_SOCKET" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" \
  --seed-file="$work/munge/munged.seed" >"$work/munge/start.log" 2>&1; then
  cat "$work/munge/start.log" "$work/munge/munged.log" 2>/dev/null | tail -n 20
  skip "munged did not start: $(tail -n 1 "$work/munge/start.log")"
fi
slurm_started=1
munge -n --socket="$MUNGE_SOCKET" | unmunge --socket="$MUNGE_SOCKET" >/dev/null 2>&1 \
  || skip "munge round trip failed: $(munge -n --socket="$MUNGE_SOCKET" 2>&1 | unmunge --socket="$MUNGE_SOCKET" 2>&1 | tail -n 1)"

host="$(hostname -s)"
s="$work/slurm"
mkdir -p "$s/state" "$s/spool"
cat > "$s/slurm.conf" <<EOF
ClusterName=bimanus-test
SlurmctldHost=$host
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCKET
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
ReturnToService=2
StateSaveLocation=$s/state
SlurmdSpoolDir=$s/spool
SlurmctldPidFile=$s/slurmctld.pid
SlurmdPidFile=$s/slurmd.pid
SlurmctldLogFile=$s/slurmctld.log
SlurmdLogFile=$s/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=300
KillWait=5
Waittime=0
NodeName=$host CPUs=2 State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$s/slurm.conf"

slurm_fail() { # slurm_fail REASON: show the daemons' logs, then skip
  for f in "$s/slurmctld.log" "$s/slurmd.log"; do
    [ -f "$f" ] && { echo "--- $f"; tail -n 15 "$f"; }
  done
  skip "$*"
}
slurmctld -f "$SLURM_CONF" -i >"$s/slurmctld.out" 2>&1 || slurm_fail "slurmctld did not start: $(tail -n 1 "$s/slurmctld.out")"
slurmd -f "$SLURM_CONF" >"$s/slurmd.out" 2>&1 || slurm_fail "slurmd did not start: $(tail -n 1 "$s/slurmd.out")"
state=""
for _ in $(seq 60); do
  state="$(sinfo -h -N -n "$host" -o '%T' 2>&1 | head -n 1 || true)"
  [ "$state" = idle ] && break
  sleep 1
done
[ "$state" = idle ] || slurm_fail "node $host not idle after 60 s (sinfo: ${state:-nothing})"
log "slurm up in $((SECONDS - t)) s: node $host idle"

# ---------------------------------------------------------------- the array job
t=$SECONDS
out="$work/slurm-out"
cmd="$(printf '%q ' env -u JOB_COMPLETION_INDEX "$bin" "${run_args[@]}" --out "$out" --quiet)"
job="$(sbatch --parsable --array=0-1 --cpus-per-task=1 --job-name=bimanus-shards \
  --output="$work/task-%a.log" --chdir="$work" --wrap="$cmd")" || slurm_fail "sbatch failed"
job="${job%%;*}"
log "submitted array job $job"
deadline=$((SECONDS + ${SLURM_TEST_TIMEOUT:-240}))
while squeue -h -j "$job" 2>/dev/null | grep -q .; do
  [ "$SECONDS" -lt "$deadline" ] || { squeue -j "$job"; die "array job $job still queued/running after ${SLURM_TEST_TIMEOUT:-240} s"; }
  sleep 2
done
for i in 0 1; do
  echo "--- task $i log"
  cat "$work/task-$i.log" 2>/dev/null || echo "(none)"
  # With MinJobAge=300 the finished tasks stay visible to scontrol.
  st="$(scontrol -o show job "${job}_$i" 2>/dev/null | grep -o 'JobState=[A-Z_]* .*ExitCode=[0-9:]*' | sed 's/ .*ExitCode=/ ExitCode=/' || true)"
  echo "task $i: ${st:-no record}"
  case "$st" in
    "JobState=COMPLETED ExitCode=0:0") ;;
    *) die "array task $i did not complete cleanly (${st:-no record}); see the log above" ;;
  esac
done
check_shards "$out" || die "slurm shards"
log "array job took $((SECONDS - t)) s"
"$bin" merge "$out" || die "bimanus merge $out exited $?"
compare "$out" "$work/single" "slurm array (2 tasks) + merge vs unsharded" || die "slurm shards differ from the unsharded run"
log "real slurm ran: PASSED"

# The env-var path is also exercised here, so both paths are always covered.
env_path_test
log "PASSED in $((SECONDS - start)) s"
