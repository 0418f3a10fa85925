#!/bin/bash
cd /work/main && . .venv/bin/activate
S=/work/runs/paper_ref_t1/run/states/state_n400_phi0.9300.npz
for rep in 1 2; do
for v in default inner3 inner1 plain; do
  case $v in
    default) a="";;
    inner3) a="--set solver.nlgs_max_inner_sweeps=3";;
    inner1) a="--set solver.nlgs_max_inner_sweeps=1";;
    plain) a="--set solver.nlgs_variant=plain";;
  esac
  python bench/contact_step.py --state $S --threads 2 --steps 10 --blocks 1 $a --json /work/runs/s3/inner_${v}_r$rep.json > /dev/null 2>&1
done
done
