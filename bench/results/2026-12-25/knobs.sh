cd "$(dirname "$0")/../../.."
# usage: bash knobs.sh RUN (a run directory with a checkpoint)
for rep in 1 2; do
for s in "" "--set solver.nlgs_check_every=10" "--set solver.inexact_newton=false" "--set solver.refresh_contraction=0.1" "--set solver.nlgs_inexact_check_every=8" ; do
  out=$(taskset -c 0 python bench/contact_step.py --state "$1" --threads 1 --steps 8 --blocks 1 --set solver.dt_regrow=steps $s 2>/dev/null | python -c "
import json,sys; d=json.load(sys.stdin); s=d['stage_ms_median']
print(f\"{d['step_ms_median']:.0f} ms N={d['newton_iterations_per_step']:.2f} sw={d['nlgs_sweeps_per_step']:.1f} bulk={s['bulk']:.0f} fv={s['free_velocity']:.0f} fac={s['factorisation']:.0f} nlgs={s['nlgs']:.0f} sweeps={s['nlgs_sweeps']:.0f} refac={d['refactorisation_fraction']:.4f} phi={d['phi_at_end']:.10f}\")")
  echo "$rep [$s] $out"
done; done
