#!/bin/bash
O="--set solver.newton_tol_v=1e-5 --set solver.nlgs_check_every=5 --set solver.predictor=adaptive"
for r in 1 2 3 4; do
for st in n100_phi0.8600:/work/runs/n100/run/states/state_n100_phi0.8600.npz n400_phi0.8600:/work/runs/paper_old/run/states/state_n400_phi0.8600.npz; do
  tag=${st%%:*}; f=${st#*:}
  for v in old:/work/dev new:/work/main; do
    name=${v%%:*}; dir=${v#*:}
    (cd $dir && . .venv/bin/activate && python bench/contact_step.py --state $f --threads 2 $O --json /work/runs/quiet2/ab_${tag}_${name}_r$r.json > /dev/null 2>&1)
  done
done
done
