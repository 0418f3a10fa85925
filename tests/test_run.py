"""The compaction driver end to end on the smoke preset: run directory contents, frames, figures,
and resumption after SIGKILL and SIGTERM giving the series of an uninterrupted run, byte for
byte."""

from __future__ import annotations

import io
import json
import os
import re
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
from grancd import digest
from grancd.observe import measure
from grancd.provenance import source_commit
from grancd.simulation import SERIES_COLUMNS, StopNotReached, _Progress, read_series

CLI = [sys.executable, "-m", "grancd.cli"]


def _run_preset(name: str, out, timeout: float):
    """`grancd run --preset NAME --out OUT --quiet` as a user runs it; the run directory."""
    done = subprocess.run(
        [*CLI, "run", "--preset", name, "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    return _run_preset("smoke", tmp_path_factory.mktemp("runs") / "smoke", 600)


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
    assert f"# source_commit = {source_commit()}\n" in text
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
    out = _run_preset("quick", tmp_path / "quick", 3600)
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
    for name in ("phi_strain", "stress_phi", "stress_strain", "z_phi", "packing", "force_network"):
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
    # the compute time adds up over the two sessions
    timing = json.loads((out / "timing.json").read_text())
    uninterrupted = json.loads((smoke_run / "timing.json").read_text())
    assert timing["sessions"] == 2 and uninterrupted["sessions"] == 1
    assert timing["outputs"] == uninterrupted["outputs"] == len(grancd.load(out))
    assert timing["cpu_seconds"] > 0.5 * uninterrupted["cpu_seconds"]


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
    assert not (tmp_path / "run" / "frames").exists(), "frames off: no frames directory"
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


# ------------------------------------------------------------------------------ how a run ends


def _status(out) -> dict:
    return json.loads((out / "status.json").read_text())


def _rows(out) -> int:
    return len((out / "series.csv").read_text().splitlines()) - 1


def _checkpoint_outputs(out) -> int:
    with np.load(out / "checkpoint" / "state.npz") as f:
        return json.loads(bytes(f["progress"]).decode())["output"]


@pytest.mark.parametrize(
    ("error", "status"),
    [
        (RuntimeError("disk on fire"), "failed"),
        (grancd.ConfigError("invalid value for `x`: 1 (allowed: 2)"), "failed"),
        (grancd.SolverError("contact 7 of particle 3 did not converge"), "failed"),
        (KeyboardInterrupt(), "interrupted"),
    ],
    ids=["RuntimeError", "ConfigError", "SolverError", "KeyboardInterrupt"],
)
def test_every_exception_ends_with_its_status_and_keeps_the_outputs(tmp_path, error, status):
    """An exception at output 3 (raised by the on_output hook, so any exception type can be
    injected mid-run) is recorded in status.json and log.txt; the 4 outputs written and the
    checkpoint of output 2 (checkpoint_every = 2) stay."""
    cfg = grancd.Config.preset("smoke").with_overrides(
        {"output.frames": False, "output.checkpoint_every": 2}
    )
    out = tmp_path / "run"

    def on_output(system, state) -> None:
        if _rows(out) == 4:
            raise error

    with pytest.raises(type(error)):
        grancd.Simulation(cfg, out).run(on_output=on_output)
    st = _status(out)
    assert st["status"] == status
    assert _rows(out) == 4 and _checkpoint_outputs(out) == 3
    assert st["outputs"] == 4
    log = (out / "log.txt").read_text()
    if status == "failed":
        assert st["reason"] == str(error) and st["error"] == type(error).__name__
        assert st["checkpoint_outputs"] == 3 and st["steps"] == 3 * cfg.steps_per_output()
        assert (
            f"failed after step {st['steps']}, 4 outputs written, last checkpoint: output 2: "
            f"{type(error).__name__}: {error}" in log
        )
        with np.load(out / "checkpoint" / "failure_state.npz") as f:
            assert f["positions"].shape == (2 * cfg.packing.n * cfg.mesh.nodes_per_disk,)
    else:
        assert st["reason"] == "KeyboardInterrupt" and "stopped by KeyboardInterrupt" in log


def test_an_inverted_element_fails_the_run_naming_particle_and_element(tmp_path) -> None:
    """Ten times the smoke wall speed crushes the disks: the native step raises SolverError;
    the run ends "failed" with the core's message (step, element, particle) in status.json and
    log.txt, its outputs and last checkpoint kept."""
    cfg = grancd.Config.preset("smoke").with_overrides(
        {
            "loading.stop_phi": 0.999,
            "loading.wall_speed": 0.35,
            "output.every": 0.005,
            "output.frames": False,
        }
    )
    out = tmp_path / "run"
    with pytest.raises(grancd.SolverError, match=r"element \d+ of particle \d+") as err:
        grancd.Simulation(cfg, out).run()
    st = _status(out)
    assert st["status"] == "failed" and st["reason"] == str(err.value)
    assert st["error"] == "SolverError" and st["outputs"] == _rows(out) > 5
    assert st["checkpoint_outputs"] == _checkpoint_outputs(out) >= st["outputs"] - 10
    last = (out / "log.txt").read_text().splitlines()[-1]
    assert re.search(
        r"failed after step \d+, .*: SolverError: element inverted: element \d+ of "
        r"particle \d+ has J = .* at step \d+$",
        last,
    ), last


def test_stop_phi_not_above_the_meshed_initial_phi_is_a_config_error(tmp_path, monkeypatch):
    """The configuration knows the Φ of the meshed disks (Φ0 for a generated packing, the disks'
    Φ times the inscribed polygons' share, n_b sin(2π/n_b) / 2π, for given particles); the run
    checks the Φ it measures, before the first step."""
    cfg = grancd.Config.preset("smoke")
    assert cfg.initial_phi() == 0.70
    for stop_phi in (0.5, 0.7):
        with pytest.raises(grancd.ConfigError, match=rf"`loading.stop_phi`: {stop_phi} .*> 0.7000"):
            cfg.replace("loading.stop_phi", stop_phi)
    assert cfg.replace("loading.stop_phi", 0.7001).loading.stop_phi == 0.7001
    particles = cfg.with_overrides(
        {"packing.particles": [[0.05, 0.05, 0.01]], "box.width": 0.1, "box.height": 0.1}
    )
    phi_meshed = np.pi * 1e-4 / 1e-2 * 12 / (2 * np.pi) * np.sin(2 * np.pi / 12)
    assert particles.initial_phi() == pytest.approx(phi_meshed, rel=1e-12)
    # were the prediction too low, the measured Φ of output 0 still stops the run
    monkeypatch.setattr(grancd.Config, "initial_phi", lambda self: 0.5)
    out = tmp_path / "run"
    with pytest.raises(grancd.ConfigError, match=r"`loading.stop_phi`: 0.69 .*> 0.700000, the "):
        grancd.Simulation(cfg.replace("loading.stop_phi", 0.69), out).run()
    st = _status(out)
    assert st["status"] == "failed" and st["error"] == "ConfigError" and st["steps"] == 0
    assert "loading.stop_phi" in st["reason"] and _rows(out) == 0


def test_max_strain_ends_a_run_that_cannot_reach_stop_phi(tmp_path) -> None:
    """The smoke packing never reaches Φ = 0.99 (its elements invert at Φ ≈ 0.95); with
    max_strain = 0.05 the run ends "failed" at the first output at or past ε = 0.05, with the
    reason, and a resume re-checks before stepping: no further output."""
    cfg = grancd.Config.preset("smoke").with_overrides(
        {"loading.stop_phi": 0.99, "loading.max_strain": 0.05, "output.frames": False}
    )
    out = tmp_path / "run"
    with pytest.raises(StopNotReached, match="stop_phi not reached by max_strain"):
        grancd.Simulation(cfg, out).run()
    s = read_series(out / "series.csv")
    assert s["strain"][-1] >= 0.05 > s["strain"][-2]
    st = _status(out)
    assert st["status"] == "failed" and st["outputs"] == len(s["strain"]) == _checkpoint_outputs(
        out
    )
    assert st["reason"] == (
        f"stop_phi not reached by max_strain: phi {s['phi'][-1]:.6f} < stop_phi 0.99 at strain "
        f"{s['strain'][-1]:.6f} >= max_strain 0.05"
    )
    assert not (out / "final.vtu").exists()
    before = (out / "series.csv").read_bytes()
    with pytest.raises(StopNotReached):
        grancd.resume(out)
    assert (out / "series.csv").read_bytes() == before


def test_presets_stop_well_before_the_default_max_strain() -> None:
    """Φ = Φ0 e^ε ⟨J⟩ (the box keeps its width): each preset reaches its stop_phi before
    ε = max_strain = 1 unless its particles lose more than half their area."""
    for name in grancd.Config.presets():
        cfg = grancd.Config.preset(name)
        assert cfg.loading.max_strain == 1.0
        j_needed = cfg.loading.stop_phi / (cfg.initial_phi() * np.exp(1.0))
        assert 0.40 < j_needed < 0.48, name


# ------------------------------------------------------------------------------ progress


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _progress_states(cfg, n: int):
    """``n`` measured states of a short smoke run, with their step reports."""
    system = cfg.build_system(cfg.make_packing())
    height0 = cfg.resolved_box()[1]
    for _ in range(n):
        system.advance(cfg.steps_per_output())
        yield measure(system, height0, 2, system.take_interval()), system.last_report()


def test_progress_writes_nothing_per_update_off_a_terminal() -> None:
    """Off a terminal (a log file, a pipe) the bar is not drawn at all; log.txt gets a progress
    line when ``log_every`` seconds have passed since the last one."""
    cfg = grancd.Config.preset("smoke")
    clock, lines, stream = _Clock(), [], io.StringIO()
    progress = _Progress(
        cfg, lines.append, terminal=True, log_every=60.0, stream=stream, clock=clock
    )
    with progress:
        for k, (state, report) in enumerate(_progress_states(cfg, 8), start=1):
            clock.now = 25.0 * k  # an output every 25 s: lines at 75 s (>= 60 after 0) and 150 s
            progress.update(state, report, k)
    assert stream.getvalue() == "" and progress.bar is None
    assert [line.split(",")[0] for line in lines] == ["progress: output 3", "progress: output 6"]
    assert "of the way to the stop; eps=" in lines[0] and "phi=0.7" in lines[0]


def test_progress_bar_is_drawn_on_a_terminal() -> None:
    cfg = grancd.Config.preset("smoke")
    stream = _Terminal()
    with _Progress(cfg, [].append, terminal=True, log_every=60.0, stream=stream) as progress:
        for k, (state, report) in enumerate(_progress_states(cfg, 2), start=1):
            progress.update(state, report, k)
    assert progress.bar is not None and "eps=" in stream.getvalue() and "\r" in stream.getvalue()
    quiet = _Terminal()
    with _Progress(cfg, [].append, terminal=False, log_every=60.0, stream=quiet) as progress:
        assert progress.bar is None
    assert quiet.getvalue() == ""


def test_run_with_progress_off_a_terminal_logs_lines_only(tmp_path, capsys) -> None:
    """A run asked for progress with standard error captured (not a terminal) writes nothing
    there, and log.txt gets a progress line per output with ``progress_log_every = 0``."""
    cfg = grancd.Config.preset("smoke").with_overrides(
        {"loading.stop_phi": 0.72, "output.frames": False}
    )
    run = grancd.Simulation(cfg, tmp_path / "run", progress_log_every=0.0).run(progress=True)
    assert capsys.readouterr().err == ""
    log = (tmp_path / "run" / "log.txt").read_text()
    outputs = [int(m) for m in re.findall(r"progress: output (\d+),", log)]
    assert outputs == list(range(1, len(run)))


def test_a_reader_holding_results_h5_does_not_stop_the_run(tmp_path, monkeypatch) -> None:
    """Another process reading a running run's results.h5 (an export, an analysis) holds its
    HDF5 lock for a while: the run waits for it and goes on; without the wait it fails."""
    cfg = grancd.Config.preset("smoke").with_overrides(
        {"loading.stop_phi": 0.72, "output.frames": False}
    )
    reader = (
        "import h5py, sys, time\n"
        "f = h5py.File(sys.argv[1], 'r')\n"
        "print('open', flush=True)\n"
        "time.sleep(1.5)\n"
    )

    def hold_after_first_output(out, holders):
        def hook(system, state) -> None:
            if holders:
                return
            proc = subprocess.Popen(
                [sys.executable, "-c", reader, str(out / "results.h5")],
                stdout=subprocess.PIPE,
                text=True,
            )
            assert proc.stdout.readline().strip() == "open"
            holders.append(proc)

        return hook

    out, holders = tmp_path / "waits", []
    run = grancd.Simulation(cfg, out).run(on_output=hold_after_first_output(out, holders))
    assert holders[0].wait(timeout=60) == 0
    assert run.status == "finished"
    with h5py.File(out / "results.h5") as h5:
        assert sum(name.startswith("output_") for name in h5) == len(run) > 2
    monkeypatch.setattr(grancd.simulation, "RESULTS_LOCK_WAIT", 0.0)
    out, holders = tmp_path / "fails", []
    with pytest.raises(BlockingIOError):
        grancd.Simulation(cfg, out).run(on_output=hold_after_first_output(out, holders))
    holders[0].wait(timeout=60)
    assert _status(out)["status"] == "failed"


# ------------------------------------------------------------------------------ kill anywhere

#: About 17 outputs (a second of stepping), a checkpoint every 3 and a frame every 2 outputs, a
#: non-affine map on the way.
KILL_CONFIG = """preset = "smoke"
[loading]
stop_phi = 0.73
[output]
checkpoint_every = 3
frames_every = 2
[analysis]
nonaffine_map_phi = [0.72]
"""
FIGURES = [
    "phi_strain.png",
    "stress_phi.png",
    "stress_strain.png",
    "z_phi.png",
    "packing.png",
    "force_network.png",
]


@pytest.fixture(scope="module")
def kill_reference(tmp_path_factory):
    """The uninterrupted run of KILL_CONFIG by `grancd run` (figures included)."""
    root = tmp_path_factory.mktemp("kill")
    config = root / "run.toml"
    config.write_text(KILL_CONFIG)
    out = root / "reference"
    done = subprocess.run(
        [*CLI, "run", str(config), "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    return config, out


def _h5_contents(path) -> dict:
    items = {}
    with h5py.File(path) as h5:

        def visit(name, obj) -> None:
            items[name] = obj[()] if isinstance(obj, h5py.Dataset) else None
            items[f"{name}@attrs"] = {k: np.asarray(v).tolist() for k, v in obj.attrs.items()}

        h5.visititems(visit)
    return items


def _assert_same_digest(out, reference) -> None:
    for name in (digest.OBSERVABLES, digest.PARTICLE_STRESS):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name
    got, want = digest.read_maps(out), digest.read_maps(reference)
    assert len(got) == len(want) >= 1
    for a, b in zip(got, want, strict=True):
        assert set(a) == set(b)
        for key in b:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def _assert_same_run(out, reference) -> None:
    for name in ("series.csv", "frames.pvd", "final.vtu"):
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name
    _assert_same_digest(out, reference)
    got, want = _h5_contents(out / "results.h5"), _h5_contents(reference / "results.h5")
    assert list(got) == list(want)
    for key, value in want.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(got[key], value, err_msg=key)
        else:
            assert got[key] == value, key
    status, expected = _status(out), _status(reference)
    assert (status["status"], status["outputs"], status["reason"]) == (
        "finished",
        expected["outputs"],
        expected["reason"],
    )
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert figures == sorted(p.name for p in (reference / "figures").iterdir())
    assert set(FIGURES) <= set(figures)


def _killed_at(config, out, point: str, env: dict[str, str] | None = None) -> bool:
    """Run `grancd run` killed (SIGKILL) at crash point ``point`` (``env``: more environment
    variables); False if the run ended before reaching the point."""
    killed = subprocess.run(
        [*CLI, "run", str(config), "--out", str(out), "--quiet"],
        env={**os.environ, **(env or {}), "GRANCD_CRASH_AT": point},
        capture_output=True,
        text=True,
        timeout=300,
    )
    if killed.returncode == 0:
        return False
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    return True


def _resume(out, env: dict[str, str] | None = None) -> None:
    done = subprocess.run(
        [*CLI, "resume", str(out), "--quiet"],
        env={**os.environ, **(env or {})},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr


def _kill_and_resume(config, reference, out, point: str) -> bool:
    """`grancd run` killed at crash point ``point``, then `grancd resume`, compared with the
    reference; False if the run ended before reaching the point."""
    if not _killed_at(config, out, point):
        return False
    _resume(out)
    _assert_same_run(out, reference)
    return True


@pytest.mark.parametrize("point", ["packing:1", "checkpoint:3", "final_frame:1", "figure:2"])
def test_resume_after_a_kill_at_each_phase_gives_the_uninterrupted_run(
    kill_reference, tmp_path, point
) -> None:
    """SIGKILL during set-up (no checkpoint yet: the run starts again), between a checkpoint
    and its status (outputs past the previous checkpoint are redone), after the last output met
    stop_phi but before the run was recorded as finished (`final_frame`: `resume` used to step
    on past stop_phi), and while the figures are written: `grancd resume` ends with the files
    of the uninterrupted run. The slow test below kills at every crash point."""
    config, reference = kill_reference
    assert _kill_and_resume(config, reference, tmp_path / "run", point)


def test_resume_sizes_the_thread_pool_from_output_threads(kill_reference, tmp_path) -> None:
    """`grancd resume` sizes the native pool from ``output.threads`` before anything native
    runs (it used to build the system first, which started the pool at rayon's default size and
    ignored the setting). RAYON_NUM_THREADS = 5 is that default here, so the requested 3 is
    seen only if the setting is applied first. The series is the reference's: the thread count
    does not change results."""
    _, reference = kill_reference
    config = tmp_path / "run.toml"
    config.write_text(KILL_CONFIG.replace("[output]\n", "[output]\nthreads = 3\n"))
    out = tmp_path / "run"
    env = {"RAYON_NUM_THREADS": "5"}
    assert _killed_at(config, out, "checkpoint:3", env)
    _resume(out, env)
    log = (out / "log.txt").read_text()
    assert "warning: output.threads" not in log
    # the resumed session names the code that continued the run
    code = re.escape(f"grancd {grancd.__version__} at {source_commit()}")
    assert re.search(rf"resumed at output \d+ \(step \d+\) on 3 native threads, {code}", log), log
    assert (out / "series.csv").read_bytes() == (reference / "series.csv").read_bytes()


def test_a_run_without_its_results_h5_resumes_and_keeps_its_digest(
    kill_reference, tmp_path
) -> None:
    """What an export keeps of a run stopped part-way (no results.h5: the checkpoint, series
    and digest) resumes and ends with the uninterrupted run's series and digest, byte for byte,
    without writing a partial results.h5."""
    config, reference = kill_reference
    out = tmp_path / "run"
    assert _killed_at(config, out, "checkpoint:3")
    (out / "results.h5").unlink()
    _resume(out)
    assert (out / "series.csv").read_bytes() == (reference / "series.csv").read_bytes()
    _assert_same_digest(out, reference)
    assert not (out / "results.h5").exists()
    assert "going on with the digest alone" in (out / "log.txt").read_text()
    assert _status(out)["status"] == "finished"


#: Bytes of an HDF5 superblock of version 0 (h5py's default), the root group's entry included.
SUPERBLOCK_V0 = 96


def test_a_results_h5_damaged_by_the_kill_is_rebuilt_or_set_aside(kill_reference, tmp_path) -> None:
    """A SIGKILL in the middle of an HDF5 write can leave results.h5 with its superblock from
    the flush before (CI met it: deleting the group written after the checkpoint failed with
    "address of object past end of allocation"). Made here by killing after the 5th results
    write (output 4; the checkpoint is at output 4) and putting back the superblock the file had
    after the 4th. `resume` rebuilds results.h5 from outputs 0-3 and ends as the uninterrupted
    run, byte for byte. A file that no longer opens (cut short) is kept aside and the run goes
    on with its digest alone."""
    config, reference = kill_reference
    before, out = tmp_path / "before", tmp_path / "run"
    assert _killed_at(config, before, "results:4") and _killed_at(config, out, "results:5")
    old = (before / "results.h5").read_bytes()
    assert old[8] == 0, "superblock version 0 expected"
    damaged = bytearray((out / "results.h5").read_bytes())
    damaged[:SUPERBLOCK_V0] = old[:SUPERBLOCK_V0]
    (out / "results.h5").write_bytes(damaged)
    (tmp_path / "probe.h5").write_bytes(damaged)
    # the damage is the CI's kind: the group after the checkpoint cannot be deleted in place
    # (HDF5 words it "past end of allocation" or "adjustment for EOA" by version)
    with (
        h5py.File(tmp_path / "probe.h5", "a") as h5,
        pytest.raises((KeyError, OSError), match="EOA|end of allocation"),
    ):
        del h5["output_000004"]
    _resume(out)
    log = (out / "log.txt").read_text()
    assert "results.h5 was left damaged by the interruption" in log
    assert "rebuilt from its outputs 0-3" in log
    _assert_same_run(out, reference)

    cut = tmp_path / "cut"
    assert _killed_at(config, cut, "checkpoint:3")
    size = (cut / "results.h5").stat().st_size
    os.truncate(cut / "results.h5", size // 2)
    _resume(cut)
    assert (cut / "series.csv").read_bytes() == (reference / "series.csv").read_bytes()
    _assert_same_digest(cut, reference)
    assert not (cut / "results.h5").exists()
    assert (cut / "results.damaged.h5").stat().st_size == size // 2
    log = (cut / "log.txt").read_text()
    assert "kept aside as results.damaged.h5; going on with the digest alone" in log
    assert "restored from an export" not in log
    assert _status(cut)["status"] == "finished"


def test_a_checkpoint_without_the_digest_resumes_from_results_h5(kill_reference, tmp_path) -> None:
    """A checkpoint written before checkpoints kept the digest: the digest of the outputs
    before it is rebuilt from results.h5, and the run ends with the uninterrupted digest."""
    config, reference = kill_reference
    for name in ("old", "bare"):
        out = tmp_path / name
        assert _killed_at(config, out, "checkpoint:3")
        ckpt = out / "checkpoint" / "state.npz"
        with np.load(ckpt) as f:
            arrays = {k: f[k] for k in f.files if k not in digest.STATE_KEYS}
        np.savez(ckpt, **arrays)
        for file in digest.FILES:
            (out / file).unlink()
    _resume(tmp_path / "old")
    _assert_same_run(tmp_path / "old", reference)
    # neither results.h5 nor the digest's state: refused before any work, nothing rewritten
    bare = tmp_path / "bare"
    (bare / "results.h5").unlink()
    series = (bare / "series.csv").read_bytes()
    done = subprocess.run([*CLI, "resume", str(bare)], capture_output=True, text=True, timeout=60)
    assert done.returncode != 0
    assert "neither results.h5 nor a checkpoint that keeps the digest" in done.stderr
    assert (bare / "series.csv").read_bytes() == series


@pytest.mark.slow
def test_resume_after_a_kill_at_every_crash_point(kill_reference, tmp_path) -> None:
    """Every crash point of the run in turn, set-up to the last figure (75 of them: config,
    packing, a series row, a results group and a digest row per output, the frames, the
    checkpoints and status writes, the final frame, the figures)."""
    config, reference = kill_reference
    k = 1
    while _kill_and_resume(config, reference, tmp_path / f"kill{k}", f"*:{k}"):
        k += 1
    assert k == 76


def test_a_run_from_before_the_predictor_option_resumes_with_the_constant_predictor(
    tmp_path,
) -> None:
    """A run directory's config.toml names every solver key of the grancd that wrote it; one
    without `solver.predictor` was made with the constant predictor, and resumes with it."""
    from grancd.simulation import _legacy_predictor

    old = tmp_path / "old.toml"
    old.write_text('preset = "smoke"\n[solver]\ndt = 0.0002\nnewton_tol_v = 1e-06\n')
    assert _legacy_predictor(old) == "constant"
    new = tmp_path / "new.toml"
    new.write_text('[solver]\ndt = 0.0002\npredictor = "adaptive"\n')
    assert _legacy_predictor(new) is None
    bare = tmp_path / "bare.toml"
    bare.write_text('preset = "smoke"\n')
    assert _legacy_predictor(bare) is None
