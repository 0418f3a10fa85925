"""``grancd sweep``: a grid of smoke runs on the local process pool and on a real Dask
LocalCluster (identical summaries), skipping of finished points, retry of failed ones, resume of
an interrupted one, and the validation of sweep files."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
import re
import shutil
import signal
import time

import numpy as np
import pytest

import grancd
from grancd import simulation
from grancd.analysis import jamming_load, jamming_point
from grancd.cli import main
from grancd.errors import ConfigError
from grancd.sweep import (
    METRIC_COLUMNS,
    SweepSpec,
    comparable,
    points,
    read_summary,
    run_sweep,
)

# The smoke preset stopped at Φ = 0.77, jammed for both frictions (its meshes start at Φ0 =
# 0.70; 0.74 was enough when they started at 0.668): ≈ 3 s a point.
HEADER = 'preset = "smoke"\n[overrides]\n"loading.stop_phi" = 0.77\n'
FRICTION_GRID = '[grid]\n"contact.friction" = [0.0, 0.4]\n'
#: Native threads of each of two workers.
THREADS = max(1, len(os.sched_getaffinity(0)) // 2)


def write_sweep(folder: pathlib.Path, out: str, body: str, header: str = HEADER) -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "sweep.toml"
    path.write_text(f'out = "{out}"\n' + header + body)
    return path


def snapshot(folder: pathlib.Path) -> dict[str, tuple[int, int]]:
    return {
        str(f.relative_to(folder)): (f.stat().st_mtime_ns, f.stat().st_size)
        for f in folder.rglob("*")
        if f.is_file()
    }


@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory):
    """The friction grid (2 points) on the local process pool with 2 workers."""
    folder = tmp_path_factory.mktemp("pool")
    spec = SweepSpec.from_toml(write_sweep(folder, "runs/pool", FRICTION_GRID))
    t0 = time.perf_counter()
    results = run_sweep(spec, workers=2)
    return folder / "sweep.toml", spec, results, time.perf_counter() - t0


def test_pool_sweep_runs_every_point(pool_sweep) -> None:
    path, spec, results, _ = pool_sweep
    assert spec.out == (path.parent / "runs" / "pool").resolve()  # relative to the sweep file
    assert [r.status for r in results] == ["finished", "finished"]
    assert [r.attempts for r in results] == [1, 1]
    assert [r.values for r in results] == [{"contact.friction": 0.0}, {"contact.friction": 0.4}]
    rows = read_summary(spec.out / "summary.csv")
    header = (spec.out / "summary.csv").read_text().splitlines()[0].split(",")
    assert header == ["index", "contact.friction", *METRIC_COLUMNS]
    assert [row["index"] for row in rows] == ["0", "1"]
    assert len({row["hash"] for row in rows}) == 2
    phis = []
    for row, result in zip(rows, results, strict=True):
        assert row["status"] == "finished" and row["error"] == "" and row["attempts"] == "1"
        point_dir = spec.out / "points" / row["hash"]
        assert result.path == point_dir
        assert json.loads((point_dir / "point.json").read_text())["values"] == {
            "contact.friction": float(row["contact.friction"])
        }
        run = grancd.load(point_dir)
        assert run.status == "finished"
        assert run.config.hash() == row["hash"]
        assert f"# threads = {THREADS}\n" in (point_dir / "config.toml").read_text()
        assert run.config.contact.friction == float(row["contact.friction"])
        assert run.config.loading.stop_phi == 0.77  # [overrides] applied to every point
        s = run.series
        stress = s["sigma_yy_top"] / run.config.material.E_star
        load = jamming_load(s) / run.config.material.E_star  # the load crossing the packing
        jp = jamming_point(s["strain"], s["phi"], load, run.config.analysis.jamming_threshold)
        assert jp is not None
        assert float(row["phi_J"]) == jp.phi == result.phi_J
        assert float(row["eps_J"]) == jp.strain == result.eps_J
        assert float(row["phi_final"]) == s["phi"][-1] >= 0.77
        assert float(row["sigma_yy_over_E_final"]) == stress[-1] > 1e-5  # jammed at the end
        assert 0.70 < jp.phi <= s["phi"][-1]
        assert 0.0 < float(row["wall_time"]) < 60.0
        phis.append(s["phi"])
    assert len(phis[0]) != len(phis[1]) or not np.array_equal(phis[0], phis[1])


def test_dask_local_cluster_gives_the_pool_summary(pool_sweep, tmp_path, capsys) -> None:
    distributed = pytest.importorskip("distributed")
    _, pool_spec, _, _ = pool_sweep
    path = write_sweep(tmp_path, "runs/dask", FRICTION_GRID)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster.scheduler_address) as observer,
    ):
        with distributed.get_task_stream(observer) as stream:
            code = main(["sweep", str(path), "--scheduler", cluster.scheduler_address, "--quiet"])
        assert code == 0
        workers = set(cluster.scheduler_info["workers"])
    tasks = [t for t in stream.data if str(t["key"]).startswith("grancd-point-")]
    assert len(tasks) == 2  # the points ran as Dask tasks on the cluster's workers
    assert {t["worker"] for t in tasks} <= workers
    assert "2 points (2 finished)" in capsys.readouterr().out
    dask_summary = comparable(tmp_path / "runs" / "dask" / "summary.csv")
    assert [row["status"] for row in dask_summary] == ["finished", "finished"]
    assert dask_summary == comparable(pool_spec.out / "summary.csv")
    # ... and the runs themselves are the same, number for number
    for row in dask_summary:
        a = (tmp_path / "runs" / "dask" / "points" / row["hash"] / "series.csv").read_text()
        b = (pool_spec.out / "points" / row["hash"] / "series.csv").read_text()
        assert a == b
        config = (tmp_path / "runs" / "dask" / "points" / row["hash"] / "config.toml").read_text()
        assert f"# threads = {THREADS}\n" in config  # 2 Dask workers share the cores


def test_second_call_skips_finished_points(pool_sweep, capsys) -> None:
    path, spec, first, _ = pool_sweep
    before = snapshot(spec.out / "points")
    t0 = time.perf_counter()
    assert main(["sweep", str(path), "--quiet"]) == 0
    elapsed = time.perf_counter() - t0
    assert "2 points (2 skipped)" in capsys.readouterr().out
    rows = read_summary(spec.out / "summary.csv")
    assert [row["status"] for row in rows] == ["skipped", "skipped"]
    assert [row["attempts"] for row in rows] == ["1", "1"]
    assert all(float(row["wall_time"]) < 0.5 for row in rows)
    assert elapsed < 0.5 * min(r.wall_time for r in first)  # nothing was run again
    assert snapshot(spec.out / "points") == before  # the run directories are untouched
    assert comparable(rows) == comparable(first)
    again = run_sweep(spec)
    assert [r.status for r in again] == ["skipped", "skipped"]
    assert [r.phi_J for r in again] == [r.phi_J for r in first]


def test_only_reports_the_points_it_names(pool_sweep) -> None:
    """``only`` runs (here: skips, finished) just the named points and returns only them; the
    summary still lists every point; bad indices are refused before anything runs."""
    _, spec, first, _ = pool_sweep
    before = snapshot(spec.out / "points")
    again = run_sweep(spec, only=[1])
    assert [(r.index, r.status) for r in again] == [(1, "skipped")]
    assert again[0].phi_J == first[1].phi_J
    rows = read_summary(spec.out / "summary.csv")
    assert [row["status"] for row in rows] == ["skipped", "skipped"]
    assert comparable(rows) == comparable(first)
    for bad in ([2], [-1], [0, 0]):
        with pytest.raises(ConfigError, match="invalid value for `only`"):
            run_sweep(spec, only=bad)
    assert snapshot(spec.out / "points") == before


def test_only_lists_the_others_as_they_were_left(pool_sweep, tmp_path) -> None:
    """A point ``only`` leaves alone keeps its state in summary.csv: stopped → interrupted
    (with its reason), never started → pending; nothing of it is touched."""
    _, spec, _, _ = pool_sweep
    shutil.copytree(spec.out, tmp_path / "copy")
    spec = dataclasses.replace(spec, out=tmp_path / "copy")
    first = spec.out / "points" / points(spec)[0].hash
    status = {"status": "interrupted", "reason": "SIGTERM", "outputs": 3}
    (first / "status.json").write_text(json.dumps(status))
    before = snapshot(first)
    assert [r.status for r in run_sweep(spec, only=[1])] == ["skipped"]
    rows = read_summary(spec.out / "summary.csv")
    assert [(row["status"], row["error"]) for row in rows] == [
        ("interrupted", "SIGTERM"),
        ("skipped", ""),
    ]
    assert snapshot(first) == before
    shutil.rmtree(first)
    run_sweep(spec, only=[1])
    assert [row["status"] for row in read_summary(spec.out / "summary.csv")] == [
        "pending",
        "skipped",
    ]


def test_an_unusable_finished_point_is_failed_and_kept(pool_sweep, tmp_path) -> None:
    """A finished point whose directory holds another configuration (here: its config.toml
    edited) is neither rerun nor deleted: it is reported failed, saying why, whether the sweep
    runs it or leaves it alone (``only``)."""
    _, spec, _, _ = pool_sweep
    shutil.copytree(spec.out, tmp_path / "copy")
    spec = dataclasses.replace(spec, out=tmp_path / "copy")
    first = spec.out / "points" / points(spec)[0].hash
    cfg = first / "config.toml"
    text = re.sub(r"(?m)^friction = 0\.0$", "friction = 0.3", cfg.read_text())
    assert text != cfg.read_text()
    cfg.write_text(text)
    before = snapshot(first)
    for only in (None, [1]):
        results = {r.index: r for r in run_sweep(spec, only=only)}
        rows = read_summary(spec.out / "summary.csv")
        assert rows[0]["status"] == "failed" and rows[1]["status"] == "skipped"
        assert "holds another configuration" in rows[0]["error"], rows[0]["error"]
        assert "it is kept" in rows[0]["error"]
        if only is None:  # retried once, as any failed point, and still not touched
            assert (results[0].status, results[0].attempts) == ("failed", 2)
        assert snapshot(first) == before


def test_failed_point_is_retried_once_and_reported(tmp_path) -> None:
    """Point 1 (loading.max_strain = 0.01 ends it before Φ = 0.74) fails twice; point 0 fails
    once (a corrupt checkpoint left by a 'previous sweep' makes its resume fail) and then
    finishes cleanly."""
    grid = '[grid]\n"loading.max_strain" = [1.0, 0.01]\n'
    spec = SweepSpec.from_toml(write_sweep(tmp_path, "out", grid))
    pts = spec.points()
    broken = spec.out / "points" / pts[0].hash
    (broken / "checkpoint").mkdir(parents=True)
    (broken / "checkpoint" / "state.npz").write_bytes(b"not a checkpoint")
    (broken / "series.csv").write_text("output\n")
    (broken / "config.toml").write_text(pts[0].config.dumps())
    (broken / "status.json").write_text('{"status": "interrupted"}')
    results = run_sweep(spec, workers=2)
    ok, bad = results
    assert (ok.status, ok.attempts, ok.error) == ("finished", 2, "")
    assert "attempt 1 failed" in ok.note
    assert grancd.load(broken).status == "finished"
    assert ok.phi_final is not None and ok.phi_final >= 0.77
    assert (bad.status, bad.attempts) == ("failed", 2)
    assert bad.error.startswith("StopNotReached: stop_phi not reached by max_strain: phi 0.7")
    assert bad.phi_J is None and bad.phi_final is None
    rows = read_summary(spec.out / "summary.csv")
    assert [(r["status"], r["attempts"]) for r in rows] == [("finished", "2"), ("failed", "2")]
    assert rows[1]["error"] == bad.error and rows[1]["phi_J"] == ""
    assert rows[0]["error"] == ""
    log = (spec.out / "points" / bad.hash / "error.txt").read_text()
    assert "attempt 1: StopNotReached" in log and "attempt 2: StopNotReached" in log
    assert "Traceback" in log


def test_a_point_that_failed_while_stepping_is_retried_from_its_checkpoint(
    tmp_path, monkeypatch
) -> None:
    """A first attempt that fails at output 15 (an I/O error injected into results.h5's
    writer) is retried from its checkpoint at output 11, not from the start, and ends with the
    series of a run that never failed."""
    from grancd.sweep import run_point

    spec = SweepSpec.from_toml(write_sweep(tmp_path, "runs", '[grid]\n"packing.seed" = [1]\n'))
    (point,) = spec.points()
    info = {"index": point.index, "hash": point.hash, "values": point.values}
    text = point.config.dumps()
    reference = run_point(text, str(tmp_path / "reference"), info)
    assert reference["status"] == "finished"
    append = simulation.Simulation._append_results
    failures = []

    def flaky(self, output, *args, **kwargs):
        if output == 15 and not failures:
            failures.append(output)
            raise OSError("injected: the disk hiccuped")
        return append(self, output, *args, **kwargs)

    monkeypatch.setattr(simulation.Simulation, "_append_results", flaky)
    path = tmp_path / "point"
    first = run_point(text, str(path), info)
    assert (first["status"], first["error"]) == ("failed", "OSError: injected: the disk hiccuped")
    recorded = json.loads((path / "status.json").read_text())
    assert (recorded["checkpoint_outputs"], recorded["steps"] > 0) == (11, True)
    second = run_point(text, str(path), info, attempt=2)
    assert (second["status"], second["attempts"]) == ("finished", 2)
    assert second["note"] == "resumed from its checkpoint at output 11"
    assert "resumed at output 11" in (path / "log.txt").read_text()
    assert "attempt 1: OSError" in (path / "error.txt").read_text()
    assert (path / "series.csv").read_bytes() == (
        tmp_path / "reference" / "series.csv"
    ).read_bytes()


class _StopAfterTenOutputs(simulation._SignalGuard):
    """A guard that reports SIGINT from the 20th look on (about the 10th output)."""

    def __init__(self) -> None:
        self.looks = 0

    @property
    def received(self):  # type: ignore[override]
        self.looks += 1
        return signal.SIGINT if self.looks >= 20 else None

    @received.setter
    def received(self, value) -> None:
        pass


def test_interrupted_point_resumes_from_its_checkpoint(pool_sweep, tmp_path, monkeypatch) -> None:
    _, pool_spec, pool_results, _ = pool_sweep
    spec = SweepSpec.from_toml(write_sweep(tmp_path, "out", '[grid]\n"contact.friction" = [0.0]'))
    (point,) = spec.points()
    assert point.hash == pool_results[0].hash  # same configuration, same hash
    monkeypatch.setattr(simulation, "_SignalGuard", _StopAfterTenOutputs)
    with pytest.raises(simulation.Interrupted):
        grancd.Simulation(point.config, spec.out / "points" / point.hash).run()
    monkeypatch.undo()
    (result,) = run_sweep(spec, workers=1)
    assert (result.status, result.attempts) == ("finished", 1)
    assert result.note.startswith("resumed from its checkpoint")
    resumed = (spec.out / "points" / point.hash / "series.csv").read_text()
    assert resumed == (pool_spec.out / "points" / point.hash / "series.csv").read_text()
    assert comparable([result]) == comparable(pool_results[:1])


def test_points_follow_the_grid_order(tmp_path) -> None:
    grid = '[grid]\n"material.nu" = [0.05, 0.34, 0.495]\ncontact.friction = [0.0, 0.4]\n'
    spec = SweepSpec.from_toml(write_sweep(tmp_path, "out", grid))
    assert spec.keys == ("material.nu", "contact.friction")  # unquoted dotted keys too
    pts = spec.points()
    assert spec.size == len(pts) == 6
    assert [p.index for p in pts] == list(range(6))
    assert [tuple(p.values.values()) for p in pts] == [
        (nu, mu) for nu in (0.05, 0.34, 0.495) for mu in (0.0, 0.4)
    ]
    for p in pts:
        assert p.config.material.nu == p.values["material.nu"]
        assert p.config.loading.stop_phi == 0.77
        assert p.hash == p.config.hash()
    assert len({p.hash for p in pts}) == 6
    assert [p.hash for p in SweepSpec.from_toml(tmp_path / "sweep.toml").points()] == [
        p.hash for p in pts
    ]


@pytest.mark.parametrize(
    ("body", "header", "match"),
    [
        ('[grid]\n"material.nux" = [0.1]\n', HEADER, r'`grid\."material\.nux"`'),
        ('[grid]\n"contact.friction" = []\n', HEADER, r'`grid\."contact\.friction"`: \[\]'),
        ('[grid]\n"contact.friction" = 0.2\n', HEADER, r'`grid\."contact\.friction"`: 0\.2'),
        ('[grid]\n"material.nu" = [0.3, 0.7]\n', HEADER, r'`grid\."material\.nu"`: 0\.7'),
        ('[grid]\n"material" = [0.3]\n', HEADER, r'`grid\."material"`'),
        ("[grid]\n", HEADER, r"`grid`: an empty grid"),
        ('[grid]\n"contact.friction" = [0.0]\n', "", r"`base`.*`preset`.*neither"),
        ('[grid]\n"contact.friction" = [0.0]\n', 'base = "nope.toml"\n', r"`base`: 'nope\.toml'"),
        ('[grid]\n"contact.friction" = [0.0]\n', 'preset = "smoke"\nbase = "b.toml"\n', "both"),
        ('[grid]\n"contact.friction" = [0.0]\n', 'preset = "smoke"\ngird = 1\n', r"`gird`"),
        (
            '[grid]\n"loading.stop_phi" = [0.8]\n',
            HEADER,
            r'`grid\."loading\.stop_phi"`: also in \[overrides\]',
        ),
        ('[grid]\n"contact.friction" = [0.2, 0.2]\n', HEADER, r"0\.2 is given twice"),
    ],
)
def test_bad_sweep_files_name_the_key(tmp_path, body, header, match) -> None:
    path = write_sweep(tmp_path, "out", body, header=header)
    with pytest.raises(ConfigError, match=match):
        SweepSpec.from_toml(path)
    assert not (tmp_path / "out").exists()


def test_cli_reports_a_bad_sweep_file(tmp_path, capsys) -> None:
    path = write_sweep(tmp_path, "out", '[grid]\n"material.nux" = [0.1]\n')
    assert main(["sweep", str(path), "--quiet"]) == 2
    assert '`grid."material.nux"`' in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml" in capsys.readouterr().err


def test_cli_refuses_a_pool_size_with_a_cluster(tmp_path, capsys) -> None:
    path = write_sweep(tmp_path, "out", '[grid]\n"contact.friction" = [0.0]\n')
    pool = ["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"]
    assert main(["sweep", str(path), "--quiet", *pool]) == 2
    assert "invalid value for `--workers`" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
    assert main(["reproduce", "--scale", "smoke", "--out", str(tmp_path / "r"), *pool]) == 2
    assert "a Dask cluster (`--scheduler`) has its own workers" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    assert main(["sweep", str(path), "--quiet", "--workers", "0"]) == 2
    assert "(allowed: integer >= 1)" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_base_file_is_relative_to_the_sweep_file(tmp_path) -> None:
    cfg = grancd.Config.preset("smoke").with_overrides({"material.E": 1.0e6})
    (tmp_path / "conf").mkdir()
    cfg.to_toml(tmp_path / "conf" / "base.toml")
    path = write_sweep(
        tmp_path / "conf", "/abs/out", '[grid]\n"packing.seed" = [1, 2]\n', 'base = "base.toml"\n'
    )
    spec = SweepSpec.from_toml(path)
    assert spec.base == cfg and spec.out == pathlib.Path("/abs/out")
    assert [p.config.packing.seed for p in spec.points()] == [1, 2]
    assert all(math.isclose(p.config.material.E, 1.0e6) for p in spec.points())
