#!/bin/bash
# paired quiet runs of the two shared packings: old (35baddd), relinearised (A), law penetration accepted (B)
cd /work/main
P=/work/shared/packings
for rep in 1 2; do
for pk in 25 100; do
  /work/p11/.venv/bin/python bench/compaction.py --packing-json $P/disks${pk}_clean.json --threads 2 --out /work/runs/s3/d${pk}_old_r$rep --json /work/runs/s3/d${pk}_old_r$rep.json > /work/runs/s3/d${pk}_old_r$rep.log 2>&1
  .venv/bin/python bench/compaction.py --packing-json $P/disks${pk}_clean.json --threads 2 --out /work/runs/s3/d${pk}_A_r$rep --json /work/runs/s3/d${pk}_A_r$rep.json > /work/runs/s3/d${pk}_A_r$rep.log 2>&1
  GRANCD_ACCEPT_LAW_PENETRATION=1 .venv/bin/python bench/compaction.py --packing-json $P/disks${pk}_clean.json --threads 2 --out /work/runs/s3/d${pk}_B_r$rep --json /work/runs/s3/d${pk}_B_r$rep.json > /work/runs/s3/d${pk}_B_r$rep.log 2>&1
done
done
