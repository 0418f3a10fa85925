"""The main job of the README (``grancd demo``) end to end: files, frames readable by meshio
with their fields, and the force against 2D Hertz; ``grancd check``; errors without tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from grancd import Config
from grancd.cli import main


def test_demo_writes_results_frames_and_figure(tmp_path) -> None:
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--n-boundary", "64"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for err in summary["relative_error_vs_hertz"].values():
        assert abs(err) < 0.10
    data = np.loadtxt(out / "hertz.csv", delimiter=",", skiprows=1)
    assert data.shape[1] == 4 and data[-1, 0] >= 0.05
    np.testing.assert_allclose(data[-1, 1], data[-1, 2], rtol=1e-3)  # top = bottom
    assert (out / "hertz.png").stat().st_size > 10_000
    pvd = ET.parse(out / "frames.pvd").getroot()
    files = [d.attrib["file"] for d in pvd.iter("DataSet")]
    assert len(files) == summary["frames"] > 1
    times = [float(d.attrib["timestep"]) for d in pvd.iter("DataSet")]
    assert times == sorted(times)
    frame = meshio.read(out / files[-1])
    assert {"displacement", "particle"} <= set(frame.point_data)
    assert {"cauchy", "J", "particle"} <= set(frame.cell_data)
    sigma = frame.cell_data["cauchy"][0]
    assert sigma.shape[1] == 4
    assert sigma[:, 1].min() < 0  # σyy compressive under the plates
    assert np.all(frame.cell_data["J"][0] > 0.5)


def test_cli_reports_bad_input(tmp_path, capsys) -> None:
    assert main(["demo", "--out", str(tmp_path / "x"), "--nu", "0.5"]) == 2
    assert "`nu`: 0.5" in capsys.readouterr().err


CHECKS = [
    # (file text, exit code, a fragment of standard output or standard error)
    ('preset = "smoke"\n[loading]\nstop_phi = 0.9\n', 0, "stop_phi = 0.9\nmax_strain = 1.0\n"),
    ('preset = "smoke"\n[packing]\nn = 100000000000000000000\n', 2, "`packing.n`: 10000000000"),
    ('preset = "smoke"\n[loading]\nstop_phi = 0.6\n', 2, "> 0.700000, the initial packing"),
    ('preset = "smoke"\n[mesh]\nn_boundary = nan\n', 2, "`mesh.n_boundary`: nan"),
    ("[packing\n", 2, "invalid TOML in"),
]


@pytest.mark.parametrize(("text", "code", "fragment"), CHECKS)
def test_grancd_check_validates_and_prints_the_resolved_configuration(
    tmp_path, text, code, fragment
) -> None:
    """`grancd check` as a command: 0 and the resolved TOML (preset expanded, derived values as
    comments) for a valid file; 2 and one line on standard error, no traceback, otherwise. It
    runs nothing: no run directory, no packing."""
    path = tmp_path / "run.toml"
    path.write_text(text)
    done = subprocess.run(
        [sys.executable, "-m", "grancd.cli", "check", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert done.returncode == code, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.toml"]
    if code == 0:
        assert fragment in done.stdout and done.stderr == ""
        cfg = Config.loads(done.stdout)
        assert cfg == Config.loads(text).resolved() and cfg.mesh.n_triangles == 26
        assert "# box 0.0924207 x 0.112225 m (derived from the diameters)\n" in done.stdout
        assert "# initial packing fraction of the meshed disks 0.700000\n" in done.stdout
        assert f"# config hash {cfg.hash()}\n" in done.stdout
    else:
        assert done.stdout == "" and done.stderr.startswith("grancd: error: ")
        assert fragment in done.stderr and "Traceback" not in done.stderr
        assert done.stderr.count("\n") == 1


def test_commands_on_missing_files_are_errors_without_traceback(tmp_path, capsys) -> None:
    assert main(["check", str(tmp_path / "missing.toml")]) == 2
    assert main(["run", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "r")]) == 2
    assert main(["resume", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("grancd: error: invalid configuration file ") and len(err) == 3
    assert "holds no run" in err[2]
