"""Edges where an answer used to be silently wrong or a call crashed (issue 28, items 9-12):
pickling for Dask and multiprocessing, the error class across processes, a sweep's failures
handled one way on every path, a lifted design too large for the machine, Ctrl-C in a run."""

import json
import pickle
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import ilc
import ilc.sweep

G = ilc.TransferOperator([0.0, 0.06, 0.04], [1.0, -1.3, 0.4])
TS = 0.004


def roundtrip(obj):
    return pickle.loads(pickle.dumps(obj))


def reference(n=200):
    t = np.arange(n) * TS
    return {"x": 0.01 * (1 - np.cos(4 * np.pi * t))}


class Cartesian:
    """Joints = tool position (module level: it pickles)."""

    def inverse(self, p):
        return np.asarray(p)

    def forward(self, q):
        return np.asarray(q)


def test_every_public_class_pickles_to_an_equal_object():
    g2 = roundtrip(G)
    assert (g2.b.tobytes(), g2.a.tobytes(), g2.shift) == (G.b.tobytes(), G.a.tobytes(), G.shift)
    x = np.random.default_rng(1).standard_normal(100)
    assert np.array_equal(g2.apply(x), G.apply(x))
    inv = G.stable_inverse()
    assert np.array_equal(roundtrip(inv).apply(x), inv.apply(x))

    u, e = {"x": 0.1 * x}, {"x": x}
    for law in (
        ilc.Law.p_type(0.7, 250.0, delta=3, q_cutoff_hz=30.0),
        ilc.Law.model_inverse([G], 0.9, 250.0, q_cutoff_hz=30.0),
        ilc.Law.gradient([G], 0.5, 250.0),
        ilc.Law.norm_optimal([G], 100, error=1.0, input=1e-6, change=1e-3),
        ilc.Law.riccati([G], 100, error=1.0, input=1e-6, change=1e-3),
    ):
        copy = roundtrip(law)
        assert copy.name == law.name
        assert np.array_equal(copy.update(u, e, TS)["x"], law.update(u, e, TS)["x"])

    n = 300
    rng = np.random.default_rng(2)
    measured = {"xc": np.cumsum(rng.standard_normal(n)) * 1e-4, "ax": rng.standard_normal(n)}
    for est in (
        ilc.Estimator.complementary([("x", "xc", "ax")], 5.0, 250.0),
        ilc.Estimator.tool_kalman([("x", "xc", "ax")], modes=[(20.0, 0.05, 1.0)], smooth=False),
        ilc.Estimator.measured([("x", "xc")]),
    ):
        copy = roundtrip(est)
        assert copy.name == est.name
        assert np.array_equal(copy.estimate(measured, TS)["x"], est.estimate(measured, TS)["x"])
    joints = {"q1": measured["xc"], "q2": 0 * measured["xc"], "q3": 0 * measured["xc"], "ax": measured["ax"]}
    ekf = ilc.Estimator.ekf(Cartesian(), [("q1", 1.0), ("q2", 1.0), ("q3", 1.0)], ["ax", None, None])
    assert np.array_equal(roundtrip(ekf).estimate(joints, TS)["x"], ekf.estimate(joints, TS)["x"])

    plant = ilc.LtiPlant([G], ["x"], TS, noise_std=1e-4, seed=5)
    law = ilc.Law.model_inverse([G], 0.9, 250.0, q_cutoff_hz=30.0)
    a = ilc.run_engine(plant, reference(), law, iterations=3)
    b = ilc.run_engine(roundtrip(plant), reference(), roundtrip(law), iterations=3)
    assert a["records"] == b["records"]


class Keeps:
    """A Python plant that keeps the commands it was given."""

    def __init__(self):
        self.seen = []

    def describe(self):
        return {"name": "keeps", "sample_time_s": TS, "measured": [("x", "m")], "truth": []}

    def run_trial(self, command):
        self.seen.append(pickle.dumps(command))
        return {"measured": {"x": G.apply(command.play()["x"])}}


def test_a_trial_command_pickles_with_every_sample():
    plant = Keeps()
    law = ilc.Law.model_inverse([G], 0.9, 250.0, q_cutoff_hz=30.0)
    ilc.run_engine(plant, reference(), law, iterations=1)
    cmd = pickle.loads(plant.seen[1])
    assert cmd.iteration == 1 and cmd.injection == "tool_reference" and cmd.sample_time_s == TS
    assert np.array_equal(cmd.reference["x"], reference()["x"])
    assert np.abs(cmd.input["x"]).max() > 0


def test_the_error_class_keeps_its_identity_across_processes():
    assert ilc.IlcError.__module__ == "ilc"
    with pytest.raises(ilc.IlcError) as info:
        ilc.TransferOperator([1.0], [0.0])
    again = roundtrip(info.value)
    assert type(again) is ilc.IlcError and str(again) == str(info.value)


def test_an_error_raised_on_a_dask_worker_process_is_an_ilc_error_on_the_client():
    distributed = pytest.importorskip("distributed")
    g = ilc.TransferOperator([0.03], [1.0, -0.97], -5)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            # A Rust object goes to the worker and back.
            back = client.submit(lambda op: op, g).result()
            assert np.array_equal(back.b, g.b) and back.shift == -5
            law = ilc.Law.model_inverse([g], 0.9, 250.0, q_cutoff_hz=10.0)
            name = client.submit(lambda law: law.name, law).result()
            assert name == law.name
            with pytest.raises(ilc.IlcError) as info:
                client.submit(lambda: ilc.TransferOperator([1.0], [0.0])).result()
    assert isinstance(info.value, ilc.IlcError) and isinstance(info.value, ValueError)


FAILING_SWEEP_CASE = """\
robot = "gantry-tau"
case = "case2"
estimator = "complementary"
seed = 1
iterations = 1
threshold = 0.95

[law]
kind = "model-inverse"
gamma = 0.9
"""


def test_a_failed_run_stops_no_sweep_on_any_path(tmp_path):
    # γ = 1.99 leaves |1 − γ| = 0.99 > 0.95 at low frequency: no Q passes eq. 8 and that run
    # is refused; the other runs.
    exp = tmp_path / "p.toml"
    exp.write_text(FAILING_SWEEP_CASE)
    errors = {}
    for name, executor in (("serial", None), ("threads", "pool")):
        file = tmp_path / f"{name}.toml"
        file.write_text(
            f'experiment = "{exp}"\noutput = "{tmp_path / name}"\n\n[grid]\n"law.gamma" = [1.99, 0.9]\n'
        )
        if executor is None:
            with pytest.raises(ilc.sweep.SweepError) as info:
                ilc.sweep.run(file)
        else:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(2) as pool, pytest.raises(ilc.sweep.SweepError) as info:
                ilc.sweep.run(file, pool)
        err = info.value
        assert len(err.failures) == 1 and "1 of 2 runs failed" in str(err), str(err)
        assert isinstance(err.__cause__, ilc.IlcError)
        statuses = [row["status"] for row in err.rows]
        assert statuses.count("completed") == 1, err.rows
        errors[name] = (str(err).replace(str(tmp_path / name), ""), statuses)
    assert errors["serial"] == errors["threads"]


def test_a_lifted_design_too_large_for_the_machine_raises_not_panics():
    with pytest.raises(ilc.IlcError, match="GiB.*Riccati"):
        ilc.Law.norm_optimal([G], 200_000)
    ilc.Law.riccati([G], 200_000)  # the O(N) form takes it


CTRL_C = textwrap.dedent(
    """
    import sys, time, numpy as np, ilc
    g = ilc.TransferOperator([0.0, 0.06, 0.04], [1.0, -1.3, 0.4])
    n = 100_000
    t = np.arange(n) * 0.004
    ref = {"x": 0.01 * (1 - np.cos(2 * np.pi * t / (n * 0.004)))}
    plant = ilc.LtiPlant([g], ["x"], 0.004)
    law = ilc.Law.riccati([g], n, error=1.0, input=1e-6, change=1e-3)
    print("start", flush=True)
    t0 = time.monotonic()
    try:
        ilc.run_engine(plant, ref, law, iterations=400, checkpoint=sys.argv[1])
    except KeyboardInterrupt:
        print("interrupted after %.2f s" % (time.monotonic() - t0), flush=True)
        sys.exit(3)
    print("finished", flush=True)
    """
)


def test_ctrl_c_stops_a_run_on_a_rust_plant_and_keeps_the_checkpoint(tmp_path):
    ckpt = tmp_path / "checkpoint.json"
    p = subprocess.Popen(
        [sys.executable, "-c", CTRL_C, str(ckpt)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert p.stdout.readline().strip() == "start"
    # Wait until a few iterations are in the checkpoint, then Ctrl-C.
    deadline = time.monotonic() + 120
    while not ckpt.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert ckpt.exists(), p.stderr.read() if p.poll() is not None else "no checkpoint"
    sent = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    waited = time.monotonic() - sent
    assert p.returncode == 3, (out, err)
    assert "interrupted" in out
    # Between trials: at most one trial of N = 1e5 (well under a second) after the signal.
    assert waited < 10, waited
    c = json.loads(ckpt.read_text())
    assert c["next_k"] >= 1 and c["stop"] is None
    # The run resumes from it: one more trial and it has completed the iterations asked now.
    resume = CTRL_C.replace("iterations=400", "iterations=%d, resume=True" % c["next_k"])
    done = subprocess.run([sys.executable, "-c", resume, str(ckpt)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "finished" in done.stdout, done.stderr
    assert len(json.loads(ckpt.read_text())["records"]) == c["next_k"] + 1
