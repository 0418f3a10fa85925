#!/bin/bash
cd /work/main && . .venv/bin/activate
python bench/compaction.py --packing-json /work/shared/packings/disks25_clean.json --threads 2 --out /work/runs/shared/d25_t2q --json /work/runs/shared/d25_t2q.json > /work/runs/shared/d25_t2q.log 2>&1
python bench/compaction.py --packing-json /work/shared/packings/disks100_clean.json --threads 2 --out /work/runs/shared/d100_t2q --json /work/runs/shared/d100_t2q.json > /work/runs/shared/d100_t2q.log 2>&1
