"""The package as a user installs it: one stable-ABI extension, complete metadata, and (under
``.ci/run``, which installs the built wheel) tests that run against that wheel, not against the
source tree's ``python/grancd``."""

from __future__ import annotations

import ast
import importlib.metadata
import os
import pathlib
import re
import sys

import pytest

import grancd

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: Set by .ci/run to the wheel it installed into the test environment.
WHEEL_ENV = "GRANCD_TEST_INSTALLED_WHEEL"


def test_extension_is_built_for_the_stable_abi() -> None:
    # one abi3 build serves every CPython >= 3.10; a build tagged cpython-311 serves only 3.11
    name = pathlib.Path(grancd._core.__file__).name
    assert name.split(".")[1] == "abi3", name


def test_installed_metadata_is_complete() -> None:
    meta = importlib.metadata.metadata("grancd")
    assert meta["Version"] == grancd.__version__
    assert meta["License-Expression"] == "MIT"
    assert meta["Requires-Python"] == ">=3.10"
    assert meta["Description-Content-Type"].startswith("text/markdown")
    assert meta["Summary"] and meta["Author"]
    urls = dict(u.split(", ", 1) for u in meta.get_all("Project-URL"))
    assert set(urls) == {"Homepage", "Documentation", "Source", "Issues"}
    classifiers = meta.get_all("Classifier")
    version = re.compile(r"Programming Language :: Python :: 3\.\d+")
    pythons = [c for c in classifiers if version.fullmatch(c)]
    minors = sorted(int(c.rsplit(".", 1)[1]) for c in pythons)
    # the listed versions start at requires-python and have no gap
    assert minors == list(range(10, 10 + len(minors))) and len(minors) >= 4, pythons
    assert "Typing :: Typed" in classifiers


def _normalized(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _imported_top_level_modules(package: pathlib.Path) -> set[str]:
    names: set[str] = set()
    for source in package.glob("*.py"):
        for node in ast.walk(ast.parse(source.read_text())):
            if isinstance(node, ast.Import):
                names |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return names


def test_every_imported_distribution_is_declared() -> None:
    # also the imports of other Python versions' branches (tomli below 3.11): a user installing
    # the wheel gets only what Requires-Dist names
    imported = _imported_top_level_modules(pathlib.Path(grancd.__file__).parent)
    third_party = {m for m in imported if m not in sys.stdlib_module_names and m != "grancd"}
    providers = importlib.metadata.packages_distributions()
    needed = {_normalized(d) for m in third_party for d in providers.get(m, [m])}
    requires = importlib.metadata.requires("grancd") or []
    declared = {_normalized(re.match(r"[A-Za-z0-9._-]+", r).group()) for r in requires}
    assert {"numpy", "tomli"} <= needed
    assert needed <= declared, sorted(needed - declared)


def test_tests_import_the_installed_wheel() -> None:
    wheel = os.environ.get(WHEEL_ENV)
    if not wheel:
        pytest.skip(f"only under .ci/run, which installs the wheel and sets {WHEEL_ENV}")
    assert pathlib.Path(wheel).name.startswith(f"grancd-{grancd.__version__}-cp310-abi3-"), wheel
    package = pathlib.Path(grancd.__file__).resolve()
    assert ROOT / "python" not in package.parents, f"grancd imported from the source: {package}"
    dist = importlib.metadata.distribution("grancd")
    installed = {pathlib.Path(str(dist.locate_file(f))).resolve() for f in dist.files or []}
    assert package in installed
    assert pathlib.Path(grancd._core.__file__).resolve() in installed
    assert any(f.name == "LICENSE" for f in dist.files or [])


def test_a_checkout_is_dirty_only_when_its_code_changed(tmp_path) -> None:
    """Results written into a checkout (an export) leave its commit clean; a code change does
    not."""
    import subprocess

    from grancd.provenance import checkout_commit

    repo = tmp_path / "repo"
    (repo / "python").mkdir(parents=True)
    (repo / "results").mkdir()
    for f in ("python/x.py", "results/report.md"):
        (repo / f).write_text("a\n")
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(["git", "init", "-q", str(repo)], check=True)
    subprocess.run([*git, "add", "-A"], check=True)
    subprocess.run([*git, "commit", "-qm", "c"], check=True)
    head = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True).stdout
    assert checkout_commit(repo) == head.strip()
    (repo / "results" / "report.md").write_text("b\n")
    assert checkout_commit(repo) == head.strip()
    (repo / "python" / "x.py").write_text("b\n")
    assert checkout_commit(repo) == head.strip() + "-dirty"
