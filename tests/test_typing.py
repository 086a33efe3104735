"""Issue 10, types: the README's Python quick start type-checks with ``mypy --strict`` as written,
the public signatures use ``Literal`` and ``NDArray`` and ``help()`` shows no ``Ellipsis``."""

from __future__ import annotations

import inspect
import re
import subprocess
import sys
import typing

import numpy as np
import pytest

import wsnav
import wsnav.config
import wsnav.export
import wsnav.geodesy
import wsnav.plot

from conftest import ROOT


def _python_blocks() -> list:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def test_readme_python_quick_start_passes_mypy_strict(tmp_path) -> None:
    pytest.importorskip("mypy")
    blocks = _python_blocks()
    assert blocks, "README.md has no ```python block"
    for i, block in enumerate(blocks):
        path = tmp_path / f"readme_block_{i + 1}.py"
        path.write_text(block, encoding="utf-8")
        proc = subprocess.run(
            [sys.executable, "-m", "mypy", "--strict", "--no-error-summary", "--cache-dir", str(ROOT / ".mypy_cache"), str(path)],
            capture_output=True, text=True, timeout=300, cwd=tmp_path,
        )
        assert proc.returncode == 0, f"README python block {i + 1}:\n{proc.stdout}{proc.stderr}"


def test_a_wrong_filter_name_is_a_type_error_for_mypy(tmp_path) -> None:
    """The check above could pass by accident if everything were Any: a typo in ``filter`` and
    a metrics lookup on an Optional must be caught."""
    pytest.importorskip("mypy")
    path = tmp_path / "wrong.py"
    path.write_text('import wsnav\nr = wsnav.run(wsnav.simulate(), filter="gyroo")\nx: float = r.east_m\ny = r.metrics["duration_s"]\n',
                    encoding="utf-8")
    proc = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--cache-dir", str(ROOT / ".mypy_cache"), str(path)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 1
    lines = proc.stdout.splitlines()
    assert any("wrong.py:2:" in x and "Literal['gyroo']" in x and "Literal['fused', 'wheelspeed', 'gyro'" in x for x in lines), proc.stdout
    assert any("wrong.py:3:" in x and "dtype[float64]" in x for x in lines), proc.stdout
    assert any("wrong.py:4:" in x and "not indexable" in x for x in lines), proc.stdout


def test_filter_is_a_literal_of_every_filter_and_arrays_are_ndarrays() -> None:
    hints = typing.get_type_hints(wsnav.run)
    literal = [a for a in typing.get_args(hints["filter"]) if a is not type(None)]
    assert len(literal) == 1 and typing.get_origin(literal[0]) is typing.Literal
    assert set(typing.get_args(literal[0])) == set(wsnav.FILTERS) | {"both", "all"}
    r_hints = typing.get_type_hints(wsnav.Result)
    assert r_hints["east_m"] == wsnav.FloatArray and r_hints["stamp_ns"] == wsnav.IntArray
    assert typing.get_args(typing.get_args(wsnav.FloatArray)[1])[0] is np.float64
    assert typing.get_args(typing.get_args(wsnav.IntArray)[1])[0] is np.int64
    d_hints = typing.get_type_hints(wsnav.Drive)
    assert d_hints["wheel_stamp_ns"] == wsnav.IntArray and d_hints["wheel_left"] == wsnav.FloatArray


def _callables():
    for mod in (wsnav, wsnav.plot, wsnav.export, wsnav.config, wsnav.geodesy):
        for name in getattr(mod, "__all__", dir(mod)):
            obj = getattr(mod, name)
            yield f"{mod.__name__}.{name}", obj
            if inspect.isclass(obj):
                for m in dir(obj):
                    if not m.startswith("_") or m in ("__init__", "__new__"):
                        yield f"{mod.__name__}.{name}.{m}", getattr(obj, m)


def test_help_shows_no_ellipsis_defaults() -> None:
    checked = 0
    for name, obj in _callables():
        if not callable(obj):
            continue
        try:
            sig = inspect.signature(obj)
        except (TypeError, ValueError):
            continue
        checked += 1
        for p in sig.parameters.values():
            assert p.default is not Ellipsis, f"{name}({p.name}=...)"
    assert checked > 40
