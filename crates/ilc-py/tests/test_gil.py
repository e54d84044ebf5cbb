"""The GIL is released while Rust computes: another Python thread keeps running meanwhile."""

import threading
import time

import numpy as np

import ilc


def longest_stall(call):
    """(longest pause of this thread's loop, duration of `call`) while `call` runs in another
    thread, s. A call that holds the GIL stalls the loop for about its whole duration."""
    done = threading.Event()
    span = []

    def worker():
        t = time.perf_counter()
        call()
        span.append(time.perf_counter() - t)
        done.set()

    th = threading.Thread(target=worker)
    last, stall = time.perf_counter(), 0.0
    th.start()
    while not done.is_set():
        now = time.perf_counter()
        stall, last = max(stall, now - last), now
    th.join()
    return stall, span[0]


def test_a_call_that_holds_the_gil_is_seen_as_one():
    items = list(np.random.default_rng(0).standard_normal(1_000_000))
    stall, took = longest_stall(lambda: sorted(items))  # list.sort keeps the GIL throughout
    assert took > 0.02 and stall > 0.5 * took, (stall, took)


def test_filtering_the_smoother_and_the_engine_release_the_gil():
    n = 100_000
    b, a = ilc.butter(2, 10.0, fs=250.0)
    x = np.random.default_rng(0).standard_normal(3_000_000)
    for call in (lambda: ilc.filtfilt(b, a, x), lambda: ilc.lfilter(b, a, x)):
        stall, took = longest_stall(call)
        assert took > 0.02 and stall < 0.5 * took, (stall, took)
    F, H = np.array([[1.0, 0.004], [0.0, 1.0]]), np.array([[1.0, 0.0]])
    y = np.sin(np.arange(4 * n) * 1e-3)[:, None]  # long enough to take > 20 ms in a release build
    stall, took = longest_stall(lambda: ilc.rts_smoother(F, H, np.eye(2) * 1e-6, [1e-4], [0.0, 0.0], np.eye(2), y))
    assert took > 0.02 and stall < 0.5 * took, (stall, took)

    g = ilc.TransferOperator([0.0, 0.06, 0.04], [1.0, -1.3, 0.4])
    plant = ilc.LtiPlant([g], ["x"], 0.004)
    ref = {"x": np.sin(np.arange(n) * 1e-3)}
    law = ilc.Law.p_type(0.5, 250.0, delta=1)
    stall, took = longest_stall(lambda: ilc.run_engine(plant, ref, law, iterations=3))
    assert took > 0.02 and stall < 0.5 * took, (stall, took)


def test_an_object_in_use_by_another_thread_raises_instead_of_deadlocking():
    # Thread A runs the engine on a Rust plant (locked for the run, GIL released while Rust
    # computes); its Python law parks inside update() until this thread has touched the plant.
    # Waiting for the lock with the GIL held would deadlock: A needs the GIL to leave update().
    n = 2_000
    g = ilc.TransferOperator([0.0, 0.06, 0.04], [1.0, -1.3, 0.4])
    plant = ilc.LtiPlant([g], ["x"], 0.004)
    ref = {"x": np.sin(np.arange(n) * 1e-2)}
    in_update, release = threading.Event(), threading.Event()
    result = {}

    class ParkedLaw:
        name = "parked"

        def update(self, u, e):
            in_update.set()
            release.wait(30)
            return {c: u[c] + 0.5 * e[c] for c in u}

    def run():
        result["report"] = ilc.run_engine(plant, ref, ParkedLaw(), iterations=2)

    th = threading.Thread(target=run)
    th.start()
    try:
        assert in_update.wait(30)
        try:
            plant.describe()
        except RuntimeError as e:
            assert "LtiPlant is in use by another call" in str(e)
        else:
            raise AssertionError("the plant was used while the engine held it")
    finally:
        release.set()
        th.join(60)
    assert not th.is_alive()
    assert len(result["report"]["records"]) == 3
    assert plant.describe()["sample_time_s"] == 0.004  # free again once the run is over


def test_a_law_used_again_inside_its_own_run_raises():
    # The same Rust law as the engine's law and, inside a Python estimator, called again: one
    # thread, so a blocking lock would never return.
    g = ilc.TransferOperator([0.0, 0.06, 0.04], [1.0, -1.3, 0.4])
    plant = ilc.LtiPlant([g], ["x"], 0.004)
    ref = {"x": np.sin(np.arange(500) * 1e-2)}
    law = ilc.Law.p_type(0.5, 250.0, delta=1)

    class Nosy:
        name = "nosy"

        def estimate(self, command, measured):
            law.update(dict(measured), dict(measured), 0.004)
            return dict(measured)

    try:
        ilc.run_engine(plant, ref, law, estimator=Nosy(), iterations=1)
    except RuntimeError as e:
        assert "Law is in use by another call" in str(e)
    else:
        raise AssertionError("the law ran inside its own run")
