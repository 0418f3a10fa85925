#!/bin/bash
cd /work/main && . .venv/bin/activate
D=/work/runs/paper_ref_t1/run/states
for ph in 0.8600 0.9300; do
  python bench/contact_step.py --state $D/state_n400_phi$ph.npz --threads 2 --json /work/runs/s3/state5x20_${ph}_t2.json > /dev/null 2>&1
done
