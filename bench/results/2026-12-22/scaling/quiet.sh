#!/bin/bash
cd /work/main && . .venv/bin/activate
for r in 1 2; do python bench/scaling.py --states-dir /work/runs/scaling --threads 2 --json /work/runs/scaling/quiet_t2_r$r.json > /work/runs/scaling/quiet_t2_r$r.log 2>&1; done
python bench/scaling.py --states-dir /work/runs/scaling --threads 1 --json /work/runs/scaling/quiet_t1_r1.json > /work/runs/scaling/quiet_t1_r1.log 2>&1
