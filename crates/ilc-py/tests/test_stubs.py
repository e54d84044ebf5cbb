"""The type stubs say what the module has: mypy's stubtest compares _native.pyi with the
compiled module (names, parameters, defaults), and the package type-checks strictly."""

import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "ilc"


def mypy(*args):
    pytest.importorskip("mypy")
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, cwd="/")


def test_the_stubs_match_the_compiled_module():
    r = mypy("mypy.stubtest", "ilc._native")
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_package_type_checks_strictly():
    r = mypy("mypy", "--strict", str(PACKAGE))
    assert r.returncode == 0, r.stdout + r.stderr
