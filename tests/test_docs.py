"""Examples in the documentation are executed, so they cannot rot: every ```python block of
README.md, and the doctests of the package's modules."""

from __future__ import annotations

import doctest
import importlib
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
README_BLOCKS = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
MODULES = ["grancd.material", "grancd.mesh", "grancd.errors"]


def test_readme_has_examples() -> None:
    assert len(README_BLOCKS) >= 1


@pytest.mark.parametrize("block", README_BLOCKS, ids=lambda b: b.splitlines()[0][:40])
def test_readme_example_runs(block: str, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    # a print annotated "# value (remark)" must print exactly `value`, in order
    expected = [m.split()[0] for m in re.findall(r"print\(.*\)\s+#\s*(.+)", block)]
    lines = out.strip().splitlines()
    assert lines == expected, f"README promises {expected}, printed {lines}"


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests(name: str) -> None:
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0
