"""σ_yy/E* and Z against Φ of the paper preset at θ ½, h (bench/results/2026-12-22/paper) and at
θ 0.55, 2h (paper_theta055_dt2), with their relative difference on a common Φ grid.
Run from the repository root: python bench/results/2026-12-24c/plot_compare.py"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from grancd.simulation import read_series

E_STAR = 0.45e6 / (1 - 0.34**2)
REF = "bench/results/2026-12-22/paper/series.csv"
NEW = "bench/results/2026-12-24c/paper_theta055_dt2/series.csv.gz"


def curves(path):
    s = read_series(path)
    sig = np.minimum(s["sigma_yy_top"], s["sigma_yy_bottom"]) / E_STAR
    return s["phi"], sig, s["z"]


fig, ax = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
for path, label, style in [(REF, "θ ½, h = 1.0179e-4 s", "-"), (NEW, "θ 0.55, 2h", "--")]:
    phi, sig, z = curves(path)
    ax[0, 0].semilogy(phi, sig, style, label=label)
    ax[0, 1].plot(phi, z, style, label=label)
phi_r, sig_r, z_r = curves(REF)
phi_n, sig_n, z_n = curves(NEW)
grid = np.linspace(0.824, 0.9695, 600)
rel = np.interp(grid, phi_n, sig_n) / np.interp(grid, phi_r, sig_r) - 1
ax[1, 0].plot(grid, 100 * rel)
ax[1, 0].axhline(0, color="k", lw=0.5)
ax[1, 1].plot(grid, np.interp(grid, phi_n, z_n) - np.interp(grid, phi_r, z_r))
ax[1, 1].axhline(0, color="k", lw=0.5)
ax[0, 0].set_ylabel("σ_yy/E* (lower of the two walls)")
ax[0, 1].set_ylabel("Z")
ax[1, 0].set_ylabel("σ_yy/E*: θ 0.55, 2h over θ ½, h − 1 (%)")
ax[1, 1].set_ylabel("Z: θ 0.55, 2h − θ ½, h")
for a in ax[1]:
    a.set_xlabel("Φ")
ax[0, 0].legend()
fig.suptitle("paper preset (400 disks, ν 0.34, μ_f 0.2) to Φ 0.97")
fig.tight_layout()
fig.savefig("bench/results/2026-12-24c/paper_theta055_dt2_vs_reference.png", dpi=110)
