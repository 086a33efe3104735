"""The README's Python examples and the docstrings' examples are executed."""

from __future__ import annotations

import doctest
import os
import re

import pytest

import wsnav
import wsnav._wsnav
import wsnav.config
import wsnav.geodesy
import wsnav.plot

from conftest import ROOT

README = ROOT / "README.md"


def _python_blocks() -> list:
    if not README.exists():
        return []
    return re.findall(r"^```python\n(.*?)^```", README.read_text(encoding="utf-8"), flags=re.S | re.M)


@pytest.mark.parametrize("index", range(max(1, len(_python_blocks()))))
def test_readme_python_blocks_run(index: int, tmp_path, monkeypatch) -> None:
    blocks = _python_blocks()
    if not blocks:
        pytest.skip("README.md has no ```python block yet")
    monkeypatch.chdir(tmp_path)  # examples that write files write them here
    pytest.importorskip("matplotlib") if "wsnav.plot" in blocks[index] else None
    if "matplotlib" in blocks[index]:
        import matplotlib

        matplotlib.use("Agg")
    code = compile(blocks[index], f"README.md python block {index + 1}", "exec")
    exec(code, {"__name__": "__readme__"})  # noqa: S102 - the README's own examples


@pytest.mark.parametrize("module", [wsnav, wsnav.plot, wsnav._wsnav, wsnav.config, wsnav.geodesy], ids=lambda m: m.__name__)
def test_docstring_examples(module) -> None:
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = finder.find(module, module.__name__, globs={"wsnav": wsnav})
    if module is wsnav._wsnav:
        # pyo3 classes are not found by the finder (their __module__ is the extension's)
        for cls in (wsnav.WheelspeedFilter,):
            tests += finder.find(cls, cls.__name__, globs={"wsnav": wsnav})
    examples = sum(len(t.examples) for t in tests)
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0
    if module is not wsnav.plot:
        assert examples > 0


def test_docs_python_md_walkthrough_runs(tmp_path, monkeypatch) -> None:
    """docs/python.md's blocks, in order, in one namespace, from a scratch folder that sees the
    repository's tests/ (the files it writes land there). A block that needs matplotlib (or
    pandas and pyarrow) is skipped where it is not installed; the others still run."""
    text = (ROOT / "docs" / "python.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert len(blocks) >= 6
    (tmp_path / "tests").symlink_to(ROOT / "tests")
    monkeypatch.chdir(tmp_path)
    try:
        import matplotlib  # noqa: F401
        have_plot = True
    except ImportError:
        have_plot = False
    try:
        import pandas  # noqa: F401
        import pyarrow  # noqa: F401
        have_tables = True
    except ImportError:
        have_tables = False
    namespace: dict = {"__name__": "__docs__"}
    ran = 0
    for i, block in enumerate(blocks):
        if ("matplotlib" in block and not have_plot) or ("import pandas" in block and not have_tables):
            continue
        exec(compile(block, f"docs/python.md python block {i + 1}", "exec"), namespace)  # noqa: S102
        ran += 1
    assert ran >= len(blocks) - 2
    assert (tmp_path / "gyro.kml").exists() and (tmp_path / "gyro.geojson").exists()
