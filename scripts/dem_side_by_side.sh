#!/bin/bash
# `grainflow bench dem` side by side with the LAMMPS anchor (../shared/anchors/lammps, model 2:
# gran/hertz/history), interleaved so that a noisy host disturbs both alike. Each round runs LAMMPS
# 4k and 32k on one process, our `bench dem --threads 1`, then the same on two processes / threads,
# and the summary prints per-round ratios, their medians and the best-against-best ratio.
# usage: ROUNDS=8 bash scripts/dem_side_by_side.sh [WORKDIR]   (about 2.5 minutes per round on the
# 2-vCPU kinds; the first call installs LAMMPS in WORKDIR and prepares the packings, ~3 minutes)
set -e
ROOT=$(cd "$(dirname "$0")/.." && pwd)
ANCHOR=${ANCHOR:-$ROOT/../shared/anchors/lammps}
BIN=${BIN:-$ROOT/target/release/grainflow}
W=${1:-/tmp/lmp}; mkdir -p "$W"; cp "$ANCHOR"/in.* "$W"/; cd "$W"
[ -x venv/bin/python ] || { python3 -m venv venv && venv/bin/pip install -q 'lammps[mpi]==2025.7.22.4.0'; }
export LD_LIBRARY_PATH=$W/venv/lib
LMP=$(ls "$W"/venv/lib/python3*/site-packages/lammps/lmp)
if ! [ -f restart.32k_m2 ]; then
  $LMP -in in.prep -var N 4000 -var phi 0.64 -var out data.pack4k -log log.prep -screen none -nocite
  $LMP -in in.preshear -var data data.pack4k -var model 2 -var out restart.4k_m2 -log log.pre4k_m2 -screen none -nocite
  $LMP -in in.preshear -var data data.pack4k -var rep 2 -var npre 5000 -var model 2 -var out restart.32k_m2 -log log.pre32k_m2 -screen none -nocite
fi
LOG=side_by_side.log; : > $LOG
for r in $(seq 1 "${ROUNDS:-8}"); do
  for np in 1 2; do
    for n in 4k 32k; do
      OMP_NUM_THREADS=1 venv/bin/mpirun -np $np $LMP -in in.bench -var restart restart.${n}_m2 -var model 2 \
        -var nsteps 2000 -log log.side_${n}_${np}_$r -screen none -nocite
      z=$(grep -m1 "^CONTACTS_PER_PARTICLE" log.side_${n}_${np}_$r | awk '{print $2}')
      echo "round $r lammps n=$n np=$np z=$z $(grep -m1 'Performance' log.side_${n}_${np}_$r)" | tee -a $LOG
    done
    "$BIN" bench dem --threads $np 2>&1 | grep "^bench" | grep -v rebuild20 | sed "s/^/round $r /" | tee -a $LOG
  done
done
python3 - "$LOG" <<'EOF'
import re, statistics as st, sys
lam, ours = {}, {}
for l in open(sys.argv[1]):
    r = int(l.split()[1])
    if ' lammps ' in l:
        n = re.search(r'n=(\w+)', l).group(1); p = int(re.search(r'np=(\d)', l).group(1))
        lam[(r, n, p)] = float(re.search(r'([\d.]+) Matom', l).group(1)) * 1e6
    elif '_capacity ' in l:
        continue  # the bench's capacity lines (logged, read by hand)
    else:
        n = '4k' if '_4k ' in l else '32k'; p = int(re.search(r'threads=(\d)', l).group(1))
        ours[(r, n, p)] = float(re.search(r'rate=([\d.e+]+)', l).group(1))
rounds = sorted({k[0] for k in ours})
for n in ('4k', '32k'):
    for p in (1, 2):
        l = [lam[(r, n, p)] for r in rounds]; o = [ours[(r, n, p)] for r in rounds]
        q = [a / b for a, b in zip(o, l)]
        print(f"{n} threads={p} lammps {' '.join(f'{x/1e6:.2f}' for x in l)} | ours "
              f"{' '.join(f'{x/1e6:.2f}' for x in o)} (1e6 particle-steps/s) | ratio median "
              f"{st.median(q):.2f} range {min(q):.2f}-{max(q):.2f} best/best {max(o)/max(l):.2f}")
    for who, d in (('lammps', lam), ('ours', ours)):
        s = [d[(r, n, 2)] / d[(r, n, 1)] for r in rounds]
        b = max(d[(r, n, 2)] for r in rounds) / max(d[(r, n, 1)] for r in rounds)
        print(f"{n} {who} two-thread speed-up median {st.median(s):.2f} range {min(s):.2f}-{max(s):.2f} "
              f"best/best {b:.2f}")
EOF
