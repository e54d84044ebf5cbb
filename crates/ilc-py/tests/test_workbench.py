"""Experiments and sweeps from Python: the same run folders as `ilc run`, reports as Python
objects, sweeps on a Dask cluster equal to the serial run bit for bit."""

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import ilc
import ilc.sweep
from conftest import EXPERIMENTS

SHORT_CASE2 = """\
robot = "gantry-tau"
case = "case2"
estimator = "complementary"
seed = 1
iterations = 2
threshold = 0.95

[law]
kind = "model-inverse"
gamma = 0.9
"""


@pytest.fixture
def experiment(tmp_path):
    path = tmp_path / "case2_short.toml"
    path.write_text(SHORT_CASE2)
    return path


def test_registered_robots():
    names = [name for name, _ in ilc.robots()]
    assert "gantry-tau" in names and "flexible-link" in names


def test_run_an_experiment_and_read_its_folder(experiment, tmp_path):
    folder = ilc.run_experiment(str(experiment), out=str(tmp_path / "run"))
    run = ilc.Run(folder)
    assert run.report["robot"] == "gantry-tau" and run.report["case"] == "case2_short"
    assert [r["k"] for r in run.iterations] == [0, 1, 2]
    on_disk = json.loads((run.folder / "report.json").read_text())
    assert on_disk["iterations"] == run.report["iterations"]
    s = run.signals(2)
    n = run.report["samples"]
    assert s["t_s"].shape == (n,) and s["t_s"].dtype == np.float64
    assert set(s["zhat"]) == {"x", "y"} and s["zhat"]["x"].shape == (n,)
    # eps = r − ẑ, as eq. 6 with the estimate; the error falls over the iterations.
    assert np.allclose(s["eps"]["x"], s["r"]["x"] - s["zhat"]["x"], rtol=0, atol=1e-12)
    err = run.metric("tool_error_percent", "x")
    assert err[-1] < err[0]
    assert (run.folder / "report.html").exists()
    # The same seed again, into another folder: the same numbers, bit for bit.
    again = ilc.Run(ilc.run_experiment(str(experiment), out=str(tmp_path / "again")))
    assert again.report["iterations"] == run.report["iterations"]


SHORT_CASE2_SPEC = {
    "robot": "gantry-tau",
    "case": "case2",
    "estimator": "complementary",
    "seed": 1,
    "iterations": 2,
    "threshold": 0.95,
    "label": "case2_short",
    "law": {"kind": "model-inverse", "gamma": 0.9},
}


def test_an_experiment_dict_runs_as_its_file(experiment, tmp_path):
    from_file = ilc.Run(ilc.run_experiment(experiment, out=tmp_path / "file"))
    from_dict = ilc.Run(ilc.run_experiment(SHORT_CASE2_SPEC, out=str(tmp_path / "dict")))
    assert from_dict.report["iterations"] == from_file.report["iterations"]
    assert from_dict.report["case"] == from_file.report["case"] == "case2_short"
    for c in "xy":
        assert np.array_equal(from_dict.signals(2)["zhat"][c], from_file.signals(2)["zhat"][c])
    # Its text is on the run's page as a file's is, and the folder resumes like any other.
    page = (from_dict.folder / "report.html").read_text()
    assert "kind = &quot;model-inverse&quot;" in page and "gamma = 0.9" in page
    again = ilc.Run(ilc.run_experiment(SHORT_CASE2_SPEC, out=str(tmp_path / "dict"), resume=True))
    assert again.report["iterations"] == from_dict.report["iterations"]


def test_a_bad_experiment_dict_names_the_key(tmp_path):
    bad = {**SHORT_CASE2_SPEC, "law": {"kind": "model-inverse", "gama": 0.9}}
    with pytest.raises(ValueError) as info:
        ilc.run_experiment(bad, out=str(tmp_path / "run"))
    assert "spec: law.gama: unknown field" in str(info.value) and "line" not in str(info.value)
    with pytest.raises(ValueError, match="iterations"):
        ilc.run_experiment({**SHORT_CASE2_SPEC, "iterations": 0}, out=str(tmp_path / "run"))
    with pytest.raises(ValueError, match="leave the key out"):
        ilc.run_experiment({**SHORT_CASE2_SPEC, "label": None}, out=str(tmp_path / "run"))
    with pytest.raises(TypeError, match="spec"):
        ilc.run_experiment({**SHORT_CASE2_SPEC, "seed": object()}, out=str(tmp_path / "run"))
    with pytest.raises(TypeError, match="experiment dict"):
        ilc.run_experiment(42, out=str(tmp_path / "run"))
    assert not (tmp_path / "run" / "report.json").exists()


def test_the_paths_of_an_experiment_dict_are_read_from_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = {**SHORT_CASE2_SPEC, "path": "paths/mine.csv"}
    with pytest.raises(ValueError, match="No such file") as info:
        ilc.run_experiment(spec, out="run")
    assert "spec: path: ./paths/mine.csv" in str(info.value)
    # There it is found (and read: this one is no path).
    (tmp_path / "paths").mkdir()
    (tmp_path / "paths" / "mine.csv").write_text("not a path\n")
    with pytest.raises(ValueError) as info:
        ilc.run_experiment(spec, out="run")
    assert "mine.csv" in str(info.value) and "No such file" not in str(info.value)


def test_a_typo_in_the_experiment_names_the_file_and_the_field(tmp_path):
    bad = tmp_path / "typo.toml"
    bad.write_text(SHORT_CASE2.replace("gamma", "gama"))
    with pytest.raises(ilc.IlcError) as info:
        ilc.run_experiment(str(bad), out=str(tmp_path / "run"))
    assert "typo.toml" in str(info.value) and "gama" in str(info.value)
    assert isinstance(info.value, ValueError)
    assert not (tmp_path / "run" / "report.json").exists()
    with pytest.raises(ilc.IlcError, match="report.json"):
        ilc.Run(tmp_path / "nowhere")


def write_sweep(tmp_path, experiment, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'experiment = "{experiment}"\noutput = "{tmp_path / name}"\n\n[grid]\nseed = [1, 2]\n'
        'estimator = ["complementary", "rts"]\n'
    )
    return path


def summary_files(file):
    out = ilc.Path(ilc.sweep._native.sweep_output(str(file)))
    return (out / "summary.csv").read_bytes(), json.loads((out / "summary.json").read_text())


def test_a_sweep_on_a_dask_cluster_equals_the_serial_run_bit_for_bit(tmp_path, experiment):
    distributed = pytest.importorskip("distributed")
    serial = ilc.sweep.run(write_sweep(tmp_path, experiment, "serial"))
    assert len(serial) == 4 and all(row["status"] == "completed" for row in serial), serial
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            dask_file = write_sweep(tmp_path, experiment, "dask")
            on_dask = ilc.sweep.run(dask_file, client.get_executor())
    assert on_dask == serial
    csv_serial, json_serial = summary_files(tmp_path / "serial.toml")
    csv_dask, json_dask = summary_files(dask_file)
    assert csv_serial == csv_dask and json_serial == json_dask


def test_a_sweep_resumes_per_run_and_runs_in_any_order(tmp_path, experiment):
    file = write_sweep(tmp_path, experiment, "threads")
    runs = ilc.sweep.prepare(file)
    assert [r.values for r in runs][:2] == [{"seed": "1", "estimator": "complementary"}, {"seed": "1", "estimator": "rts"}]
    # Half of the runs, in reverse order, on threads; then the whole sweep resumes the rest.
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(ilc.sweep.run_one, [r.experiment for r in runs[::-2]], [r.folder for r in runs[::-2]]))
    # A finished run is only re-reported: its iterations are not run again.
    signals = lambda f: sorted(p.stat().st_mtime_ns for p in ilc.Path(f, "signals").iterdir())
    done = {r.folder: signals(r.folder) for r in runs[::-2]}
    rows = ilc.sweep.run(file)
    assert all(signals(f) == t for f, t in done.items())
    assert [row["run"] for row in rows] == [r.name for r in runs]
    serial = ilc.sweep.run(write_sweep(tmp_path, experiment, "serial2"))
    assert rows == serial


def test_a_bad_grid_key_is_named(tmp_path, experiment):
    path = tmp_path / "bad.toml"
    path.write_text(f'experiment = "{experiment}"\noutput = "{tmp_path / "bad"}"\n\n[grid]\nsede = [1, 2]\n')
    with pytest.raises(ilc.IlcError, match="sede"):
        ilc.sweep.prepare(path)


def test_an_exception_of_an_external_plant_comes_out_of_run_experiment_as_itself(experiment, tmp_path):
    class Rig:
        """A driver that loses its connection on the first trial it is given."""

        def describe(self):
            return {"name": "rig", "sample_time_s": 0.004, "measured": ["theta_m1"]}

        def run_trial(self, command):
            raise ConnectionError("the controller went away")

    with pytest.raises(ConnectionError, match="the controller went away"):
        ilc.run_experiment(str(experiment), out=str(tmp_path / "rig"), plant=Rig())
    assert not (tmp_path / "rig" / "report.json").exists()
