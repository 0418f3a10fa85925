"""The compaction driver end to end on the smoke preset: run directory contents, frames, figures,
and resumption after SIGKILL and SIGTERM giving the series of an uninterrupted run, byte for
byte."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import h5py
import meshio
import numpy as np
import pytest

import grancd
from grancd.simulation import SERIES_COLUMNS

CLI = [sys.executable, "-m", "grancd.cli"]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "smoke"
    done = subprocess.run(
        [*CLI, "run", "--preset", "smoke", "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    return out


def test_run_directory_contract(smoke_run) -> None:
    run = grancd.load(smoke_run)
    assert run.status == "finished"
    assert list(run.series) == SERIES_COLUMNS
    s = run.series
    cfg = run.config
    assert s["phi"][-1] >= cfg.loading.stop_phi
    assert s["phi"][-2] < cfg.loading.stop_phi
    # an output every k whole steps (the nearest to `output.every` of wall travel), never a
    # shortened step; the wall travel recorded is the one reached
    k = cfg.steps_per_output()
    assert k == round(cfg.output.every / (cfg.loading.wall_speed * cfg.solver.dt))
    # without step cuts (the smoke run has none) outputs lie on the dt grid
    assert run.series["dt"][1:].min() == cfg.solver.dt
    np.testing.assert_allclose(
        s["wall_displacement"],
        cfg.loading.wall_speed * cfg.solver.dt * k * s["output"],
        rtol=1e-9,
        atol=1e-12,
    )
    assert np.all(s["step"] >= k * s["output"])
    np.testing.assert_allclose(
        s["strain"], -np.log(1 - s["wall_displacement"] / cfg.resolved_box()[1]), rtol=1e-12
    )
    assert np.all(np.diff(s["phi"]) > -1e-3)
    # every step's end geometry, re-detected: no node deeper than 1 % of the shortest segment
    assert s["max_penetration"].max() < 0.01 * _shortest_segment(smoke_run)
    text = (smoke_run / "config.toml").read_text()
    assert "grancd_version" in text and "config_hash" in text and "threads" in text
    assert grancd.Config.from_toml(smoke_run / "config.toml") == cfg
    log = (smoke_run / "log.txt").read_text()
    assert "finished: phi" in log
    # the run starts at Φ0: the meshes' packing fraction, the disks' is Φ0 / 0.9549 (12-gons)
    assert s["phi"][0] == pytest.approx(cfg.packing.phi0, abs=1e-10)
    assert "phi0 = 0.700000 (meshes; the disks' phi = 0.733038)" in log


def _energy_balance_error(series) -> tuple[np.ndarray, np.ndarray]:
    """Per output: wall work in, and what the state columns and dissipations do not account for
    (the energies are state columns; the budget's terms are sums over the interval)."""
    from grancd.simulation import ENERGY_COLUMNS

    dissipated = sum(series[k] for k in ENERGY_COLUMNS if k.endswith("_dissipation"))
    stored = np.diff(series["kinetic_energy"]) + np.diff(series["elastic_energy"])
    work = (series["wall_work"] + series["external_work"])[1:]
    return work, work - stored - dissipated[1:]


def test_energy_budget_closes_at_every_output(smoke_run) -> None:
    s = grancd.load(smoke_run).series
    work, error = _energy_balance_error(s)
    loaded = work > 1e-3 * work.max()
    assert loaded.sum() >= 10
    # the first law from independent pieces: energies of the end states against the sums of
    # wall work and dissipations over each interval (measured ~1e-9 of the wall work)
    assert np.all(np.abs(error[loaded]) <= 0.01 * work[loaded])
    assert np.all(s["friction_dissipation"] >= 0.0)
    assert np.all(np.abs(s["energy_residual"]) <= 1e-6 * max(work.max(), 1e-30))


def _shortest_segment(run_dir) -> float:
    """Shortest boundary segment of a run's meshed particles (m)."""
    data = np.load(run_dir / "packing.npz")
    n_b = grancd.load(run_dir).config.mesh.n_boundary
    return float(2.0 * data["radii"].min() * np.sin(np.pi / n_b))


@pytest.mark.slow
def test_quick_preset_balances_energy_and_keeps_contacts_shallow(tmp_path) -> None:
    """The quick preset (50 disks to Φ = 0.90): after jamming every output's energy budget closes
    to 1 % of its wall work (measured 1e-9), and no step leaves a node deeper than 1 % of the
    shortest boundary segment on the re-detected end-of-step geometry."""
    out = tmp_path / "quick"
    done = subprocess.run(
        [*CLI, "run", "--preset", "quick", "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=3600,
    )
    assert done.returncode == 0, done.stderr
    run = grancd.load(out)
    s = run.series
    work, error = _energy_balance_error(s)
    e_star = run.config.material.E / (1 - run.config.material.nu**2)
    jammed = s["sigma_yy_top"][1:] > 1e-4 * e_star
    assert jammed.sum() >= 50
    assert np.all(np.abs(error[jammed]) <= 0.01 * work[jammed])
    assert s["max_penetration"].max() < 0.01 * _shortest_segment(out)
    assert s["unguarded_steps"].sum() == 0


def test_results_frames_and_figures(smoke_run) -> None:
    run = grancd.load(smoke_run)
    n = run.config.packing.n
    with h5py.File(smoke_run / "results.h5") as h5:
        assert len(h5) == len(run)
        last = h5[f"output_{len(run) - 1:06d}"]
        assert last["particle_stress"].shape == (n, 2, 2)
        assert last["particle_area"].shape == (n,)
        assert last.attrs["phi"] == pytest.approx(run.series["phi"][-1], rel=1e-15)
        assert "force_n" in last["contacts"]
    pvd = ET.parse(smoke_run / "frames.pvd").getroot()
    files = [d.attrib["file"] for d in pvd.iter("DataSet")]
    assert len(files) >= 2
    frame = meshio.read(smoke_run / files[-1])
    assert {"displacement", "particle"} <= set(frame.point_data)
    assert {"cauchy", "J", "particle"} <= set(frame.cell_data)
    assert frame.cell_data["particle"][0].max() == n - 1
    done = subprocess.run([*CLI, "plot", str(smoke_run)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    for name in ("phi_strain", "stress_phi", "stress_strain", "z_phi", "packing"):
        assert (smoke_run / "figures" / f"{name}.png").stat().st_size > 5_000


def _wait_for_outputs(out, outputs: int, proc, timeout: float = 300) -> None:
    t0 = time.time()
    while time.time() - t0 < timeout:
        status = out / "status.json"
        if status.exists():
            try:
                if json.loads(status.read_text()).get("outputs", 0) >= outputs:
                    return
            except json.JSONDecodeError:
                pass
        assert proc.poll() is None, "run ended before it could be interrupted"
        time.sleep(0.05)
    raise AssertionError("timed out waiting for outputs")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_resume_after_signal_gives_identical_series(smoke_run, tmp_path, sig) -> None:
    out = tmp_path / "interrupted"
    proc = subprocess.Popen(
        [*CLI, "run", "--preset", "smoke", "--out", str(out), "--quiet", "--no-plot"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    _wait_for_outputs(out, 21, proc)
    os.kill(proc.pid, sig)
    proc.wait(timeout=60)
    if sig == signal.SIGTERM:
        assert proc.returncode == 130
        assert json.loads((out / "status.json").read_text())["status"] == "interrupted"
        assert "stopped by SIGTERM" in (out / "log.txt").read_text()
    else:
        assert proc.returncode == -signal.SIGKILL
    rows_before = len((out / "series.csv").read_text().splitlines())
    assert 1 < rows_before < len((smoke_run / "series.csv").read_text().splitlines())
    done = subprocess.run(
        [*CLI, "resume", str(out), "--quiet"], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr
    assert (out / "series.csv").read_bytes() == (smoke_run / "series.csv").read_bytes()
    assert "resumed at output" in (out / "log.txt").read_text()


def test_existing_run_directory_is_refused(smoke_run) -> None:
    with pytest.raises(grancd.ConfigError, match="already holds a run"):
        grancd.Simulation(grancd.Config.preset("smoke"), smoke_run).run()


def test_run_from_touching_particles_logs_the_cleaning_and_both_phis(tmp_path) -> None:
    """User particles saved to printed precision (disk 0 crosses the left wall by 1.2e-10 m, disks
    0 and 1 overlap by 2e-7 r and touch the floor) run after cleaning; log.txt says what was
    changed and gives both the disks' and the meshes' packing fraction, the latter being the
    series' first phi."""
    r = 0.01
    rows = [[r - 1.2e-10, r, r], [3 * r - 2e-7 * r - 1.2e-10, r, r], [0.045, 0.035, 0.008]]
    cfg = grancd.Config.preset("smoke").with_overrides(
        {
            "packing.particles": rows,
            "box.width": 0.06,
            "box.height": 0.05,
            "loading.stop_phi": None,
            "loading.stop_wall_displacement": 7e-4,
            "output.frames": False,
        }
    )
    run = grancd.Simulation(cfg, tmp_path / "run").run()
    assert run.status == "finished" and len(run) >= 3
    log = (tmp_path / "run" / "log.txt").read_text()
    packing = cfg.make_packing()
    assert packing.cleaning is not None
    assert f"particles cleaned: {packing.cleaning.describe()}" in log
    assert "1 overlapping pairs (largest overlap 2e-07 of the smaller radius)" in log
    assert "2 disks crossing or touching a wall (largest 1.2e-10 m = 1.2e-08 r)" in log
    phi0 = run.series["phi"][0]
    assert phi0 == pytest.approx(packing.mesh_phi(12), rel=1e-12) and phi0 < packing.phi
    assert f"phi0 = {phi0:.6f} (meshes; the disks' phi = {packing.phi:.6f})" in log


def test_on_output_callback_sees_every_output(tmp_path) -> None:
    """``Simulation.run(on_output=...)`` is called after each output is written, with the
    native system and the measured state of that output (what bench/compaction.py reads)."""
    cfg = grancd.Config.preset("smoke").with_overrides(
        {"loading.stop_phi": 0.72, "output.frames": False}
    )
    seen = []

    def on_output(system, state) -> None:
        seen.append((system.step, system.totals()["steps"], state.phi))

    run = grancd.Simulation(cfg, tmp_path / "run").run(on_output=on_output)
    s = run.series
    assert len(seen) == len(s["output"])
    np.testing.assert_array_equal([x[0] for x in seen], s["step"])
    np.testing.assert_array_equal([x[1] for x in seen], s["step"])
    np.testing.assert_allclose([x[2] for x in seen], s["phi"], rtol=1e-12)


def test_packing_of_user_particles_round_trips_without_pickles(tmp_path) -> None:
    """A run from user-given particles (no seed, no size bounds) can be resumed: its packing
    file is read back with plain ``np.load``."""
    from grancd.simulation import _packing_arrays, _packing_from_arrays

    user = grancd.Packing.from_particles([[0.02, 0.02, 0.01], [0.05, 0.02, 0.012]], (0.08, 0.05))
    generated = grancd.Packing.generate(n=6, phi0=0.5, box=(0.1, 0.1), seed=3)
    for packing in (user, generated):
        np.savez(tmp_path / "packing.npz", **_packing_arrays(packing))
        with np.load(tmp_path / "packing.npz") as f:  # allow_pickle is False by default
            back = _packing_from_arrays(dict(f))
        np.testing.assert_array_equal(back.centers, packing.centers)
        np.testing.assert_array_equal(back.radii, packing.radii)
        assert (back.box, back.seed, back.d_min, back.d_max) == (
            packing.box,
            packing.seed,
            packing.d_min,
            packing.d_max,
        )
