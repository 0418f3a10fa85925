"""``grancd reproduce`` end to end: the smoke scale in the default suite (the pipeline: sweep,
analyses, figures, tidy data, report), the quick scale as a slow test."""

from __future__ import annotations

import csv

import pytest

import grancd
from grancd.analysis import series_jamming_point
from grancd.cli import main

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
    """The rows the report's Φ_J table of the one-seed smoke grid must have for ``wall``."""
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
            jp = series_jamming_point(run.series, e_star, wall=wall)
            cells.setdefault(nu, []).append(f"{jp.phi:.4f} ± 0.0000")
    return [f"| {nu} | " + " | ".join(c) + " |" for nu, c in cells.items()]


def test_reproduce_smoke(tmp_path, capsys) -> None:
    out = tmp_path / "reproduce"
    assert main(["reproduce", "--scale", "smoke", "--out", str(out), "--workers", "2"]) == 0
    report = check_outputs(out, 4)
    # every (ν, μ_f) of the smoke grid jammed and has its Φ_J in both tables: read on the
    # mobile wall first, then on min(top, bottom)
    table = [line for line in report.splitlines() if line.startswith("| 0.")]
    assert table == phi_j_rows(out, "mobile") + phi_j_rows(out, "min")
    assert "holds" in report
    # a second call reuses the finished points
    assert main(["reproduce", "--scale", "smoke", "--out", str(out), "--workers", "2"]) == 0
    with open(out / "summary.csv") as f:
        assert {r["status"] for r in csv.DictReader(f)} == {"skipped"}


def test_unknown_scale_is_named(tmp_path, capsys) -> None:
    assert main(["reproduce", "--scale", "huge", "--out", str(tmp_path)]) == 2
    assert "`--scale`: 'huge'" in capsys.readouterr().err


@pytest.mark.slow
def test_reproduce_quick(tmp_path) -> None:
    out = tmp_path / "reproduce"
    assert main(["reproduce", "--scale", "quick", "--out", str(out)]) == 0
    check_outputs(out, 12)
