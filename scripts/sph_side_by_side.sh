#!/bin/bash
# `grainflow bench sph` side by side with the PySPH anchor (../shared/anchors/pysph: dam_break_3d,
# 46,656 particles, 500 steps), interleaved: per round PySPH on one OpenMP thread, our bench (one
# and two threads for each size), PySPH on two threads.
# usage: ROUNDS=2 bash scripts/sph_side_by_side.sh [WORKDIR]   (about 6 minutes per round on the
# 2-vCPU kinds; the first call installs PySPH in WORKDIR, about 4 minutes)
set -e
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=${BIN:-$ROOT/target/release/grainflow}
W=${1:-/tmp/pysph}; mkdir -p "$W"; cd "$W"
if ! [ -x venv/bin/pysph ]; then
  python3 -m venv venv
  venv/bin/pip install -q numpy cython mako cyarray compyle setuptools wheel
  venv/bin/pip install -q --no-build-isolation pysph
fi
export HOME=$W   # PySPH keeps its generated-code cache under HOME
pysph() {
  OMP_NUM_THREADS=$1 venv/bin/pysph run dam_break_3d --openmp --dx 0.03 --max-steps 500 --disable-output -d out_t$1 > log_t$1 2>&1
  took=$(cat log_t$1 out_t$1/*.log 2>/dev/null | grep -m1 'Run took' | sed -E 's/.*Run took: *([0-9.]+).*/\1/')
  echo "round $2 pysph dam_break_3d n=46656 steps=500 threads=$1 run_s=$took rate=$(awk -v t="$took" 'BEGIN { printf "%.4g", 46656 * 500 / t }')"
}
for r in $(seq 1 "${ROUNDS:-2}"); do
  pysph 1 $r
  "$BIN" bench sph 2>&1 | grep "^bench" | sed "s/^/round $r /"
  pysph 2 $r
done
