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


def test_grancd_status_reads_progress_and_pace_from_the_log(tmp_path, capsys) -> None:
    """The pace is that of the last hour of progress since the run last (re)started: a
    resumed run is not credited with the progress of its earlier sessions."""
    from grancd.simulation import progress_of

    run = tmp_path / "sweep" / "points" / "abc123"
    run.mkdir(parents=True)
    (run / "point.json").write_text(
        json.dumps({"values": {"material.nu": 0.05, "contact.friction": 0.8, "packing.seed": 1}})
    )
    (run / "status.json").write_text(json.dumps({"status": "running", "outputs": 905}))
    assert progress_of(run)["cpu_hours"] is None  # no checkpoint yet: no timing record
    (run / "timing.json").write_text(json.dumps({"wall_seconds": 9000.0, "cpu_seconds": 16200.0}))

    def progress(stamp: str, output: int, done: float) -> str:
        return (
            f"2026-12-24 {stamp} progress: output {output}, {done:.1f}% of the way to the stop; "
            f"eps=0.4100 phi=0.9500 syy/E*=1.90e-01 Z=4.96 newton=5 sweeps=22\n"
        )

    (run / "log.txt").write_text(
        "2026-12-24 08:00:00 grancd 0.1.0: 400 particles, phi0 = 0.81\n"
        + progress("08:10:00", 100, 10.0)
        + progress("09:10:00", 400, 40.0)
        + "2026-12-24 09:20:00 stopped by SIGINT at output 400\n"
        + "2026-12-24 10:00:00 resumed at output 401 (step 12832) on 2 native threads\n"
        + progress("10:00:00", 410, 41.0)  # more than an hour before the last line: left out
        + progress("10:30:00", 600, 60.0)
        + progress("11:30:00", 900, 90.0)
    )
    s = progress_of(run)
    assert (s["status"], s["outputs"], s["output"]) == ("running", 905, 900)
    assert (s["done"], s["phi"], s["eps"], s["Z"]) == (0.9, 0.95, 0.41, 4.96)
    assert s["pace"] == pytest.approx(0.30)  # 60 % → 90 % in the last hour
    assert s["hours_left"] == pytest.approx(0.1 / 0.30)
    assert main(["status", str(tmp_path / "sweep")]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = "run status outputs Φ ε done CPU h pace %/h hours left"
    assert lines[0].split() == header.split()
    assert (
        lines[1].split()
        == "nu0.05_mu0.8_seed1 running 905 0.9500 0.4100 90.0 4.50 30.00 0.3".split()
    )
    # a single line since the restart: no pace; a finished run: all the way, no pace
    with open(run / "log.txt", "a") as f:
        f.write("2026-12-24 12:00:00 resumed at output 901 (step 28832) on 2 native threads\n")
        f.write(progress("12:05:00", 905, 90.5))
    assert progress_of(run)["pace"] is None and progress_of(run)["hours_left"] is None
    (run / "status.json").write_text(json.dumps({"status": "finished", "outputs": 1000}))
    done = progress_of(run)
    assert done["done"] == 1.0 and done["pace"] is None
    # not a run: a clear error, no traceback
    assert main(["status", str(tmp_path)]) == 2
    assert "is neither a run directory" in capsys.readouterr().err
