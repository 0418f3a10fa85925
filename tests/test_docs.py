"""The documentation is executed and checked, so it cannot rot: every ```python block of README.md
and of the tutorial pages (docs/tutorials/), the doctests of the package's modules, the
configuration reference (every key of every preset is on the generated page) and the commands of
the verification page (every test they name exists)."""

from __future__ import annotations

import doctest
import importlib
import importlib.util
import pathlib
import re
import shlex
from types import ModuleType

import pytest

import grancd

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
BLOCK = re.compile(r"```python\n(.*?)```", re.S)
PRINT_NOTE = re.compile(r"print\(.*\)\s+#\s*(.+)")
README_BLOCKS = BLOCK.findall((ROOT / "README.md").read_text())
#: The modules whose docstrings carry examples (each must have at least one).
MODULES = ["grancd.material", "grancd.analysis"]

#: Tutorial pages that need software the tests do not have; each says so on the page.
NOT_RUN = ("paraview.md",)
TUTORIALS = sorted(p.name for p in (DOCS / "tutorials").glob("*.md") if p.name not in NOT_RUN)


def test_readme_has_examples() -> None:
    assert len(README_BLOCKS) >= 1


@pytest.mark.parametrize("block", README_BLOCKS, ids=lambda b: b.splitlines()[0][:40])
def test_readme_example_runs(block: str, tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    out = capsys.readouterr().out
    # a print annotated "# value (remark)" must print exactly `value`, in order
    expected = [m.split()[0] for m in PRINT_NOTE.findall(block)]
    lines = out.strip().splitlines()
    assert lines == expected, f"README promises {expected}, printed {lines}"


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests(name: str) -> None:
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no doctest left: drop it from MODULES"
    assert result.failed == 0


# ------------------------------------------------------------------------------ tutorials


def test_tutorials_are_found() -> None:
    assert {"single-disk.md", "compaction.md", "sweep.md", "results.md"} <= set(TUTORIALS)
    for name in NOT_RUN:
        assert "Not run by the tests" in (DOCS / "tutorials" / name).read_text()


@pytest.mark.parametrize("page", TUTORIALS)
def test_tutorial_runs(page: str, tmp_path, monkeypatch, capsys) -> None:
    """The blocks of a page run in order in one namespace (a tutorial builds on its earlier
    blocks); a print annotated "# text" must print exactly `text`, block by block."""
    blocks = BLOCK.findall((DOCS / "tutorials" / page).read_text())
    assert blocks, page
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "__tutorial__"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"docs/tutorials/{page} block {k + 1}", "exec"), namespace)
        lines = capsys.readouterr().out.strip().splitlines()
        expected = [m.strip() for m in PRINT_NOTE.findall(block)]
        assert lines == expected, f"{page} block {k + 1} promises {expected}, printed {lines}"


# ------------------------------------------------------------------------------ configuration


def _config_reference() -> ModuleType:
    path = DOCS / "hooks" / "config_reference.py"
    spec = importlib.util.spec_from_file_location("config_reference", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reference() -> tuple[ModuleType, str]:
    module = _config_reference()
    return module, module.render()


@pytest.mark.parametrize("preset", grancd.Config.presets())
def test_every_configuration_key_is_on_the_reference_page(reference, preset: str) -> None:
    _, page = reference
    cfg = grancd.Config.preset(preset).resolved()
    keys = [f"{section}.{key}" for section, table in cfg.to_dict().items() for key in table]
    # unset optional keys too: every field of every section
    keys += [key for key, _ in _config_reference().schema()]
    assert len(keys) > 60
    rows = {line.split("|")[1].strip() for line in page.splitlines() if line.startswith("| `")}
    missing = [k for k in keys if f"`{k}`" not in rows]
    assert not missing, f"not on the configuration page: {missing}"


def test_reference_rows_quote_the_validators(reference) -> None:
    _, page = reference
    row = next(line for line in page.splitlines() if line.startswith("| `material.nu`"))
    cells = [c.strip() for c in row.split("|")[1:-1]]
    assert cells == [
        "`material.nu`",
        "number",
        "`0.34`",
        "-1 < material.nu and material.nu < 0.5",
        "—",
        "Poisson's ratio (3D value, plane strain)",
    ]
    theta = next(line for line in page.splitlines() if line.startswith("| `solver.theta`"))
    assert "0.5 <= theta <= 1" in theta  # the native core's range


def test_reference_refuses_a_key_without_unit(reference, monkeypatch) -> None:
    module, _ = reference
    entries = module.python_entries()
    assert entries["output.every"] == ("m", "wall travel between outputs (rounded to whole steps)")
    del entries["output.every"]
    monkeypatch.setattr(module, "python_entries", lambda: entries)
    with pytest.raises(RuntimeError, match=r"without a unit and meaning: \['output.every'\]"):
        module.render()
    monkeypatch.undo()
    # `[solver]` and `[contact]` units and meanings are the native schema's only
    python = module.python_entries()
    assert not [k for k in python if k.startswith(("solver.", "contact."))]
    assert module.native_entries()["contact.friction"] == (
        "—",
        "Coulomb coefficient μ_f between particles",
    )
    monkeypatch.setattr(module, "native_entries", lambda: {})
    with pytest.raises(RuntimeError, match="solver.penetration_guard"):
        module.render()
    # a key declared in both places is refused
    monkeypatch.undo()
    twice = {**python, "contact.friction": ("—", "a second copy")}
    monkeypatch.setattr(module, "python_entries", lambda: twice)
    with pytest.raises(RuntimeError, match=r"declared both .*\['contact.friction'\]"):
        module.render()


# ------------------------------------------------------------------------------ verification


def _verification_commands() -> list[list[str]]:
    text = (DOCS / "verification.md").read_text()
    # the last cell of every table row
    commands = re.findall(r"\| `((?:pytest|cargo test) [^`]+)` \|$", text, re.M)
    return [shlex.split(c) for c in commands]


def _test_functions(path: pathlib.Path, pattern: str) -> set[str]:
    return set(re.findall(pattern, path.read_text(), re.M))


def test_verification_commands_name_existing_tests() -> None:
    commands = _verification_commands()
    assert len(commands) >= 50
    for cmd in commands:
        if cmd[0] == "pytest":
            node = next(arg for arg in cmd if "::" in arg)
            file, _, name = node.partition("::")
            assert (ROOT / file).is_file(), cmd
            assert name in _test_functions(ROOT / file, r"^def (test_\w+)\("), cmd
        else:
            assert cmd[:5] == ["cargo", "test", "-p", "grancd-core", "--release"], cmd
            if cmd[5] == "--lib":
                # a module's unit tests: the filter is its module path
                module = ROOT / "rust" / "grancd-core" / "src" / cmd[6].replace("::", "/")
                assert module.with_suffix(".rs").is_file(), cmd
                assert "#[test]" in module.with_suffix(".rs").read_text(), cmd
                continue
            assert cmd[5] == "--test", cmd
            path = ROOT / "rust" / "grancd-core" / "tests" / f"{cmd[6]}.rs"
            assert path.is_file(), cmd
            if len(cmd) > 7:
                tests = _test_functions(path, r"#\[test\]\s*(?:#\[\w+\]\s*)*fn (\w+)\(")
                assert any(cmd[7] in t for t in tests), cmd


def test_api_page_names_every_top_level_export() -> None:
    """The API page's opening paragraph lists what ``import grancd`` gives, each with the module
    whose section documents it; a name added to ``grancd.__all__`` must be added there too."""
    page = (DOCS / "api.md").read_text()
    intro = page.split(":::", 1)[0]
    exported = [name for name in grancd.__all__ if name != "__version__"]
    assert len(exported) == 17
    missing = [name for name in exported if f"`{name}`" not in intro]
    assert missing == []
    for name in exported:
        module = getattr(grancd, name).__module__
        assert f"::: {module}" in page, (name, module)
