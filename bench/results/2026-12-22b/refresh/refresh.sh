#!/bin/bash
cd /work/main && . .venv/bin/activate
P=/work/shared/packings
run() { # name, args...
  n=$1; shift
  taskset -c 0 python bench/compaction.py --threads 1 "$@" --out /work/runs/s3/$n --json /work/runs/s3/$n.json > /work/runs/s3/$n.log 2>&1
}
run d25_default --packing-json $P/disks25_clean.json
run d100_default --packing-json $P/disks100_clean.json
run d100_df05 --packing-json $P/disks100_clean.json --set solver.refresh_delta_f=0.05
run quick_default --preset quick
run quick_df05 --preset quick --set solver.refresh_delta_f=0.05
