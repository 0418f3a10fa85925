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


@functools.cache
def source_commit() -> str:
    """The commit of the source tree this package is imported from, with ``-dirty`` when it
    has uncommitted changes to tracked files, or :data:`NOT_A_CHECKOUT`. Cached: the
    package's own sources do not change under a running process that matters here."""
    root = pathlib.Path(__file__).resolve().parent.parent.parent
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
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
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
