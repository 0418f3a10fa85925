"""What made a result: the grancd version and, for a source checkout, its git commit.

Every run writes these in the header of its ``config.toml``, so that a committed result names
the code that produced it even when the package was rebuilt since."""

from __future__ import annotations

import functools
import pathlib
import platform
import subprocess

from ._core import __version__

#: The commit of an installation that is not a git checkout (e.g. a wheel from PyPI).
NOT_A_CHECKOUT = "unknown (not a git checkout)"


#: What makes the package's numbers: a change to any of these makes a checkout dirty.
CODE_PATHS = ("python", "rust", "Cargo.toml", "Cargo.lock", "pyproject.toml")


@functools.cache
def source_commit() -> str:
    """The commit of the source tree this package is imported from, with ``-dirty`` when its
    code (:data:`CODE_PATHS`) has uncommitted changes, or :data:`NOT_A_CHECKOUT`. Results,
    docs and benchmarks are left out, so that exporting results into the checkout does not
    mark the code that made them dirty. Cached: the package's own sources do not change under
    a running process that matters here."""
    return checkout_commit(pathlib.Path(__file__).resolve().parent.parent.parent)


def checkout_commit(root: pathlib.Path) -> str:
    """The commit of the git checkout at ``root``, with ``-dirty`` when its code
    (:data:`CODE_PATHS`) has uncommitted changes, or :data:`NOT_A_CHECKOUT`."""
    if not (root / ".git").exists():
        return NOT_A_CHECKOUT
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--"]
            + list(CODE_PATHS),
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return NOT_A_CHECKOUT
    return f"{head}-dirty" if dirty else head


def provenance() -> dict[str, str]:
    """The version, commit, host and Python of this process, as run metadata records them."""
    return {
        "grancd_version": __version__,
        "source_commit": source_commit(),
        "host": platform.node(),
        "python": platform.python_version(),
    }
