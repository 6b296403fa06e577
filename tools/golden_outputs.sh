#!/bin/bash
# The outputs a behaviour-preserving change must leave byte-identical, as SHA-256 sums:
# runs BIN on the bundled objects (RH8D, seed 7) with schedules/default.toml and
# schedules/published_code.toml, then exports three pairs of each as GLB and MJCF (with their
# protocol JSON) and re-runs their shake tests (timings blanked). Markers and manifests hold
# timings and pids and are left out.
#   tools/golden_outputs.sh BIN OUTDIR      -> OUTDIR/sums.txt; diff two such files
# PYTHON names an interpreter with pyarrow (default .ci/venv/bin/python).
set -e
BIN=$1; O=$2; rm -rf $O; mkdir -p $O
cd "$(dirname "$0")/.."
for s in default published_code; do
  $BIN run --objects assets/objects --hands assets/hands/rh8d --schedule schedules/$s.toml --out $O/$s --seed 7 --quiet --jobs 2 >$O/$s.log 2>&1 || echo "run $s rc=$?"
  pairs=$("${PYTHON:-.ci/venv/bin/python}" - "$O/$s" <<'PY'
import sys,glob,pyarrow.parquet as pq
ids=[]
for f in sorted(glob.glob(sys.argv[1]+"/pairs/**/*.parquet",recursive=True)):
    t=pq.read_table(f)
    if t.num_rows: ids.append(t.column("pair_id")[0].as_py())
print(" ".join(ids[:3]))
PY
)
  i=0
  for p in $pairs; do
    $BIN export "$O/$s" --pair "$p" --format glb -o $O/$s-x/p$i.glb >>$O/$s.log 2>&1 || echo "glb fail $p"
    $BIN export "$O/$s" --pair "$p" --format mjcf -o $O/$s-x/p$i.xml >>$O/$s.log 2>&1 || echo "mjcf fail $p"
    $BIN shake --pair "$p" "$O/$s" > $O/$s-x/shake$i.txt 2>&1 || echo "shake fail $p"
    i=$((i+1))
  done
done
(cd $O && find . -type f \( -name '*.parquet' -o -name '*.glb' -o -name '*.xml' -o -name '*.json' \) ! -name 'manifest*' ! -name 'dataset.json' ! -path '*/_complete/*' | sort | xargs sha256sum) > $O/sums.txt
sed -i 's/[0-9.]* ms$/X ms/' $O/*-x/shake*.txt 2>/dev/null || true
(cd $O && sha256sum */shake*.txt) >> $O/sums.txt
wc -l $O/sums.txt
