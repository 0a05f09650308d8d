"""Shared fixtures: the reference results file and helpers."""

import tomllib
from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def reference():
    """MODEL.md's reference results (an independent implementation, dt -> 0)."""
    with open(DATA / "reference_results.toml", "rb") as f:
        return tomllib.load(f)
