#!/bin/bash
cd /work/main && . .venv/bin/activate
D=/work/runs/paper_ref_t1/run/states
for rep in 1 2; do
for ph in 0.8600 0.9300; do
for t in 1 2; do
  python bench/contact_step.py --state $D/state_n400_phi$ph.npz --threads $t --steps 10 --blocks 1 --json /work/runs/s3/state_${ph}_t${t}_r$rep.json > /dev/null 2>&1
done; done; done
