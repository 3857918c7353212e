#!/bin/bash
# What two threads can get on this host right now, against what the code gets. Each round runs the
# workload on one thread alone, then two one-thread copies side by side (no sharing, no
# synchronisation: their summed rate over the lone rate is the host's two-core "capacity" for this
# workload, 2.0 on two free cores), then on two threads. A two-thread speed-up well below the
# capacity of its round is the code's loss; one at the capacity is the host's.
# usage: ROUNDS=4 bash scripts/two_thread_capacity.sh dem|sph   (after
#   `cargo build --release -p grainflow-dem -p grainflow-sph --examples`; dem: the bench's sheared
#   4k packing, `N=32000` for 32k, 4,000 steps; sph: the bench's 20k column collapse, 100 steps)
set -e
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WHAT=${1:-dem}
case $WHAT in
  dem) run() { N=${N:-4000} THREADS=$1 STEPS=${STEPS:-4000} "$ROOT/target/release/examples/dem_profile" 2>&1 |
               grep "^n=" | sed 's/.* rate=\([^ ]*\).*/\1/'; } ;;
  sph) run() { "$ROOT/target/release/examples/step_ab" 50 20 20 ${STEPS:-100} "$1" 2>&1 |
               grep -o "wall_rate=[^ ]*" | cut -d= -f2; } ;;
  *) echo "usage: $0 dem|sph" >&2; exit 2 ;;
esac
T=$(mktemp -d)
for r in $(seq 1 "${ROUNDS:-4}"); do
  solo=$(run 1)
  run 1 > "$T/a" & run 1 > "$T/b"; wait
  two=$(run 2)
  python3 -c "s,a,b,t=$solo,$(cat "$T/a"),$(cat "$T/b"),$two
print(f'$WHAT round $r: one thread {s:.3e}; two copies {a:.3e} + {b:.3e}: capacity {(a+b)/s:.2f}; two threads {t:.3e}: speed-up {t/s:.2f}')"
done
rm -rf "$T"
