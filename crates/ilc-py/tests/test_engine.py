"""A Python plant, estimator and law in the Rust engine: the same records as the Rust ones,
exceptions raised as themselves with the finished iterations resumable, bad plants refused."""

import json

import numpy as np
import pytest
import scipy.signal as ss

import ilc

FS = 250.0
TS = 1.0 / FS
N = 500
# A motor loop: one sample of delay, both zeros inside the unit circle, DC gain 1.
B, A = [0.0, 0.06, 0.04], [1.0, -1.3, 0.4]
T = np.arange(N) * TS
REFERENCE = {"x": 0.01 * (1 - np.cos(2 * np.pi * 2 * T)), "y": 0.005 * np.sin(2 * np.pi * 1 * T) ** 2}


def operators():
    return [ilc.TransferOperator(B, A), ilc.TransferOperator(B, A)]


def law():
    return ilc.Law.model_inverse(operators(), 0.9, FS, q_cutoff_hz=40.0)


class ScipyPlant:
    """The same plant as ilc.LtiPlant(operators(), ["x", "y"], TS) without noise, in Python."""

    def __init__(self, fail_at=None):
        self.fail_at = fail_at
        self.trials = []

    def describe(self):
        return {"name": "scipy-lti", "sample_time_s": TS, "measured": ["x", "y"], "truth": ["x", "y"]}

    def run_trial(self, command):
        self.trials.append(command.iteration)
        if command.iteration == self.fail_at:
            raise RuntimeError(f"the rig stopped at iteration {command.iteration}")
        drive = command.play()
        y = {c: ss.lfilter(B, A, drive[c]) for c in ("x", "y")}
        return {"measured": y, "truth": y}


def metrics(records):
    """Every number of the records as `{metric path: array over iterations}`."""
    out = {}

    def walk(path, v):
        if isinstance(v, dict):
            for key in sorted(v):
                walk(path + (key,), v[key])
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                walk(path + (i,), x)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out.setdefault(path, []).append(float(v))

    for r in records:
        walk((), r)
    return {k: np.array(v) for k, v in out.items()}


def numbers(records):
    """Every number of the records, flattened in a fixed order."""
    return np.concatenate(list(metrics(records).values()))


def assert_same_report(a, b, rel=1e-12):
    """Each metric equal to `rel` of its own scale over the iterations (an error that falls
    by 10⁴ over the run keeps the rounding of its first value)."""
    ma, mb = metrics(a), metrics(b)
    assert ma.keys() == mb.keys() and len(ma) > 5
    for key, va in ma.items():
        vb = mb[key]
        assert va.shape == vb.shape, key
        scale = max(np.max(np.abs(va)), 1e-300)
        assert np.max(np.abs(va - vb)) <= rel * scale, (key, va, vb)


def test_a_python_plant_drives_the_engine_to_the_rust_plants_report():
    rust = ilc.run_engine(ilc.LtiPlant(operators(), ["x", "y"], TS), REFERENCE, law(), iterations=6)
    python = ilc.run_engine(ScipyPlant(), REFERENCE, law(), iterations=6)
    assert rust["stop"] == python["stop"] == "completed"
    assert rust["best_k"] == python["best_k"]
    assert_same_report(rust["records"], python["records"])
    # The error falls as model-inverse ILC on an exact model promises.
    err = [r["control_error_percent"]["x"] for r in rust["records"]]
    assert err[-1] < 0.05 * err[0]


def test_a_python_plant_wrapping_the_rust_one_is_bit_identical_with_noise():
    class Delegate:
        def __init__(self):
            self.inner = ilc.LtiPlant(operators(), ["x", "y"], TS, noise_std=1e-5, seed=11)

        def describe(self):
            return self.inner.describe()

        def run_trial(self, command):
            return self.inner.run_trial(command)

    rust = ilc.run_engine(ilc.LtiPlant(operators(), ["x", "y"], TS, noise_std=1e-5, seed=11), REFERENCE, law(), iterations=5)
    python = ilc.run_engine(Delegate(), REFERENCE, law(), iterations=5)
    assert np.array_equal(numbers(rust["records"]), numbers(python["records"]))
    for k in range(6):
        for c in "xy":
            assert np.array_equal(rust["signals"][k]["measured"][c], python["signals"][k]["measured"][c])


def test_python_estimator_and_law_behind_the_same_traits():
    class PType:
        name = "python p-type"

        def update(self, u, e):
            return {c: u[c] + 0.5 * np.roll(e[c], -1) * (np.arange(N) < N - 1) for c in u}

    class Measured:
        name = "python measured"

        def estimate(self, command, measured):
            return dict(measured)

    plant = ilc.LtiPlant(operators(), ["x", "y"], TS)
    rust = ilc.run_engine(plant, REFERENCE, ilc.Law.p_type(0.5, FS, delta=1), iterations=5)
    python = ilc.run_engine(plant, REFERENCE, PType(), estimator=Measured(), iterations=5)
    assert_same_report(rust["records"], python["records"])


def test_an_exception_at_iteration_3_keeps_iterations_0_to_2_resumable(tmp_path):
    checkpoint = tmp_path / "checkpoint.json"
    failing = ScipyPlant(fail_at=3)
    with pytest.raises(RuntimeError, match="the rig stopped at iteration 3") as info:
        ilc.run_engine(failing, REFERENCE, law(), iterations=6, checkpoint=str(checkpoint))
    # The traceback reaches into the plant's own code.
    assert any(f.name == "run_trial" for f in __import__("traceback").extract_tb(info.value.__traceback__))
    assert failing.trials == [0, 1, 2, 3]
    saved = json.loads(checkpoint.read_text())
    assert [r["k"] for r in saved["records"]] == [0, 1, 2]

    healthy = ScipyPlant()
    resumed = ilc.run_engine(healthy, REFERENCE, law(), iterations=6, checkpoint=str(checkpoint), resume=True)
    assert healthy.trials == [3, 4, 5, 6]
    whole = ilc.run_engine(ScipyPlant(), REFERENCE, law(), iterations=6)
    assert np.array_equal(numbers(resumed["records"]), numbers(whole["records"]))


def test_a_python_estimator_or_law_that_raises_stops_the_run_with_its_exception():
    class Bad:
        def update(self, u, e):
            raise KeyError("no such gain")

    with pytest.raises(KeyError, match="no such gain"):
        ilc.run_engine(ScipyPlant(), REFERENCE, Bad(), iterations=3)

    class BadEstimator:
        def estimate(self, command, measured):
            return {"x": np.zeros(3)}

    with pytest.raises(ValueError, match="3"):
        ilc.run_engine(ScipyPlant(), REFERENCE, law(), estimator=BadEstimator(), iterations=3)


@pytest.mark.parametrize(
    "trial, message",
    [
        (lambda y: {"measured": {"x": y["x"], "z": y["y"]}}, r'channels \["x", "z"\], describe\(\) promised \["x", "y"\]'),
        (lambda y: {"measured": {"x": y["x"][:-1], "y": y["y"][:-1]}}, "499"),
        (lambda y: {"measured": {"x": y["x"], "y": np.where(T > 1.0, np.nan, y["y"])}}, "finite|NaN"),
        (lambda y: ({"x": y["x"]},), "tuple"),
        (lambda y: 42, "must return a dict"),
    ],
)
def test_a_plant_that_returns_the_wrong_thing_is_refused(trial, message):
    class Wrong(ScipyPlant):
        def run_trial(self, command):
            return trial(super().run_trial(command)["measured"])

    with pytest.raises((ValueError, TypeError), match=message):
        ilc.run_engine(Wrong(), REFERENCE, law(), iterations=2)


def test_a_plant_that_describes_itself_badly_is_refused():
    class NoTime(ScipyPlant):
        def describe(self):
            return {"measured": ["x", "y"], "sample_time_s": 0.0}

    with pytest.raises(ValueError, match="positive"):
        ilc.run_engine(NoTime(), REFERENCE, law())

    class NotAPlant:
        pass

    with pytest.raises(TypeError, match="describe"):
        ilc.run_engine(NotAPlant(), REFERENCE, law())

    with pytest.raises(TypeError, match="float64"):
        ilc.run_engine(ScipyPlant(), {"x": np.arange(N), "y": np.arange(N)}, law())
    with pytest.raises(ValueError, match="resume"):
        ilc.run_engine(ScipyPlant(), REFERENCE, law(), resume=True)


def test_divergence_is_a_stop_not_a_crash():
    wild = ilc.Law.p_type(-3.0, FS, delta=1)
    out = ilc.run_engine(ScipyPlant(), REFERENCE, wild, iterations=8)
    assert out["stop"] != "completed"
    assert out["best_k"] == 0


def test_keep_chooses_which_iterations_signals_come_back():
    def run(**kw):
        return ilc.run_engine(ilc.LtiPlant(operators(), ["x", "y"], TS), REFERENCE, law(), iterations=4, **kw)

    every = run()
    assert [s["k"] for s in every["signals"]] == [0, 1, 2, 3, 4]
    last = run(keep="last")
    assert [s["k"] for s in last["signals"]] == [4]
    assert np.array_equal(last["signals"][0]["error"]["x"], every["signals"][4]["error"]["x"])
    none = run(keep="none")
    assert none["signals"] == []
    # The records do not depend on what is kept.
    assert np.array_equal(numbers(none["records"]), numbers(every["records"]))
    with pytest.raises(ValueError, match="keep"):
        run(keep="some")


def test_the_signatures_show_their_real_defaults():
    import inspect

    for f in (ilc.run_engine, ilc.filtfilt, ilc.lfilter, ilc.butter, ilc.sosfiltfilt, ilc.Estimator.ekf):
        sig = inspect.signature(f)
        assert "Ellipsis" not in str(sig), (f.__name__, sig)
    assert inspect.signature(ilc.run_engine).parameters["divergence_factor"].default == 2.0
    assert inspect.signature(ilc.filtfilt).parameters["axis"].default == -1
