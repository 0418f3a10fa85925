"""σ_yy/E* and Z against Φ of the paper preset at θ ½, h (bench/results/2026-12-22/paper) and at
θ 0.55, 2h (paper_theta055_dt2), with their relative difference on a common Φ grid: the curves
of ``bench/compare_series.py`` (σ on the lower wall, E* from the config beside each series).
Run from the repository root: python bench/results/2026-12-24c/plot_compare.py"""

import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2]))
from compare_series import Curve  # noqa: E402

HERE = pathlib.Path("bench/results/2026-12-24c")
REF = Curve.read(pathlib.Path("bench/results/2026-12-22/paper/series.csv"), 1e-4)
NEW = Curve.read(HERE / "paper_theta055_dt2/series.csv.gz", 1e-4)

fig, ax = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
for curve, label, style in [(REF, "θ ½, h = 1.0179e-4 s", "-"), (NEW, "θ 0.55, 2h", "--")]:
    ax[0, 0].semilogy(curve.phi, curve.sigma, style, label=label)
    ax[0, 1].plot(curve.phi, curve.z, style, label=label)
grid = np.linspace(0.824, 0.9695, 600)
rel = np.exp(NEW.log_sigma_on(grid) - REF.log_sigma_on(grid)) - 1
ax[1, 0].plot(grid, 100 * rel)
ax[1, 0].axhline(0, color="k", lw=0.5)
ax[1, 1].plot(grid, np.interp(grid, NEW.phi, NEW.z) - np.interp(grid, REF.phi, REF.z))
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
fig.savefig(HERE / "paper_theta055_dt2_vs_reference.png", dpi=110)
