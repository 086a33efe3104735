"""Shared fixtures: small simulated drives, built once per session, and the built CLI."""

from __future__ import annotations

import os
import pathlib
import subprocess

import pytest

import wsnav

ROOT = pathlib.Path(__file__).resolve().parent.parent
DATA = pathlib.Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def garage60() -> wsnav.Drive:
    """The drive of the cross-face test: garage, seed 3, 60 s."""
    return wsnav.simulate("garage", seed=3, duration_s=60)


@pytest.fixture(scope="session")
def short_drive() -> wsnav.Drive:
    return wsnav.simulate("garage", seed=1, duration_s=20)


def _cli() -> pathlib.Path:
    """The release wsnav-cli: $WSNAV_CLI (a CLI built elsewhere), else in the cargo target dir."""
    if os.environ.get("WSNAV_CLI"):
        return pathlib.Path(os.environ["WSNAV_CLI"])
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return (target if target.is_absolute() else ROOT / target) / "release" / "wsnav-cli"


def _cli_has_run(cli: pathlib.Path) -> bool:
    """Whether `cli` is built and is a CLI with `run --csv`."""
    if not cli.exists():
        return False
    probe = subprocess.run([str(cli), "run", "--help"], capture_output=True, text=True, timeout=60)
    return probe.returncode == 0 and "--csv" in probe.stdout + probe.stderr


@pytest.fixture(scope="module")
def cli() -> pathlib.Path:
    """The built CLI; the test is skipped where it is not built."""
    cli = _cli()
    if not _cli_has_run(cli):
        pytest.skip(f"{cli} is not built (cargo build --release -p wsnav-cli)")
    return cli
