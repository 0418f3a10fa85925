#!/bin/bash
O="--set solver.newton_tol_v=1e-5 --set solver.nlgs_check_every=5 --set solver.predictor=adaptive"
for r in 1 2; do
for st in n100_phi0.8600:/work/runs/n100/run/states/state_n100_phi0.8600.npz n100_phi0.9000:/work/runs/n100/run/states/state_n100_phi0.9000.npz n400_phi0.8600:/work/runs/paper_old/run/states/state_n400_phi0.8600.npz; do
  tag=${st%%:*}; f=${st#*:}
  for v in old:/work/dev new:/work/main; do
    name=${v%%:*}; dir=${v#*:}
    for t in 2 1; do
      (cd $dir && . .venv/bin/activate && python bench/contact_step.py --state $f --threads $t $O --json /work/runs/quiet2/${tag}_${name}_t${t}_r$r.json > /dev/null 2>&1)
    done
  done
done
done
