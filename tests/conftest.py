"""Shared fixtures: small simulated drives, built once per session."""

from __future__ import annotations

import pathlib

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
