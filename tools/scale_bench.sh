#!/usr/bin/env bash
# Scale benchmark of issue 31 (not a CI test): N objects (the bundled meshes hard-linked under
# distinct names), a tiny schedule (2 points per side, shake test off); wall and CPU seconds
# (user+sys) of run, stats, merge and compact; files and bytes per table and load times of the
# pairs table (polars, pyarrow, pandas, DuckDB) before and after compaction.
#
#   tools/scale_bench.sh N WORK [BIMANUS] [PYTHON]
#
# WORK is emptied. Prints one line per figure and writes WORK/figures.json.
set -euo pipefail
n=${1:?N objects}
work=${2:?work folder}
bin=${3:-target/release/bimanus}
py=${4:-.ci/venv/bin/python}
here="$(cd "$(dirname "$0")/.." && pwd)"
rm -rf "$work"
mkdir -p "$work/objects"
meshes=(box bowl cylinder)
for ((i = 0; i < n; i++)); do
  m=${meshes[$((i % 3))]}
  ln "$here/assets/objects/$m.obj" "$work/objects/$(printf '%s_%05d' "$m" "$i").obj"
done
printf '[sample_points]\npoints_per_side = 2\n\n[shake_test]\nenabled = false\n' >"$work/schedule.toml"
out="$work/out"
figures="$work/figures.json"
echo "{\"objects\": $n, \"machine\": \"$(nproc) cores, $(awk '/MemTotal/ {printf "%.0f GiB", $2/1048576}' /proc/meminfo)\", \"load_average_start\": \"$(cut -d' ' -f1-3 /proc/loadavg)\"" >"$figures"

# timed NAME CMD...: wall and user+sys seconds of CMD, as a JSON field.
timed() {
  local name=$1
  shift
  /usr/bin/time -f '%e %U %S' -o "$work/time.$name" "$@" >"$work/log.$name" 2>&1 || {
    echo "$name failed: see $work/log.$name" >&2
    exit 1
  }
  read -r wall user sys <"$work/time.$name"
  local cpu
  cpu=$(awk -v u="$user" -v s="$sys" 'BEGIN {printf "%.2f", u + s}')
  echo "$name: wall $wall s, cpu $cpu s"
  echo ", \"$name\": {\"wall_s\": $wall, \"cpu_s\": $cpu}" >>"$figures"
}

timed run "$bin" run --objects "$work/objects" --hands "$here/assets/hands/rh8d" --schedule "$work/schedule.toml" \
  --out "$out" --seed 7 --quiet
timed stats "$bin" stats "$out"
timed merge "$bin" merge "$out"
echo ", \"bytes_before\": $("$py" "$here/tools/dataset_bytes.py" "$out" --json)" >>"$figures"
echo ", \"load_before\": $("$py" "$here/tools/load_times.py" "$out")" >>"$figures"
timed compact "$bin" compact "$out"
timed stats_compacted "$bin" stats "$out"
timed merge_compacted "$bin" merge "$out"
echo ", \"bytes_after\": $("$py" "$here/tools/dataset_bytes.py" "$out" --json)" >>"$figures"
echo ", \"load_after\": $("$py" "$here/tools/load_times.py" "$out")" >>"$figures"
echo ", \"load_average_end\": \"$(cut -d' ' -f1-3 /proc/loadavg)\"}" >>"$figures"
"$py" -c "import json,sys; f=json.load(open(sys.argv[1])); [print(k, json.dumps(f[k])) for k in ('bytes_before','bytes_after','load_before','load_after')]" "$figures"
