"""The committed results (results/medium, results/medium-anj, results/paper-claims,
results/paper-claims-damped): they are their scales' points, small enough to keep, readable
without results.h5, and still what the code makes (a slow test regenerates the first outputs of
one point: runs are deterministic)."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest

import grancd
from grancd import analysis, digest, reproduce

RESULTS = pathlib.Path(__file__).resolve().parents[1] / "results"
MEDIUM = RESULTS / "medium"
#: The point the slow test regenerates (the first of the grid to finish).
REGENERATED = "nu0.495_mu0_seed1"
#: Outputs it regenerates, and the agreement asked of them (same code, same machine kind).
FIRST_OUTPUTS = 20
RTOL = 1e-9
#: Size limit of everything under results/.
MAX_BYTES = 20 * 2**20


#: The scales results/ holds, each in results/<scale>/.
EXPORTED_SCALES = (
    "medium",
    "medium-anj",
    "paper-claims",
    "paper-claims-anj",
    "paper-claims-damped",
)


#: Points still running, exported part-way with their checkpoints (checkpoints/<scale>/), so
#: that they go on from a new machine; a point leaves when it finishes.
CHECKPOINTS = RESULTS.parent / "checkpoints"
MAX_CHECKPOINT_BYTES = 40 * 2**20


def exported_points(scale: str = "medium", root: pathlib.Path = RESULTS) -> list[pathlib.Path]:
    return sorted(p for p in (root / scale / "points").iterdir() if p.is_dir())


def test_results_are_the_scales_points_and_small() -> None:
    assert sorted(p.name for p in RESULTS.iterdir() if p.is_dir()) == sorted(EXPORTED_SCALES)
    for scale in EXPORTED_SCALES:
        check_exported_scale(scale)
    size = sum(f.stat().st_size for f in RESULTS.rglob("*") if f.is_file())
    assert size < MAX_BYTES, f"results/ is {size / 2**20:.1f} MB"


def check_exported_scale(scale: str, root: pathlib.Path = RESULTS) -> None:
    points = exported_points(scale, root)
    assert points, f"{root.name}/{scale} holds no point"
    expected = {
        reproduce.point_label(p.values): p.hash
        for p in reproduce.sweep_spec(scale, root / scale).points()
    }
    if root == RESULTS:
        assert any(grancd.load(path).status == "finished" for path in points)
    for path in points:
        assert path.name in expected, f"{path.name} is not a point of the {scale} scale"
        run = grancd.load(path)
        assert run.config.hash() == expected[path.name], f"{path.name}: another configuration"
        names = {f.name for f in path.iterdir()}
        assert {"config.toml", "status.json", "timing.json"} <= names, path.name
        assert {f"{n}.gz" for n in reproduce.GZIPPED} <= names, path.name
        assert not {"results.h5", "checkpoint", "frames"} & names, path.name
        if run.status in ("interrupted", "failed"):  # exported part-way: it goes on from
            # its checkpoint (one that failed, with the failure's record, for a mended code)
            assert reproduce.PART_WAY_CHECKPOINT in names, path.name
            status = json.loads((path / "status.json").read_text())
            assert status["outputs"] == len(run), path.name
            if run.status == "failed":
                assert "error.txt" in names and status["reason"], path.name
                assert status["checkpoint_outputs"] == status["outputs"], path.name
        else:
            assert run.status == "finished", path.name
        # read without results.h5: the digest covers the run from its first output to its last
        obs = digest.read_observables(path)
        np.testing.assert_array_equal(obs["output"], run.series["output"])
        assert analysis.cv_series(path)["phi"].size > 0


def test_checkpoints_are_points_still_running() -> None:
    """checkpoints/<scale>/ holds part-way exports only (each goes on from its checkpoint,
    with the scale's configuration of today; one that failed says why), none finished in
    results/, within its budget."""
    if not CHECKPOINTS.exists():
        pytest.skip("no point is in progress")
    scales = sorted(p.name for p in CHECKPOINTS.iterdir() if p.is_dir())
    assert scales and set(scales) <= set(reproduce.SCALES), scales
    for scale in scales:
        check_exported_scale(scale, CHECKPOINTS)
        for path in exported_points(scale, CHECKPOINTS):
            assert grancd.load(path).status in ("interrupted", "failed"), path.name
            done = RESULTS / scale / "points" / path.name
            assert not done.exists() or grancd.load(done).status != "finished", path.name
    size = sum(f.stat().st_size for f in CHECKPOINTS.rglob("*") if f.is_file())
    assert size < MAX_CHECKPOINT_BYTES, f"checkpoints/ is {size / 2**20:.1f} MB"


@pytest.mark.slow
def test_first_outputs_regenerate(tmp_path) -> None:
    point = MEDIUM / "points" / REGENERATED
    assert point.is_dir(), f"{point} is missing"
    committed = grancd.load(point)
    cfg = committed.config
    last = FIRST_OUTPUTS - 1
    # stop at output `last`: the stop criteria decide when a run ends, never how it moves
    stop = float(committed.series["wall_displacement"][last])
    cfg = cfg.replace("loading.stop_wall_displacement", stop * (1 - 1e-9)).replace(
        "loading.stop_phi", None
    )
    run = grancd.Simulation(cfg, tmp_path / "again").run()
    assert len(run) == FIRST_OUTPUTS
    for name, column in run.series.items():
        np.testing.assert_allclose(
            column, committed.series[name][:FIRST_OUTPUTS], rtol=RTOL, atol=0, err_msg=name
        )


def test_one_seed_scales_borrow_the_medium_calibration() -> None:
    """The paper-size one-seed scales take their tolerances from results/medium's calibration
    table (4 significant figures), every claim but the event counts, which grow with size."""
    import csv

    with open(MEDIUM / "data" / "calibration.csv", newline="", encoding="utf-8") as f:
        table = {row["claim"]: float(row["one_seed_tolerance"]) for row in csv.DictReader(f)}
    borrowed = reproduce.BORROWED_CALIBRATIONS["medium"]
    events = {claim for claim in table if claim.startswith("More non-affine events")}
    assert len(events) == 1
    assert set(borrowed) == set(table) - events
    for claim, value in borrowed.items():
        assert value == pytest.approx(table[claim], rel=5e-4), claim
    one_seed_paper_size = [
        name for name, sc in reproduce.SCALES.items() if sc.preset == "paper" and len(sc.seeds) == 1
    ]
    assert {"paper-claims", "paper-claims-anj", "paper-claims-damped"} <= set(one_seed_paper_size)
    for name in one_seed_paper_size:  # a new one-seed scale of this size is covered too
        assert reproduce.SCALES[name].borrow == "medium", name
    assert "150 disks" in reproduce.BORROWED_SOURCES["medium"]


def test_only_the_drawn_point_keeps_its_non_affine_map() -> None:
    """A map is the largest file of a point; the export keeps the one fig7 draws."""
    nus = tuple(float(v) for v in reproduce.SCALES["medium"].nu)
    nu, mu = reproduce.map_group(nus, reproduce.SCALES["medium"].friction)
    assert (nu, mu) == (0.34, 0.2)
    with_map = [p.name for p in exported_points() if (p / digest.NON_AFFINE_MAP).exists()]
    assert with_map == ["nu0.34_mu0.2_seed1"]


@pytest.mark.parametrize("scale", EXPORTED_SCALES)
def test_reports_are_what_the_code_makes(scale, tmp_path) -> None:
    """The committed report of each scale is the one today's analysis writes from its
    committed points (and the part-way ones): a change to a measure or a rule regenerates it."""
    exports = [RESULTS / scale]
    if (CHECKPOINTS / scale).exists():
        exports.append(CHECKPOINTS / scale)
    report = reproduce.reproduce(scale, tmp_path / scale, run=False, resume_from=exports)
    committed = (RESULTS / scale / "report.md").read_text(encoding="utf-8")
    assert report.read_text(encoding="utf-8") == committed, (
        f"results/{scale}/report.md is not what the code makes: regenerate it "
        f"(grancd reproduce --scale {scale} ... --export results/{scale})"
    )
