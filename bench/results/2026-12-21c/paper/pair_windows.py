import csv, json, pathlib, sys
import numpy as np
sys.path.insert(0, '/work/dev/python')
from grancd.simulation import read_series
ps, pe = float(open('/work/runs/pause_start').read()), float(open('/work/runs/pause_end').read())
prog = {}
for row in csv.reader(open('/work/runs/paper_progress.csv')):
    t = float(row[0]); t = t - max(0.0, min(t, pe) - ps) if t > ps else t  # remove the quiet-window pause
    prog.setdefault(row[1], []).append((t, float(row[2])))
out = {}
edges = [0.835, 0.85, 0.865, 0.875]
for d in ('old', 'new'):
    s = read_series(pathlib.Path(f'/work/runs/paper_{d}/run/series.csv'))
    p = np.array(prog[d])
    rows = []
    for a, b in zip(edges[:-1], edges[1:]):
        oa = np.interp(a, s['phi'], s['output']); ob = np.interp(b, s['phi'], s['output'])
        ta, tb = np.interp(oa, p[:, 1], p[:, 0]), np.interp(ob, p[:, 1], p[:, 0])
        m = (s['output'] > oa) & (s['output'] <= ob)
        steps = s['step'][m].max() - s['step'][m].min() + 32
        rows.append({'phi': f'{a}-{b}', 'wall_s': round(tb - ta), 'steps': int(steps),
                     'ms_per_step': round(1e3 * (tb - ta) / steps, 1),
                     'newton': round(s['newton_iterations'][m].sum() / steps, 2),
                     'sweeps': round(s['nlgs_sweeps'][m].sum() / steps, 1),
                     'rejected': int(s['rejected_steps'][m].sum())})
    out[d] = {'outputs': int(s['output'][-1]), 'phi_last': round(float(s['phi'][-1]), 4),
              'steps': int(s['step'][-1]), 'rejected_total': int(s['rejected_steps'].sum()),
              'newton_per_step_total': round(s['newton_iterations'].sum() / s['step'][-1], 2),
              'sweeps_per_step_total': round(s['nlgs_sweeps'].sum() / s['step'][-1], 1), 'windows': rows}
print(json.dumps(out, indent=1))
