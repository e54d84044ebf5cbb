"""Shared paths: the repository's reference vectors and experiment files."""

import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]
TESTDATA = REPO / "testdata"
EXPERIMENTS = REPO / "robots" / "gantry-tau" / "experiments"


@pytest.fixture(scope="session")
def testdata():
    """Reads one reference file of testdata/ (computed with SciPy / pykalman)."""
    return lambda name: json.loads((TESTDATA / name).read_text())
