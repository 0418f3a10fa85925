"""The main job of the README (``grancd demo``) end to end: files, frames readable by meshio
with their fields, and the force against 2D Hertz."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np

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
