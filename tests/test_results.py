"""The committed results (``results/``) are what the code gives.

The default suite checks that they are complete and small: every point of each summary has its
series and resolved configuration, whose hash is the point's, and the directory stays under
20 MB. The slow test regenerates the first outputs of one ``results/medium`` point and compares
them with its committed series (rtol 1e-9: runs are deterministic), so the results cannot drift
silently from the code; a deliberate change that moves them regenerates them in the same
commit (``grancd reproduce --scale medium --out DIR --export results/medium``)."""

from __future__ import annotations

import csv
import pathlib

import numpy as np
import pytest

from grancd import Config, Simulation
from grancd.reproduce import POINT_FILES, point_label
from grancd.simulation import SERIES_COLUMNS, read_series

RESULTS = pathlib.Path(__file__).resolve().parent.parent / "results"
#: The point the slow test regenerates, and how many of its outputs.
POINT = RESULTS / "medium" / "points" / "nu0.34_mu0.2_seed1"
OUTPUTS = 20


def exported_scales() -> list[pathlib.Path]:
    return sorted(p.parent for p in RESULTS.glob("*/PROVENANCE.md"))


def test_results_are_complete_and_small() -> None:
    scales = exported_scales()
    assert RESULTS / "medium" in scales
    total = sum(f.stat().st_size for f in RESULTS.rglob("*") if f.is_file())
    assert total < 20e6, f"results/ holds {total / 1e6:.1f} MB"
    for scale in scales:
        with open(scale / "summary.csv") as f:
            rows = list(csv.DictReader(f))
        assert rows, scale
        for row in rows:
            point = scale / "points" / point_label(row)
            assert (point / "series.csv").exists() and (point / "config.toml").exists(), point
            assert {p.name for p in point.iterdir()} <= set(POINT_FILES), point
            assert Config.from_toml(point / "config.toml").hash() == row["hash"], point
            provenance = (scale / "PROVENANCE.md").read_text()
            assert f"| {point.name} |" in provenance, point


@pytest.mark.slow
def test_committed_medium_point_is_what_the_code_gives(tmp_path) -> None:
    committed = read_series(POINT / "series.csv")
    cfg = Config.from_toml(POINT / "config.toml").with_overrides(
        {"loading.stop_wall_displacement": float(committed["wall_displacement"][OUTPUTS - 1])}
    )
    run = Simulation(cfg, tmp_path / "point").run()
    assert len(run) == OUTPUTS
    for column in SERIES_COLUMNS:
        np.testing.assert_allclose(
            run.series[column], committed[column][:OUTPUTS], rtol=1e-9, atol=0, err_msg=column
        )
