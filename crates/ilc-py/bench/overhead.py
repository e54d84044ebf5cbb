"""Per-call cost of the Python bindings against the Rust benches and the Python peers.

The same two workloads as the criterion benches `filtfilt_order2_1500x1` (benches/dsp.rs)
and `rts_3state_2meas_1500` (benches/estimators.rs), called from Python: the binding's
overhead is the Python median minus the Rust median (argument checks, the NumPy views, the
output arrays; for filtfilt also building the filter from (b, a) on every call, which the Rust
bench does once). SciPy's `filtfilt` and filterpy's Kalman filter + RTS smoother run the same
workloads side by side. `rts_smoother` on one sample is the binding's fixed cost on its own.

Each workload runs twice, Rust bench and Python alike: under glibc's default malloc, and with
its heap trimming and mmap threshold raised (GLIBC_TUNABLES). By default, freeing the ~0.3 MB
a smoother call allocates can hand the heap's top back to the system, and the next call faults
those pages in again: whether that happens depends on where the process's heap ends, not on
the code (the same Rust bench binary measures 0.32 or 0.43 ms depending on how it is
launched). The second setting takes that out of both sides, so the difference is the binding.

    python crates/ilc-py/bench/overhead.py            # runs the criterion benches first
    python crates/ilc-py/bench/overhead.py --no-cargo # reuses target/criterion/ results

Medians of many calls; the machines are shared, so compare numbers from one run.
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.signal as ss

import ilc

REPO = Path(__file__).resolve().parents[3]
CRITERION = REPO / "target" / "criterion"


def median_us(f, calls: int) -> float:
    f()
    ts = []
    for _ in range(calls):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return 1e6 * float(np.median(ts))


def rust_us(bench: str, name: str, run_cargo: bool, env: dict) -> float:
    if run_cargo:
        subprocess.run(
            ["cargo", "bench", "--bench", bench, "--", "--exact", name, "--warm-up-time", "1", "--measurement-time", "3"],
            cwd=REPO,
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    path = CRITERION / name / "new" / "estimates.json"
    if not path.exists():
        return float("nan")
    return json.loads(path.read_text())["median"]["point_estimate"] / 1e3


def rts_model():
    """The Rust bench's model (white-jerk, 3 states, 2 measurements) and its 1500 samples."""
    dt, q = 0.004, 50.0
    F = np.array([[1, dt, dt * dt / 2], [0, 1, dt], [0, 0, 1]])
    H = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    Q = q * np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    R = np.array([4e-8, 0.0049])
    i = np.arange(1500)
    t = i * dt
    y = np.stack([0.005 * np.sin(3 * t), -0.045 * np.sin(3 * t) + 0.07 * ((i * 7919 % 1000) / 500.0 - 1)], axis=1)
    return F, H, Q, R, np.zeros(3), np.diag([1e-6, 1e-4, 1e-2]), y


# glibc's malloc with no heap trimming and no per-allocation mmap below 256 MiB.
NO_TRIM = "glibc.malloc.trim_threshold=268435456:glibc.malloc.mmap_threshold=268435456"
SETTINGS = {"default malloc": None, "malloc without trimming": NO_TRIM}


def python_medians() -> dict:
    """The Python side of every workload, in this process (its allocator as launched)."""
    n = 1500
    i = np.arange(n)
    x = np.sin(i * 0.01) + 0.1 * np.cos(i * 0.7)
    b, a = ilc.butter(2, 10.0, fs=250.0)
    x6 = np.stack([np.sin(i * 0.01 + k) + 0.1 * np.cos(i * 0.7) for k in range(6)], axis=1)
    long = np.sin(np.arange(100_000) * 0.01) + 0.1 * np.cos(np.arange(100_000) * 0.7)
    F, H, Q, R, x0, P0, y = rts_model()
    y1 = np.ascontiguousarray(y[:1])
    y6000 = np.ascontiguousarray(np.concatenate([y] * 4))
    out = {
        "filtfilt": median_us(lambda: ilc.filtfilt(b, a, x, padlen=6), 3000),
        "scipy": median_us(lambda: ss.filtfilt(b, a, x, padlen=6), 3000),
        "filtfilt_6": median_us(lambda: ilc.filtfilt(b, a, x6, axis=0, padlen=6), 3000),
        "scipy_6": median_us(lambda: ss.filtfilt(b, a, x6, axis=0, padlen=6), 3000),
        "filtfilt_100k": median_us(lambda: ilc.filtfilt(b, a, long, padlen=6), 300),
        "scipy_100k": median_us(lambda: ss.filtfilt(b, a, long, padlen=6), 300),
        "rts": median_us(lambda: ilc.rts_smoother(F, H, Q, R, x0, P0, y), 1000),
        "rts_1": median_us(lambda: ilc.rts_smoother(F, H, Q, R, x0, P0, y1), 3000),
        "rts_6000": median_us(lambda: ilc.rts_smoother(F, H, Q, R, x0, P0, y6000), 300),
    }
    try:
        import filterpy.kalman as fk

        def filterpy_rts():
            f = fk.KalmanFilter(dim_x=3, dim_z=2)
            f.F, f.H, f.Q, f.R = F, H, Q, np.diag(R)
            f.x, f.P = x0.copy(), P0.copy()
            mu, cov, _, _ = f.batch_filter(y)
            f.rts_smoother(mu, cov)

        out["filterpy"] = median_us(filterpy_rts, 10)
    except ImportError:
        pass
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-cargo", action="store_true", help="read earlier criterion results instead of running them")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--out", default=str(REPO / "out" / "bench_python_overhead.json"))
    args = p.parse_args()
    if args.child:
        print(json.dumps(python_medians()))
        return

    rows = {}
    print(f"{'allocator':<25}{'workload':<24}{'ilc (Python)':>14}{'ilc (Rust)':>12}{'overhead':>11}   peers")
    for setting, tunables in SETTINGS.items():
        env = dict(os.environ)
        env.pop("GLIBC_TUNABLES", None)
        if tunables:
            env["GLIBC_TUNABLES"] = tunables
        rust = {
            "filtfilt": rust_us("dsp", "filtfilt_order2_1500x1", not args.no_cargo, env),
            "filtfilt_6": rust_us("dsp", "filtfilt_order2_1500x6_interleaved", not args.no_cargo, env),
            "filtfilt_100k": rust_us("dsp", "filtfilt_order2_100000x1", not args.no_cargo, env),
            "rts": rust_us("estimators", "rts_3state_2meas_1500", not args.no_cargo, env),
        }
        # OpenBLAS's idle threads (SciPy's solves start them) spin on the second core for a
        # while after each call; one thread keeps the Python side from competing with them.
        child_env = {**env, "OPENBLAS_NUM_THREADS": "1"}
        child = subprocess.run(
            [sys.executable, __file__, "--child"], env=child_env, check=True, capture_output=True, text=True
        )
        py = json.loads(child.stdout)
        rows[setting] = {
            "GLIBC_TUNABLES": tunables,
            "filtfilt 1500": {
                "ilc (Python)": py["filtfilt"],
                "ilc (Rust bench)": rust["filtfilt"],
                "overhead": py["filtfilt"] - rust["filtfilt"],
                "scipy.signal.filtfilt": py["scipy"],
            },
            "filtfilt 6x1500 axis 0": {
                "ilc (Python)": py["filtfilt_6"],
                "ilc (Rust bench)": rust["filtfilt_6"],
                "overhead": py["filtfilt_6"] - rust["filtfilt_6"],
                "scipy.signal.filtfilt": py["scipy_6"],
            },
            "filtfilt 100000": {
                "ilc (Python)": py["filtfilt_100k"],
                "ilc (Rust bench)": rust["filtfilt_100k"],
                "overhead": py["filtfilt_100k"] - rust["filtfilt_100k"],
                "scipy.signal.filtfilt": py["scipy_100k"],
            },
            "KF + RTS 1500": {
                "ilc (Python)": py["rts"],
                "ilc (Rust bench)": rust["rts"],
                "overhead": py["rts"] - rust["rts"],
                **({"filterpy": py["filterpy"]} if "filterpy" in py else {}),
            },
            "rts_smoother, 1 sample (fixed cost)": py["rts_1"],
            "rts_smoother, 6000 samples": py["rts_6000"],
        }
        label = setting
        for name in ("filtfilt 1500", "filtfilt 6x1500 axis 0", "filtfilt 100000", "KF + RTS 1500"):
            r = rows[setting][name]
            peers = ", ".join(
                f"{k} {v:.1f} µs ({v / r['ilc (Python)']:.1f}×)"
                for k, v in r.items()
                if k not in ("ilc (Python)", "ilc (Rust bench)", "overhead")
            )
            print(
                f"{label:<25}{name:<24}{r['ilc (Python)']:>11.1f} µs{r['ilc (Rust bench)']:>9.1f} µs"
                f"{r['overhead']:>8.1f} µs   {peers}"
            )
            label = ""
        print(f"{'':<25}{'rts_smoother on 1 sample (the fixed cost):':<42}{py['rts_1']:>8.1f} µs")
        print(f"{'':<25}{'rts_smoother on 6000 samples:':<42}{py['rts_6000']:>8.1f} µs")
    if args.no_cargo:
        print("(--no-cargo: the Rust column is the last criterion run, not rerun under each allocator setting)")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(rows, indent=2) + "\n")
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
