"""The examples run as a user runs them (on shortened inputs where they take long) and write
what they say they write."""

import subprocess
import sys
from pathlib import Path

import pytest

from test_workbench import SHORT_CASE2

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run(script, *args, cwd):
    r = subprocess.run([sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, cwd=cwd)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def test_case2_with_matplotlib(tmp_path):
    pytest.importorskip("matplotlib")
    exp = tmp_path / "case2_short.toml"
    exp.write_text(SHORT_CASE2)
    out = run("case2_gantry_tau.py", "--experiment", str(exp), "--out", str(tmp_path / "run"), cwd=tmp_path)
    assert "stop: completed" in out
    for png in ("py_error_and_path.png", "py_error_time.png"):
        assert (tmp_path / "run" / png).stat().st_size > 10_000


def test_python_control_plant(tmp_path):
    pytest.importorskip("control")
    pytest.importorskip("matplotlib")
    out = run("python_control_plant.py", "--out", str(tmp_path / "ctl"), cwd=tmp_path)
    assert "identified: fit 99." in out
    errors = [float(v) for v in out.split("RMS error, % of the reference's RMS:")[1].split("\n")[0].split()]
    assert errors[0] == 100.0 and errors[-1] < 1.0
    assert (tmp_path / "ctl" / "python_control_plant.png").exists()
    # Run again: resumed from the checkpoint, the same numbers.
    again = run("python_control_plant.py", "--out", str(tmp_path / "ctl"), cwd=tmp_path)
    assert again.split("RMS error")[1] == out.split("RMS error")[1]


def test_dask_sweep(tmp_path):
    pytest.importorskip("distributed")
    (tmp_path / "short.toml").write_text(SHORT_CASE2)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'experiment = "short.toml"\noutput = "{tmp_path / "out"}"\n\n[grid]\nseed = [1, 2]\n')
    out = run("dask_sweep.py", "--sweep", str(sweep), "--workers", "2", cwd=tmp_path)
    assert "2 runs in" in out and (tmp_path / "out" / "summary.csv").exists()
