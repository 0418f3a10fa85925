"""The ``--vector-width`` option of the benchmarks: which copy of the native kernels runs.

The kernels' results are bit-identical for every width (docs/method.md#vector-width), so timing
one build at two widths measures what the width buys. A grancd without the choice runs its
baseline build and is recorded as such.
"""

from __future__ import annotations

import argparse

import grancd

WIDTHS = ["baseline", "avx2", "avx512"]


def add_argument(ap: argparse.ArgumentParser) -> None:
    ap.add_argument(
        "--vector-width",
        choices=WIDTHS,
        help="use at most this vector width in the native kernels (default: the CPU's widest)",
    )


def apply(args: argparse.Namespace) -> str:
    """Set the width asked for, if any, and return the one in use."""
    core = grancd._core
    if not hasattr(core, "vector_width"):
        if args.vector_width not in (None, "baseline"):
            raise SystemExit(f"--vector-width {args.vector_width}: this grancd has no choice")
        return "baseline (no choice in this grancd)"
    if args.vector_width is not None:
        return str(core.set_vector_width(args.vector_width))
    return str(core.vector_width())
