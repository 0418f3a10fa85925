"""``grancd reproduce`` end to end: the smoke scale in the default suite (the pipeline: sweep,
analyses, figures, tidy data, report), the quick scale as a slow test; the report's claim lines
on synthetic measures with known answers."""

from __future__ import annotations

import csv
import dataclasses
import gzip
import json
import os
import re
import shutil

import numpy as np
import pytest

import grancd
from claims_data import (
    NU,
    eps_j_family,
    expected_seed_sd,
    expected_spread,
    offsets,
    stress_family,
    u_na,
)
from grancd import Config, analysis, digest, reproduce
from grancd.analysis import backbone_point, series_jamming_point
from grancd.cli import main
from grancd.provenance import source_commit

FIGURES = [
    "fig2_phi_strain",
    "fig3_stress_phi",
    "fig4_stress_pdf",
    "fig5_cv",
    "fig6_z",
    "fig7_nonaffine",
]


def check_outputs(out, n_points: int) -> str:
    for name in FIGURES:
        assert (out / "figures" / f"{name}.png").stat().st_size > 10_000
        with open(out / "data" / f"{name}.csv") as f:
            rows = list(csv.reader(f))
        assert len(rows) > 2, name
        assert all(len(r) == len(rows[0]) for r in rows)
    with open(out / "summary.csv") as f:
        summary = list(csv.DictReader(f))
    assert len(summary) == n_points
    assert all(r["status"] in ("finished", "skipped") for r in summary)
    report = (out / "report.md").read_text()
    assert "## Jamming point Φ_J" in report and "## The paper's claims" in report
    return report


def phi_j_rows(out, wall: str) -> list[str]:
    """The rows the report's Φ_J table of the one-seed smoke grid must have for ``wall``
    ("backbone": the table of the Φ from which the network keeps non-rattlers)."""
    with open(out / "summary.csv") as f:
        points = list(csv.DictReader(f))
    cells: dict[float, list[str]] = {}
    for nu in (0.05, 0.495):
        for mu in (0.0, 0.8):
            (row,) = [
                r
                for r in points
                if float(r["material.nu"]) == nu and float(r["contact.friction"]) == mu
            ]
            run = grancd.load(out / "points" / row["hash"])
            e_star = run.config.material().E_star
            if wall == "backbone":
                jp = backbone_point(run.series, run.config.packing.n)
            else:
                jp = series_jamming_point(run.series, e_star, wall=wall)
            cells.setdefault(nu, []).append(f"{jp.phi:.4f} (1 seed)")
    return [f"| {nu} | " + " | ".join(c) + " |" for nu, c in cells.items()]


def quasi_static_rows(out) -> list[str]:
    """The rows the report's quasi-static table of the one-seed smoke grid must have: each
    run's measures from Φ_J + 0.01 and from Φ_J + 0.05 on (Φ_J on the mobile wall)."""
    with open(out / "summary.csv") as f:
        points = sorted(
            csv.DictReader(f), key=lambda r: (float(r["material.nu"]), float(r["contact.friction"]))
        )
    rows = []
    for past in (0.01, 0.05):
        for r in points:
            run = grancd.load(out / "points" / r["hash"])
            jp = series_jamming_point(run.series, run.config.material().E_star)
            q = analysis.quasi_static(run.series, jp.phi + past)
            if q is not None:
                nu, mu = float(r["material.nu"]), float(r["contact.friction"])
                rows.append(reproduce._quasi_static_row(nu, mu, past, [q]))
    return rows


def check_jamming_csv(out) -> None:
    """data/jamming.csv holds, per run, the readings the report's tables give (to the last
    bit: the CSV writes each float's repr) and the smoke scale's threshold, which is the
    runs' own analysis.jamming_threshold."""
    with open(out / "summary.csv") as f:
        points = {
            (float(r["material.nu"]), float(r["contact.friction"]), int(r["packing.seed"])): r
            for r in csv.DictReader(f)
        }
    with open(out / "data" / reproduce.JAMMING_CSV) as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(reproduce.JAMMING_COLUMNS)
    assert len(rows) == len(points) == 4
    for r in rows:
        point = points[float(r["nu"]), float(r["friction"]), int(r["seed"])]
        run = grancd.load(out / "points" / point["hash"])
        e_star = run.config.material().E_star
        assert float(r["threshold"]) == run.config.analysis.jamming_threshold
        assert float(r["phi_j"]) == series_jamming_point(run.series, e_star).phi
        assert float(r["phi_j"]) == float(point["phi_J"])
        assert float(r["strain_j"]) == float(point["eps_J"])
        assert (
            float(r["phi_j_min_wall"]) == series_jamming_point(run.series, e_star, wall="min").phi
        )
        assert float(r["phi_backbone"]) == backbone_point(run.series, run.config.packing.n).phi


def test_reproduce_smoke(tmp_path, capsys, monkeypatch) -> None:
    out = tmp_path / "reproduce"
    assert main(["reproduce", "--scale", "smoke", "--out", str(out), "--workers", "2"]) == 0
    report = check_outputs(out, 4)
    # every (ν, μ_f) of the smoke grid jammed and has its Φ_J in both tables: read on the
    # mobile wall first, then on min(top, bottom), then where the network keeps a backbone
    # and how quasi-static each run was past jamming
    table = [line for line in report.splitlines() if line.startswith("| 0.")]
    quasi = quasi_static_rows(out)
    assert table == (
        phi_j_rows(out, "mobile") + phi_j_rows(out, "min") + phi_j_rows(out, "backbone") + quasi
    )
    assert sum("Φ_J + 0.01" in r for r in quasi) == 4, "every smoke point is past Φ_J + 0.01"
    check_jamming_csv(out)
    claims = claim_lines(report)
    assert list(claims) == [
        "σ_yy/E* against Φ collapses over ν at μ_f = 0.0",
        "Z is a function of Φ − Φ_J alone at μ_f = 0.0",
        "ε_J independent of ν at μ_f = 0.0",
        "ε_J independent of ν at μ_f = 0.8",
        "C_v decreases beyond Φ_J + 0.01",
        "More non-affine events for compressible particles at μ_f = 0.8",
    ]
    # one seed: every verdict uncalibrated, against the declared defaults; no label shuffle,
    # so no collapse can hold
    for verdict, calibration, _ in claims.values():
        assert verdict in analysis.VERDICTS and calibration == "uncalibrated (1 seed)"
    stress = claims["σ_yy/E* against Φ collapses over ν at μ_f = 0.0"]
    assert stress[0] != analysis.HOLDS and "tolerance 0.15 (declared default 0.15" in stress[2]
    # the ε_J lines' numbers are those of the sweep's summary (same seed, same packing), and
    # the verdict follows from them: |Δ| against the default 0.005, the μ_f shift against 3×
    with open(out / "summary.csv") as f:
        eps_j = {
            (float(r["material.nu"]), float(r["contact.friction"])): float(r["eps_J"])
            for r in csv.DictReader(f)
        }
    for mu, far in ((0.0, 0.8), (0.8, 0.0)):
        verdict, _, text = claims[f"ε_J independent of ν at μ_f = {mu}"]
        delta = eps_j[(0.05, mu)] - eps_j[(0.495, mu)]
        shift = abs(np.mean([eps_j[(nu, far)] - eps_j[(nu, mu)] for nu in (0.05, 0.495)]))
        assert f"Δ = {delta:.3g} over 1 seed, tolerance 0.005" in text
        needs = "needs ≥ 3 × the widest pair tolerance 0.005"
        assert f"control (μ_f = {far}): |Δ| = {shift:.3g} ({needs})" in text
        if abs(delta) > 0.005:
            assert verdict == analysis.DOES_NOT_HOLD
        else:
            assert verdict == (analysis.HOLDS if shift >= 0.015 else analysis.INCONCLUSIVE)
    # a second call reuses the finished points, and exports what is small enough to commit
    dest = tmp_path / "results"
    (dest / "partial" / "figures").mkdir(parents=True)  # a stale partial report
    argv = ["reproduce", "--scale", "smoke", "--out", str(out), "--workers", "2"]
    assert main([*argv, "--export", str(dest)]) == 0
    assert not (dest / "partial").exists()
    with open(out / "summary.csv") as f:
        summary = list(csv.DictReader(f))
    assert {r["status"] for r in summary} == {"skipped"}
    check_outputs(dest, 4)
    assert (dest / "report.md").read_bytes() == (out / "report.md").read_bytes()
    provenance = (dest / "PROVENANCE.md").read_text()
    assert f"Made by `grancd {' '.join(argv)} --export {dest}`" in provenance
    assert f"source commit {source_commit()})" in provenance
    for row in summary:
        src, exported = out / "points" / row["hash"], dest / "points" / reproduce.point_label(row)
        kept = [n for n in reproduce.POINT_FILES if n not in reproduce.GZIPPED]
        zipped = [f"{n}.gz" for n in reproduce.GZIPPED]
        # the map only of the point fig7 draws: ν closest to 0.34, μ_f to 0.2, lowest seed
        drawn = exported.name == "nu0.495_mu0_seed1"
        assert sorted(p.name for p in exported.iterdir()) == sorted(
            [*kept, *zipped, *([digest.NON_AFFINE_MAP] if drawn else [])]
        )
        with gzip.open(exported / "series.csv.gz", "rb") as z:
            assert z.read() == (src / "series.csv").read_bytes()
        timing = json.loads((exported / "timing.json").read_text())
        assert timing["sessions"] == 1 and timing["cpu_seconds"] > 0
        assert timing["wall_seconds"] >= 0.5 * timing["cpu_seconds"] / os.cpu_count()
        assert f"| {exported.name} | finished | {float(row['phi_J']):.4f} |" in provenance
    assert not list(dest.rglob("*.h5")) and not list(dest.rglob("checkpoint"))
    # a new machine continues from the export alone: nothing is run again, and the analyses
    # read from the digests give the same report
    again = tmp_path / "again"
    assert (
        main(["reproduce", "--scale", "smoke", "--out", str(again), "--resume-from", str(dest)])
        == 0
    )
    with open(again / "summary.csv") as f:
        assert {r["status"] for r in csv.DictReader(f)} == {"skipped"}
    assert not list(again.rglob("*.h5"))
    assert (again / "report.md").read_text() == (out / "report.md").read_text()
    tables = sorted(p.name for p in (out / "data").glob("*.csv"))
    assert len(tables) >= 7 and sorted(p.name for p in (again / "data").glob("*.csv")) == tables
    for name in tables:
        assert (again / "data" / name).read_bytes() == (out / "data" / name).read_bytes(), name
    # the same runs read at the threshold the "noise" rule draws from them: 3 × the largest
    # mobile-wall stress while Z < 1; Φ_J is read there, and the summary (the runs' own 1e-5)
    # is left as it is
    runs: dict = {}
    for row in summary:
        run = grancd.load(out / "points" / row["hash"])
        key = (float(row["material.nu"]), float(row["contact.friction"]))
        runs.setdefault(key, []).append(run)
    floor = max(
        analysis.loose_stress(r.series, r.config.material().E_star)
        for group in runs.values()
        for r in group
    )
    assert 1e-5 < floor < 1e-2
    sc = dataclasses.replace(reproduce.SCALES["smoke"], jamming_threshold="noise")
    threshold, rule = reproduce.report_threshold(sc, runs)
    assert threshold == reproduce.NOISE_FACTOR * floor
    assert rule == f"3 × {floor:.3g}, the largest mobile-wall stress of these 4 runs while Z < 1"
    noisy = reproduce._figures_and_report(sc, "smoke", tmp_path / "noise", runs, [])
    text = noisy.read_text()
    assert f"s_J = {threshold:.3g} ({rule})" in text
    for (nu, mu), (run,) in runs.items():
        jp = series_jamming_point(run.series, run.config.material().E_star, threshold)
        assert f"{jp.phi:.4f} (1 seed)" in text, (nu, mu)
    fixed = dataclasses.replace(sc, jamming_threshold=2e-3)
    assert reproduce.report_threshold(fixed, runs) == (2e-3, "set for this scale")
    # a first look at a grid still running: the report of the finished points, nothing run
    part = tmp_path / "part"
    shutil.copytree(dest, part)
    gone = reproduce.point_label(summary[-1])
    shutil.rmtree(part / "points" / gone)
    look = tmp_path / "look"
    argv = ["reproduce", "--scale", "smoke", "--out", str(look), "--resume-from", str(part)]
    assert main([*argv, "--report-only"]) == 0
    text = (look / "report.md").read_text()
    assert "**Partial report: 3 of 4 points finished;" in text
    assert f"Not finished: {gone} (not started)." in text
    assert not (look / "points" / summary[-1]["hash"]).exists()
    assert not (look / "summary.csv").exists()  # no sweep ran
    with pytest.raises(SystemExit):  # refused before any work
        main(
            [*argv, "--report-only", "--export", str(tmp_path / "no"), "--out", str(tmp_path / "x")]
        )
    assert not (tmp_path / "x").exists() and not (tmp_path / "no").exists()
    with pytest.raises(SystemExit):  # a pool for a command that runs nothing
        main([*argv, "--report-only", "--workers", "1", "--out", str(tmp_path / "x")])
    assert not (tmp_path / "x").exists()
    with pytest.raises(grancd.ConfigError, match="no finished point of the 'smoke' scale"):
        reproduce.reproduce("smoke", tmp_path / "empty", run=False)
    # several exports in turn: the part-way one, then the whole one, give the whole report
    both = tmp_path / "both"
    assert main([*argv[:-1], str(part), str(dest), "--out", str(both), "--report-only"]) == 0
    assert (both / "report.md").read_text() == (out / "report.md").read_text()
    # an export of another scale, or none, is refused before anything is copied: the quick
    # scale's nu0.05_mu0_seed1 is another configuration than smoke's of the same label
    for wrong, match in [
        (tmp_path / "nothing", "holds no point of the 'quick' scale"),
        (dest, "was run with another configuration"),
    ]:
        with pytest.raises(grancd.ConfigError, match=match):
            reproduce.reproduce("quick", tmp_path / "q", run=False, resume_from=wrong)
        assert not (tmp_path / "q" / "points").exists()
    # point by point: --points runs just the points named; the others stay as they are, and
    # summary.csv says so (finished: skipped, the rest pending)
    other = reproduce.point_label(summary[0])
    shutil.rmtree(look / "points" / summary[0]["hash"])
    argv = ["reproduce", "--scale", "smoke", "--out", str(look), "--points", gone]
    assert main([*argv, "--workers", "1"]) == 0
    with open(look / "summary.csv") as f:
        statuses = {reproduce.point_label(r): r["status"] for r in csv.DictReader(f)}
    assert statuses == {
        reproduce.point_label(r): (
            "finished" if r is summary[-1] else "pending" if r is summary[0] else "skipped"
        )
        for r in summary
    }
    ran = grancd.load(look / "points" / summary[-1]["hash"])
    assert (ran.path / "series.csv").read_bytes() == (
        out / "points" / summary[-1]["hash"] / "series.csv"
    ).read_bytes()  # deterministic
    text = (look / "report.md").read_text()
    assert "**Partial report: 3 of 4 points finished;" in text
    assert f"Not finished: {other} (not started)." in text
    # and exported as it stands: the finished points and the partial report
    assert main([*argv, "--export", str(tmp_path / "kept")]) == 0
    # over an export holding a finished point this directory lacks: refused, nothing copied
    before = {str(p): p.stat().st_mtime_ns for p in dest.rglob("*")}
    assert main([*argv, "--export", str(dest)]) == 2
    assert f"has not finished: {other}" in capsys.readouterr().err
    assert {str(p): p.stat().st_mtime_ns for p in dest.rglob("*")} == before
    kept = sorted(p.name for p in (tmp_path / "kept" / "points").iterdir())
    assert kept == sorted(reproduce.point_label(r) for r in summary[1:])
    assert (tmp_path / "kept" / "report.md").read_text() == text
    with pytest.raises(SystemExit):
        main([*argv, "--report-only"])
    for bad in (["--points", "nu9_mu0_seed1"], ["--points", gone, gone]):
        with pytest.raises(grancd.ConfigError, match="invalid value for `--points`"):
            reproduce.reproduce("smoke", tmp_path / "bad", points=bad[1:])
    assert not (tmp_path / "bad").exists()
    # a point stopped while it runs (Ctrl-C to its worker alone, so the call goes on to its
    # report and export) is unfinished, not failed, and the committed report does not name
    # the checkpoint path of the machine that ran it
    from grancd import sweep

    def stopped(spec, *args, only=None, **kwargs):
        (p,) = [q for q in spec.points() if q.index in only]
        path = spec.out / "points" / p.hash
        path.mkdir(parents=True)
        (path / "status.json").write_text(json.dumps({"status": "interrupted", "outputs": 3}))
        error = f"run stopped by SIGINT; checkpoint written in {path}"
        unknown = dict.fromkeys(("phi_J", "eps_J", "phi_final", "sigma_yy_over_E_final"))
        result = sweep.PointResult(
            p.index,
            p.values,
            p.hash,
            "interrupted",
            1,
            **unknown,
            wall_time=1.0,
            error=error,
            path=path,
        )
        return [result]

    monkeypatch.setattr(sweep, "run_sweep", stopped)
    argv = ["reproduce", "--scale", "smoke", "--out", str(look), "--points", other]
    main([*argv, "--export", str(tmp_path / "stopped")])  # its exit status reads summary.csv
    text = (tmp_path / "stopped" / "report.md").read_text()
    assert "**Partial report: 3 of 4 points finished;" in text
    assert f"Not finished: {other} (interrupted)." in text
    assert "3 runs analysed, 0 failed." in text
    assert "SIGINT" not in text and str(tmp_path) not in text


def test_a_point_that_failed_while_stepping_is_exported_with_its_failure(
    tmp_path, monkeypatch
) -> None:
    """A smoke point that fails at output 15 (an I/O error injected into results.h5's writer)
    is exported by the end-of-sitting export as of its checkpoint at output 11, saying that it
    failed and why (status, reason, error.txt), and is not dropped by the next export. Restored
    elsewhere, the sweep resumes it from that checkpoint, not from the start, and it ends with
    the series of a run that never failed."""
    from grancd import simulation
    from grancd.sweep import run_point

    point = reproduce.sweep_spec("smoke", tmp_path / "out").points()[0]
    info = {"index": point.index, "hash": point.hash, "values": point.values}
    text = point.config.dumps()
    reference = run_point(text, str(tmp_path / "reference"), info)
    assert reference["status"] == "finished"
    append = simulation.Simulation._append_results

    def flaky(self, output, *args, **kwargs):
        if output == 15:
            raise OSError("injected: the disk hiccuped")
        return append(self, output, *args, **kwargs)

    monkeypatch.setattr(simulation.Simulation, "_append_results", flaky)
    src = tmp_path / "out" / "points" / point.hash
    assert run_point(text, str(src), info)["status"] == "failed"
    monkeypatch.undo()
    label = reproduce.point_label(point.values)
    ckpts = tmp_path / "checkpoints"
    for _ in range(2):  # the second export keeps it as well
        assert reproduce.export_checkpoints("smoke", tmp_path / "out", ckpts) == [label]
    exported = ckpts / "points" / label
    status = json.loads((exported / "status.json").read_text())
    steps = status.pop("steps")
    assert steps > 0
    assert status == {
        "status": "failed",
        "reason": "injected: the disk hiccuped",
        "error": "OSError",
        "checkpoint_outputs": 11,
        "outputs": 11,
    }
    assert "attempt 1: OSError: injected: the disk hiccuped" in (exported / "error.txt").read_text()
    with gzip.open(exported / f"{digest.OBSERVABLES}.gz", "rt") as z:
        assert len(z.read().splitlines()) == 1 + 11  # cut back to the checkpoint
    again = tmp_path / "again"
    assert reproduce.restore_points("smoke", ckpts, again) == 1
    path = again / "points" / point.hash
    resumed = run_point(text, str(path), info)
    assert (resumed["status"], resumed["attempts"]) == ("finished", 1)
    assert resumed["note"] == "resumed from its checkpoint at output 11"
    assert (path / "series.csv").read_bytes() == (
        tmp_path / "reference" / "series.csv"
    ).read_bytes()


def test_a_point_exported_part_way_goes_on_elsewhere(tmp_path) -> None:
    """A smoke point stopped after its first checkpoints is exported part-way (checkpoint,
    packing, series and digest so far, nothing else), restored into a new directory and
    resumed there without results.h5: it ends with the uninterrupted run's series and digest,
    byte for byte. A checkpoint older than the digest's state exports the same, rebuilt from
    results.h5."""
    point = reproduce.sweep_spec("smoke", tmp_path / "out").points()[0]
    reference = grancd.Simulation(point.config, tmp_path / "reference").run()
    src = tmp_path / "out" / "points" / point.hash
    src.mkdir(parents=True)
    (src / "point.json").write_text(
        json.dumps({"index": point.index, "hash": point.hash, "values": point.values})
    )

    written = []

    def stop_after_checkpoints(system, state) -> None:
        written.append(state.phi)
        if len(written) == 25:  # outputs 0-24 written, the last checkpoint at output 20
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        grancd.Simulation(point.config, src).run(on_output=stop_after_checkpoints)
    assert json.loads((src / "status.json").read_text())["status"] == "interrupted"
    label = reproduce.point_label(point.values)
    dest = tmp_path / "results"
    assert reproduce.export_points(tmp_path / "out", dest) == []  # finished points only
    assert reproduce.export_points(tmp_path / "out", dest, part_way=True) == [label]
    exported = dest / "points" / label
    zipped = [f"{n}.gz" for n in reproduce.GZIPPED]
    assert sorted(p.name for p in exported.iterdir()) == sorted(
        [
            "config.toml",
            "status.json",
            "timing.json",
            *reproduce.PART_WAY_FILES,
            reproduce.PART_WAY_CHECKPOINT,
            digest.NON_AFFINE_MAP,
            *zipped,
        ]
    )
    status = json.loads((exported / "status.json").read_text())
    assert status == {"status": "interrupted", "reason": "exported part-way", "outputs": 21}
    with gzip.open(exported / f"{digest.OBSERVABLES}.gz", "rt") as z:
        assert len(z.read().splitlines()) == 1 + 21  # cut back to the checkpoint
    # the same export from a checkpoint that predates the digest's state
    with np.load(src / "checkpoint" / "state.npz") as f:
        arrays = {k: f[k] for k in f.files}
    np.savez(
        src / "checkpoint" / "state.npz",
        **{k: v for k, v in arrays.items() if k not in digest.STATE_KEYS},
    )
    old = tmp_path / "old"
    assert reproduce.export_points(tmp_path / "out", old, part_way=True) == [label]
    for name in zipped:
        with gzip.open(exported / name) as a, gzip.open(old / "points" / label / name) as b:
            assert a.read() == b.read(), name
    with np.load(old / "points" / label / reproduce.PART_WAY_CHECKPOINT) as f:
        for key in digest.STATE_KEYS:
            np.testing.assert_array_equal(f[key], arrays[key], err_msg=key)
    # the command line's end-of-sitting export: the part-way points alone, also when nothing
    # has finished to report on (a refusal to report, after the export)
    ckpts = tmp_path / "checkpoints"
    argv = ["reproduce", "--scale", "smoke", "--out", str(tmp_path / "out"), "--report-only"]
    assert main([*argv, "--checkpoints", str(ckpts)]) == 2
    assert sorted(p.name for p in (ckpts / "points").iterdir()) == [label]
    assert sorted(p.name for p in (ckpts / "points" / label).iterdir()) == sorted(
        p.name for p in exported.iterdir()
    )
    assert json.loads((ckpts / "points" / label / "status.json").read_text()) == status
    # a stopped point of another configuration (another hash, the same label) is left out
    stale = tmp_path / "out" / "points" / "0123456789abcdef"
    shutil.copytree(src, stale)
    assert reproduce.export_checkpoints("smoke", tmp_path / "out", ckpts) == [label]
    shutil.rmtree(stale)
    # refused, before anything is copied, over a directory that has the point further along
    # (here: where it has not started), or over an export of results
    before = {str(p): p.stat().st_mtime_ns for p in ckpts.rglob("*")}
    elsewhere = tmp_path / "elsewhere"
    with pytest.raises(grancd.ConfigError, match=rf"has not taken as far: {label} \(21 outputs"):
        reproduce.reproduce("smoke", elsewhere, run=False, checkpoints=ckpts)
    assert {str(p): p.stat().st_mtime_ns for p in ckpts.rglob("*")} == before
    (tmp_path / "results" / "report.md").write_text("a report\n")
    with pytest.raises(grancd.ConfigError, match="holds finished points or a report"):
        reproduce.export_checkpoints("smoke", tmp_path / "out", tmp_path / "results")
    # another machine: restored, resumed from the checkpoint, and the same run at the end
    again = tmp_path / "again"
    assert reproduce.restore_points("smoke", dest, again) == 1
    path = again / "points" / point.hash
    assert not (path / "results.h5").exists()
    assert reproduce.restore_points("smoke", dest, again) == 0  # it is as far along already
    assert reproduce.export_checkpoints("smoke", again, ckpts) == [label]
    grancd.resume(path)
    # finished there: it leaves the checkpoints, which are then removed
    assert reproduce.export_checkpoints("smoke", again, ckpts) == [] and not ckpts.exists()
    assert (path / "series.csv").read_bytes() == (reference.path / "series.csv").read_bytes()
    for name in (digest.OBSERVABLES, digest.PARTICLE_STRESS):
        assert (path / name).read_bytes() == (reference.path / name).read_bytes(), name
    assert not (path / "results.h5").exists()
    assert reproduce.restore_points("smoke", dest, again) == 0  # finished here: kept


def test_reproduce_exits_1_when_a_point_it_ran_failed(tmp_path) -> None:
    """The exit status reads summary.csv: a failed or stopped point among those run (all, or
    those of --points) gives 1; points left alone by --points do not count."""
    from grancd.cli import _points_left_unfinished

    header = "index,material.nu,contact.friction,packing.seed,hash,status\n"
    rows = [(0.05, 0.0, "finished"), (0.05, 0.8, "failed"), (0.495, 0.0, "interrupted")]
    (tmp_path / "summary.csv").write_text(
        header + "".join(f"{i},{nu},{mu},1,h{i},{st}\n" for i, (nu, mu, st) in enumerate(rows))
    )
    assert _points_left_unfinished(tmp_path, None)
    assert not _points_left_unfinished(tmp_path, ["nu0.05_mu0_seed1"])
    assert _points_left_unfinished(tmp_path, ["nu0.05_mu0_seed1", "nu0.495_mu0_seed1"])


def fake_point(out, nu: float, mu: float, seed: int, status: str) -> None:
    """A point directory with the files an export reads (their content is not parsed)."""
    values = {"material.nu": nu, "contact.friction": mu, "packing.seed": seed}
    src = out / "points" / f"{nu}-{mu}-{seed}"
    src.mkdir(parents=True)
    (src / "point.json").write_text(json.dumps({"values": values}))
    (src / "status.json").write_text(json.dumps({"status": status}))
    for name in (*reproduce.POINT_FILES, *reproduce.GZIPPED):
        if name != "status.json":
            (src / name).write_text(f"{name} of {nu} {mu} {seed}\n")
    np.savez_compressed(src / digest.NON_AFFINE_MAP, **fake_map(nu + mu + seed))


def fake_map(offset: float) -> dict[str, np.ndarray]:
    """The arrays of a non-affine map file as a run's digest writes them (one map, in double
    precision), with values that tell points apart by ``offset``."""
    rng = np.random.default_rng(7)
    return {
        "maps": np.array(["map0"]),
        "map0_output": np.array(12),
        "map0_phi": np.array(0.9012345678901234),
        "map0_targets": np.array([0.9]),
        "map0_positions": offset + rng.random((50, 2)),
        "map0_values": offset + rng.random(50),
    }


def test_export_keeps_the_drawn_map_of_the_lowest_finished_seed(tmp_path) -> None:
    """The map fig7 draws is kept for map_group's (ν, μ_f) at its lowest *finished* seed (seed 1
    still running here, so seed 2's), and for no other point."""
    out = tmp_path / "out"
    fake_point(out, 0.34, 0.0, 1, "running")
    fake_point(out, 0.34, 0.0, 2, "finished")
    fake_point(out, 0.34, 0.0, 3, "finished")
    fake_point(out, 0.05, 0.0, 1, "finished")
    fake_point(out, 0.34, 0.8, 1, "finished")
    assert reproduce.map_group((0.05, 0.34), (0.0, 0.8)) == (0.34, 0.0)
    labels = reproduce.export_points(out, tmp_path / "dest")
    assert sorted(labels) == sorted(
        ["nu0.34_mu0_seed2", "nu0.34_mu0_seed3", "nu0.05_mu0_seed1", "nu0.34_mu0.8_seed1"]
    )
    with_map = sorted(
        p.parent.name for p in (tmp_path / "dest" / "points").glob(f"*/{digest.NON_AFFINE_MAP}")
    )
    assert with_map == ["nu0.34_mu0_seed2"]
    kept = tmp_path / "dest" / "points" / "nu0.34_mu0_seed2"
    source, (exported,) = fake_map(0.34 + 0.0 + 2), digest.read_maps(kept)
    assert (exported["output"], exported["phi"]) == (12, 0.9012345678901234)
    assert exported["targets"].tolist() == [0.9]
    # positions and values in single precision: within half an ulp of float32 (2^-24 relative)
    for field in ("positions", "values"):
        np.testing.assert_allclose(exported[field], source[f"map0_{field}"], rtol=2**-24, atol=0)
        assert not np.array_equal(exported[field], source[f"map0_{field}"])
    with np.load(kept / digest.NON_AFFINE_MAP) as f:
        assert f["map0_positions"].dtype == f["map0_values"].dtype == np.float32


def test_export_keeps_no_map_while_the_drawn_point_runs(tmp_path) -> None:
    """The map is that of the grid's map_group (from summary.csv, which lists every point),
    not of the finished points': with (0.34, 0) unfinished no point keeps its map, even where
    the finished ones alone would pick a group, here one with no finished point at all."""
    out = tmp_path / "out"
    fake_point(out, 0.34, 0.8, 1, "finished")
    fake_point(out, 0.05, 0.0, 1, "finished")
    fake_point(out, 0.34, 0.0, 1, "running")
    header = "index,material.nu,contact.friction,packing.seed,hash,status\n"
    grid = [(0.05, 0.0), (0.05, 0.8), (0.34, 0.0), (0.34, 0.8)]
    (out / "summary.csv").write_text(
        header + "".join(f"{i},{nu},{mu},1,h{i},pending\n" for i, (nu, mu) in enumerate(grid))
    )
    labels = reproduce.export_points(out, tmp_path / "dest")
    assert sorted(labels) == ["nu0.05_mu0_seed1", "nu0.34_mu0.8_seed1"]
    assert not list((tmp_path / "dest" / "points").glob(f"*/{digest.NON_AFFINE_MAP}"))


def test_paper_claim_scales_are_the_papers_setup_at_its_size(tmp_path) -> None:
    from grancd.reproduce import sweep_spec

    claims = sweep_spec("paper-claims", tmp_path).points()
    assert [(p.values["material.nu"], p.values["contact.friction"]) for p in claims] == [
        (0.05, 0.0),
        (0.05, 0.8),
        (0.34, 0.0),
        (0.34, 0.8),
        (0.495, 0.0),
        (0.495, 0.8),
    ]
    for p in claims:
        c = p.config
        assert (c.packing.n, c.packing.phi0, c.loading.stop_phi) == (400, 0.81, 0.97)
        assert (c.mesh.n_boundary, c.mesh.resolved_n_triangles) == (64, 400)
        assert (c.material.element, c.output.frames, c.packing.seed) == ("t3", False, 1)
        assert c.solver == Config.preset("paper").solver
    twins = sweep_spec("paper-claims-anj", tmp_path).points()
    assert [(p.values["material.nu"], p.values["contact.friction"]) for p in twins] == [
        (0.495, 0.0),
        (0.495, 0.8),
    ]
    assert {p.config.material.element for p in twins} == {"averaged_nodal_j"}
    # a twin differs from its T3 point in the element only
    t3 = {
        p.values["contact.friction"]: p.config for p in claims if p.values["material.nu"] == 0.495
    }
    for p in twins:
        same = t3[p.values["contact.friction"]].replace("material.element", "averaged_nodal_j")
        assert same.hash() == p.config.hash()
    # the damped twins: the frictionless points but for θ = 0.55
    damped = sweep_spec("paper-claims-damped", tmp_path).points()
    frictionless = {
        p.values["material.nu"]: p.config for p in claims if p.values["contact.friction"] == 0.0
    }
    assert sorted(p.values["material.nu"] for p in damped) == sorted(frictionless)
    for p in damped:
        assert p.values["contact.friction"] == 0.0
        same = frictionless[p.values["material.nu"]].replace("solver.theta", 0.55)
        assert same.hash() == p.config.hash()
    # and the averaged-J twin of the damped ν = 0.495 point differs from it in the element only
    (twin,) = sweep_spec("paper-claims-anj-damped", tmp_path).points()
    (t3_damped,) = [p.config for p in damped if p.values["material.nu"] == 0.495]
    assert twin.values["contact.friction"] == 0.0
    same = t3_damped.replace("material.element", "averaged_nodal_j")
    assert same.hash() == twin.config.hash()
    # and at the medium scale: its ν = 0.495, μ_f = 0 points but for the element
    medium = {
        p.values["packing.seed"]: p.config
        for p in sweep_spec("medium", tmp_path).points()
        if (p.values["material.nu"], p.values["contact.friction"]) == (0.495, 0.0)
    }
    anj = sweep_spec("medium-anj", tmp_path).points()
    assert sorted(p.values["packing.seed"] for p in anj) == [1, 2, 3]
    for p in anj:
        same = medium[p.values["packing.seed"]].replace("material.element", "averaged_nodal_j")
        assert same.hash() == p.config.hash()


def test_unknown_scale_is_named(tmp_path, capsys) -> None:
    assert main(["reproduce", "--scale", "huge", "--out", str(tmp_path)]) == 2
    assert "`--scale`: 'huge'" in capsys.readouterr().err


@pytest.mark.slow
def test_reproduce_quick(tmp_path) -> None:
    out = tmp_path / "reproduce"
    assert main(["reproduce", "--scale", "quick", "--out", str(out)]) == 0
    check_outputs(out, 12)


def claim_lines(report: str) -> dict[str, tuple[str, str, str]]:
    """Claim → (verdict, calibration, numbers) of the report's claim lines."""
    pattern = re.compile(r"^- (.+?): \*\*(.+?)\*\*, (.+?) — (.+)$")
    return {m[1]: (m[2], m[3], m[4]) for line in report.splitlines() if (m := pattern.match(line))}


def synthetic_measures() -> reproduce._Measures:
    """Three ν × three seeds at μ_f = 0 and 0.8: the stress collapses against Φ and not against
    ε; Z carries a ν effect of 20 % per step of ν, seeds scatter it by 1 %; ε_J is the same for
    every ν and moves by 0.02 with μ_f; C_v falls beyond Φ_J; ν = 0.05 has two more events than
    ν = 0.495 at μ_f = 0.8 and as many at μ_f = 0."""
    stress, stress_eps = stress_family()
    x = np.linspace(0.0, 0.1, 21)
    z = {
        nu: {s: (x, (4 + 20 * x) * (1 + 0.2 * g) * (1 + 0.01 * (s - 2))) for s in (1, 2, 3)}
        for g, nu in enumerate(NU)
    }
    values, control = eps_j_family()
    eps_j = {(nu, 0.0): values[nu] for nu in NU} | {(nu, 0.8): control[nu] for nu in NU}
    phi = np.linspace(0.8, 0.95, 31)
    keys = [(nu, mu) for nu in NU for mu in (0.0, 0.8)]
    u = {k: {s: u_na([60]) for s in (1, 2, 3)} for k in keys}
    u[(0.05, 0.8)] = {s: u_na([20, 60, 150]) for s in (1, 2, 3)}
    return reproduce._Measures(
        phi_j={},
        phi_j_min={},
        phi_backbone={},
        eps_j=eps_j,
        strain_step=5e-4,
        z_curves=z,
        z_control=z,
        stress_curves=stress,
        stress_control=stress_eps,
        cv_curves={k: {s: (phi, 1.0 / phi + 0.01 * s) for s in (1, 2, 3)} for k in keys},
        cv_beyond={k: {s: 0.81 for s in (1, 2, 3)} for k in keys},
        u_na=u,
        u_na_strain={k: dict.fromkeys((1, 2, 3), 0.4 if k[0] == 0.05 else 0.2) for k in keys},
        map_note="- Non-affine map: none (synthetic).",
        threshold=1e-5,
        threshold_rule="synthetic",
    )


def test_report_claim_lines_on_synthetic_measures() -> None:
    sc = reproduce.Scale("smoke", {}, NU, (0.0, 0.8), (1, 2, 3), 0.86, 0.91)
    report = reproduce._report(sc, "synthetic", {}, [], synthetic_measures(), 0.0, 0.8)
    assert "- Left out:" not in report
    # a run an analysis could not use is named in the report, with the reason
    note = "nu0.34_mu0_seed2 is not in Φ_J, ε_J and Z: no output\nabove the threshold"
    m = dataclasses.replace(synthetic_measures(), left_out=[note])
    with_note = reproduce._report(sc, "synthetic", {}, [], m, 0.0, 0.8)
    assert (
        "- Left out: nu0.34_mu0_seed2 is not in Φ_J, ε_J and Z: no output above the threshold."
        in with_note.splitlines()
    )
    claims = claim_lines(report)
    # the calibration: the scatter one seed contributes, and the single-seed tolerance from it
    verdicts = reproduce.claim_verdicts(sc, synthetic_measures(), 0.0, 0.8)
    calibration = {row[0]: row[1:] for row in reproduce.calibration_rows(verdicts)}
    assert list(calibration) == [claim for claim, _ in verdicts]
    row = calibration["σ_yy/E* against Φ collapses over ν at μ_f = 0.0"]
    n, tol, _, scatter, factor, one_seed = row
    assert n == 3 and scatter == pytest.approx(expected_seed_sd(offsets()), rel=0.01)
    # three single-seed curves: the 95 % quantile of the range of 3 normals, 3.314
    assert tol == pytest.approx(2 * scatter) and factor == pytest.approx(3.314, abs=1e-3)
    assert one_seed == pytest.approx(factor * scatter)
    _, _, _, scatter, factor, one_seed = calibration[
        "Z is a function of Φ − Φ_J alone at μ_f = 0.0"
    ]
    assert scatter == pytest.approx(0.0101, abs=5e-5) and one_seed == pytest.approx(
        factor * scatter
    )
    assert calibration["ε_J independent of ν at μ_f = 0.0"][4] == pytest.approx(1.960, abs=1e-3)
    assert calibration["C_v decreases beyond Φ_J + 0.01"][4] == pytest.approx(1.645, abs=1e-3)
    # identical ε_J over seeds: no scatter; C_v's ρ = −1 for every seed: none either
    assert calibration["ε_J independent of ν at μ_f = 0.0"][3] == 0.0
    assert calibration["C_v decreases beyond Φ_J + 0.01"][3] == 0.0
    assert "## Calibration" in report and "| one seed's scatter |" in report
    assert reproduce.RULES in report
    verdict, calibration, text = claims["σ_yy/E* against Φ collapses over ν at μ_f = 0.0"]
    assert (verdict, calibration) == (analysis.HOLDS, "calibrated on 3 seeds")
    off = offsets()
    spread, sd = expected_spread(off), expected_seed_sd(off)
    numbers = re.search(
        r"spread ([\d.]+) decades .* tolerance ([\d.]+) \(2 × seed s.d. ([\d.]+)\)", text
    )
    assert numbers is not None
    assert float(numbers[1]) == pytest.approx(spread, rel=0.02)  # printed to 3 digits
    assert float(numbers[2]) == pytest.approx(2 * sd, rel=0.01)
    assert float(numbers[3]) == pytest.approx(sd, rel=0.01)
    assert "label shuffle p = 0.861" in text  # 31 of the 36 relabellings spread as much
    # Z: means 1, 1.2, 1.4 of the same curve: relative spread 0.4/1.2; seed s.d. 1 % of each,
    # pooled √(mean of 1, 1.2², 1.4²) · 0.01 / 1.2 = 0.0101
    verdict, _, text = claims["Z is a function of Φ − Φ_J alone at μ_f = 0.0"]
    assert verdict == analysis.DOES_NOT_HOLD
    assert "spread 0.333 over 3 groups × 3 seeds" in text
    assert "tolerance 0.0202 (2 × seed s.d. 0.0101)" in text
    for mu, other in ((0.0, 0.8), (0.8, 0.0)):
        verdict, _, text = claims[f"ε_J independent of ν at μ_f = {mu}"]
        assert verdict == analysis.HOLDS
        assert "Δ = 0 ± 0 (paired s.e.) over 3 seeds, tolerance 0.0005" in text
        assert (
            f"control (μ_f = {other}): |Δ| = 0.02 (needs ≥ 3 × the widest pair tolerance 0.0005)"
            in text
        )
    verdict, _, text = claims["C_v decreases beyond Φ_J + 0.01"]
    assert verdict == analysis.HOLDS
    assert text.startswith("6 holds, 0 does not hold, 0 inconclusive of 6 (ν, μ_f)")
    assert "Spearman ρ̄ = -1.000 over 3 seeds (28 points each)" in text
    verdict, _, text = claims["More non-affine events for compressible particles at μ_f = 0.8"]
    assert verdict == analysis.HOLDS
    assert "Δ = 2 ± 0 (paired s.e.) events per run over 3 seeds at 5σ (3σ: 2, 8σ: 2)" in text
    assert "control (μ_f = 0.0): Δ = 0" in text
    # 3 events over ε 0.4 against 1 over 0.2: 0.75 − 0.5 per 0.1 of strain
    assert "Per 0.1 of strain (not judged): Δ = 0.25 ± 0, from ε = 0.4 against 0.2 per run" in text


def test_report_says_why_a_claim_is_not_tested() -> None:
    m = synthetic_measures()
    # Z curves of each ν on x ranges that do not overlap
    apart = {
        nu: {s: (x + 10 * g, y) for s, (x, y) in fam.items()}
        for g, (nu, fam) in enumerate(m.z_curves.items())
    }
    sc = reproduce.Scale("smoke", {}, NU, (0.0, 0.8), (1, 2, 3), 0.86, 0.91)
    broken = reproduce._Measures(**{**m.__dict__, "z_curves": apart})
    report = reproduce._report(sc, "s", {}, [], broken, 0.0, 0.8)
    lines = [ln for ln in report.splitlines() if ln.startswith("- Z is")]
    assert len(lines) == 1
    assert lines[0].startswith(
        "- Z is a function of Φ − Φ_J alone at μ_f = 0.0: **not tested** — invalid value for "
        "`curves`: their x ranges"
    )
    assert "do not overlap" in lines[0]


def one_seed(measures: reproduce._Measures) -> reproduce._Measures:
    """``measures`` with seed 1 alone."""
    fields = {}
    for name in reproduce._Measures.__dataclass_fields__:
        value = getattr(measures, name)
        if isinstance(value, dict):
            value = {k: ({1: v[1]} if isinstance(v, dict) else v) for k, v in value.items()}
        fields[name] = value
    return reproduce._Measures(**fields)


def test_one_seed_scale_borrows_its_tolerances(monkeypatch) -> None:
    sc = reproduce.Scale("smoke", {}, NU, (0.0, 0.8), (1,), 0.86, 0.91, borrow="calibrated")
    stress_claim = "σ_yy/E* against Φ collapses over ν at μ_f = 0.0"
    monkeypatch.setitem(reproduce.BORROWED_CALIBRATIONS, "calibrated", {stress_claim: 0.0123})
    monkeypatch.setitem(reproduce.BORROWED_SOURCES, "calibrated", "a 3-seed scale")
    verdicts = dict(reproduce.claim_verdicts(sc, one_seed(synthetic_measures()), 0.0, 0.8))
    stress = verdicts[stress_claim]
    assert stress.n_seeds == 1 and stress.tolerance == 0.0123
    assert stress.tolerance_rule == "0.0123 borrowed from a 3-seed scale (1 seed)"
    assert stress.calibration == "borrowed calibration (1 seed)"
    # a claim the table lacks keeps its declared default
    z = verdicts["Z is a function of Φ − Φ_J alone at μ_f = 0.0"]
    assert z.tolerance == reproduce.Z_DEFAULT_TOLERANCE
    assert z.calibration == "uncalibrated (1 seed)"


def test_paper_claims_report_borrows_from_medium() -> None:
    """With the real borrowed table, every tolerance of a one-seed paper-claims report but the
    events' comes from the medium calibration, and its rule says so."""
    sc = reproduce.SCALES["paper-claims"]
    verdicts = dict(reproduce.claim_verdicts(sc, one_seed(synthetic_measures()), 0.0, 0.8))
    table = reproduce.BORROWED_CALIBRATIONS["medium"]
    tested = [
        "σ_yy/E* against Φ collapses over ν at μ_f = 0.0",
        "Z is a function of Φ − Φ_J alone at μ_f = 0.0",
        "ε_J independent of ν at μ_f = 0.0",
        "ε_J independent of ν at μ_f = 0.8",
        "C_v decreases beyond Φ_J + 0.01",
    ]
    assert all(not isinstance(verdicts[claim], str) for claim in tested)
    for claim in tested:
        v = verdicts[claim]
        assert v.tolerance == table[claim], claim
        assert v.calibration == "borrowed calibration (1 seed)"
        assert "the medium scale's 3 seeds at 150 disks" in v.tolerance_rule


def test_a_grid_with_no_finished_point_says_so(tmp_path, monkeypatch) -> None:
    """Every point stopped (here: reported interrupted by the sweep): reproduce names them and
    says how to continue, instead of failing inside the analysis."""
    from grancd import sweep

    def stopped(spec, *args, **kwargs):
        return [
            sweep.PointResult(
                index=p.index,
                values=p.values,
                hash=p.hash,
                status="interrupted",
                attempts=1,
                phi_J=None,
                eps_J=None,
                phi_final=None,
                sigma_yy_over_E_final=None,
                wall_time=1.0,
                error="SIGINT",
                path=spec.out / "points" / p.hash,
            )
            for p in spec.points()
        ]

    monkeypatch.setattr(sweep, "run_sweep", stopped)
    with pytest.raises(grancd.GrancdError, match="no point of the 'smoke' scale") as err:
        reproduce.reproduce("smoke", tmp_path / "out")
    assert "nu0.05_mu0_seed1 interrupted (SIGINT)" in str(err.value)
    assert "run the same command again to continue the interrupted points" in str(err.value)
    assert "failed points" not in str(err.value)
    assert not (tmp_path / "out" / "report.md").exists()

    def failed(spec, *args, **kwargs):
        return [
            dataclasses.replace(r, status="failed", error="SolverError: element 3 inverted")
            for r in stopped(spec)
        ]

    monkeypatch.setattr(sweep, "run_sweep", failed)
    with pytest.raises(grancd.GrancdError, match="no point of the 'smoke' scale") as err:
        reproduce.reproduce("smoke", tmp_path / "out")
    assert "nu0.495_mu0.8_seed1 failed (SolverError: element 3 inverted)" in str(err.value)
    assert "say why in their error.txt" in str(err.value) and "again" not in str(err.value)
    with pytest.raises(grancd.ConfigError, match="invalid value for `points`"):
        reproduce.reproduce("smoke", tmp_path / "out", run=False, points=["nu0.05_mu0_seed1"])


def test_every_names_the_least_favourable_case() -> None:
    """A claim made for every (ν, μ_f) takes the numbers of its weakest case: the lowest
    verdict, and among equal verdicts the statistic least far inside its tolerance (for C_v, the
    mean rank correlation nearest its negative tolerance), not the first listed."""

    def verdict(label: str, rho: float, tol: float, scatter: float) -> analysis.ClaimVerdict:
        return analysis.ClaimVerdict(
            label, rho, tol, "rule", 3, float("nan"), "", "", f"ρ̄ = {rho}",
            {"one_seed_scatter": scatter},
        )  # fmt: skip

    holds = {
        "ν = 0.05, μ_f = 0": verdict(analysis.HOLDS, -0.965, -0.008, 0.0071),
        "ν = 0.34, μ_f = 0": verdict(analysis.HOLDS, -0.902, -0.2, 0.127),
        "ν = 0.495, μ_f = 0": verdict(analysis.HOLDS, -0.999, -0.001, 0.001),
    }
    every = reproduce._every(holds, "(ν, μ_f)")
    assert every.verdict == analysis.HOLDS
    assert (every.statistic, every.details["one_seed_scatter"]) == (-0.902, 0.127)
    assert "3 holds" in every.text and "least favourable ν = 0.34, μ_f = 0" in every.text
    mixed = {**holds, "ν = 0.05, μ_f = 0.8": verdict(analysis.INCONCLUSIVE, -0.99, -0.5, 0.3)}
    worst = reproduce._every(mixed, "(ν, μ_f)")
    assert worst.verdict == analysis.INCONCLUSIVE and worst.statistic == -0.99


def test_export_needs_a_whole_report(tmp_path) -> None:
    """An export copies a report with its jamming readings; a directory without them (not a
    reproduce directory, or one whose report predates data/jamming.csv) is refused before
    anything is copied, naming the directory."""
    out, dest = tmp_path / "out", tmp_path / "dest"
    (out / "data").mkdir(parents=True)
    (out / "report.md").write_text("# grancd reproduce\n")
    (out / "summary.csv").write_text("index,hash,status\n")
    with pytest.raises(grancd.ConfigError, match=r"invalid value for `out`: .*holds no report"):
        reproduce.export_results(out, dest, command="test")
    assert not dest.exists()


def test_curve_tables_keep_nine_significant_digits(tmp_path) -> None:
    """The figures' curve tables round each float to CURVE_DIGITS significant digits (so that
    a study's exported data stays small); ints and labels are left alone, and a table written
    without digits (jamming.csv: Φ_J is read back from it exactly) keeps every float's repr."""
    row = [0.05, 3, "paper", np.float64(0.7607221246639351), -2.5e-07]
    reproduce._write_csv(tmp_path / "curve.csv", list("abcde"), [row], reproduce.CURVE_DIGITS)
    reproduce._write_csv(tmp_path / "exact.csv", list("abcde"), [row])
    assert (tmp_path / "curve.csv").read_text() == "a,b,c,d,e\n0.05,3,paper,0.760722125,-2.5e-07\n"
    exact = (tmp_path / "exact.csv").read_text().splitlines()[1].split(",")
    assert float(exact[3]) == 0.7607221246639351
