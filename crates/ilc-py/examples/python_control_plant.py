"""A Python plant in the Rust engine: python-control's model of a motor position loop.

The plant is a DC motor (inertia, viscous friction) under a PD controller with a first-order
current loop, simulated by ``control.forced_response`` — any Python simulator or driver with
``describe()`` and ``run_trial(command)`` plugs in the same way. The framework identifies it
from a PRBS trial (output-error fit), checks the design with eq. 8 on the identified model,
and learns with model-inverse ILC; the engine, its limits and its checkpoint are the Rust
ones. Writes ``python_control_plant.png``.

    python crates/ilc-py/examples/python_control_plant.py [--out out/py_control]
"""

import argparse
from pathlib import Path

import control
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ilc  # noqa: E402

FS = 500.0  # Hz
TS = 1.0 / FS


class MotorLoop:
    """θ/θ_ref of a PD-controlled motor, J = 2e-4 kg m², b = 1e-3 N m s, current loop 200 Hz,
    plus a sensor with white noise of 1e-5 rad (seeded per trial)."""

    def __init__(self, seed: int = 1):
        s = control.tf("s")
        J, b = 2e-4, 1e-3
        kp, kd = 0.8, 0.012
        current = 1 / (1 + s / (2 * np.pi * 200.0))
        motor = 1 / (J * s**2 + b * s)
        # The reference is a sampled signal held between samples, as a digital controller
        # plays it: the zero-order-hold equivalent of the continuous loop.
        self.loop = control.sample_system(control.feedback((kp + kd * s) * current * motor, 1), TS, "zoh")
        self.seed = seed

    def describe(self):
        return {
            "name": "python-control motor loop",
            "sample_time_s": TS,
            "measured": [("theta", "rad")],
            "truth": [("theta", "rad")],
        }

    def play(self, drive: np.ndarray, iteration: int) -> np.ndarray:
        y = control.forced_response(self.loop, np.arange(len(drive)) * TS, drive).outputs
        rng = np.random.default_rng([self.seed, iteration])
        return y, y + 1e-5 * rng.standard_normal(len(y))

    def run_trial(self, command: ilc.TrialCommand):
        truth, measured = self.play(command.play()["theta"], command.iteration)
        return {"measured": {"theta": measured}, "truth": {"theta": truth}}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/py_control")
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plant = MotorLoop()

    # 1. Identify the loop from a PRBS trial: output-error, 3 poles, 3 zeros, 1 sample delay.
    u = ilc.prbs(10, 4, 0.05, seed=3)
    _, y = plant.play(u, iteration=10_000)  # a trial of its own, apart from the ILC ones
    fit = ilc.output_error(u, y, na=3, nb=3, nk=1)
    model = fit["model"]
    print(f"identified: fit {fit['fit_percent']:.2f} %, {model}")

    # 2. The law and its check on the model (eq. 8, and the lifted 2-norm over one trial).
    n = int(2.0 * FS)
    t = np.arange(n) * TS
    reference = {"theta": 1.0 * (1 - np.cos(2 * np.pi * t / 2.0)) / 2}  # one smooth rad excursion
    # Q at 20 Hz: on this 1000-sample trial ρ(Q(I − L T)) = 0.79. At 40 Hz eq. 8 still reads 0.1
    # but the lifted ρ is 1.0009 (Q's zero-phase edges): a slow divergence eq. 8 cannot see.
    law = ilc.Law.model_inverse([model], gamma=0.9, fs_hz=FS, q_cutoff_hz=20.0)
    freqs = np.linspace(0.1, FS / 2, 1000)
    crit = law.criterion(model, freqs, FS)
    check = law.lifted_check(model, n)
    print(f"eq. 8: max |Q(1 − L T)| = {crit['max']:.3f} at {crit['max_freq_hz']:.1f} Hz; "
          f"lifted ‖Q(I − L T)‖₂ = {check['norm']:.3f}, ρ = {check['radius']:.3f} over {n} samples")
    if check["norm"] >= 1.0 > check["radius"]:
        print("  (ρ < 1: convergent; the norm ≥ 1 from Q's zero-phase edges: not monotone in the 2-norm)")

    # 3. Learn on the Python plant, checkpointed (rerun with the same --out to resume).
    checkpoint = out / "checkpoint.json"
    result = ilc.run_engine(plant, reference, law, iterations=8, checkpoint=str(checkpoint),
                            resume=checkpoint.exists(), max_abs=0.5)
    err = [r["control_error_percent"]["theta"] for r in result["records"]]
    print("RMS error, % of the reference's RMS:", " ".join(f"{e:.3g}" for e in err))

    fig, ax = plt.subplots(1, 3, figsize=(14, 3.8))
    ax[0].semilogx(freqs, crit["magnitude"], label="|Q(1 − L T)| (eq. 8)")
    ax[0].semilogx(freqs, crit["q_magnitude"], "--", label="|Q|")
    ax[0].axhline(1.0, color="k", lw=0.8)
    ax[0].set(xlabel="frequency, Hz", title="Convergence criterion on the identified model")
    ax[0].legend(fontsize=8)
    ax[1].semilogy([r["k"] for r in result["records"]], err, "o-")
    ax[1].set(xlabel="iteration k", ylabel="RMS error, %", title="Error reduction")
    ax[1].grid(True, which="both", alpha=0.3)
    for s in result["signals"][:: max(1, len(result["signals"]) // 3)]:
        ax[2].plot(t, 1e3 * (s["truth"]["theta"] - reference["theta"]), lw=0.8, label=f"k = {s['k']}")
    ax[2].set(xlabel="time, s", ylabel="θ − θ_ref, mrad", title="Tracking error")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "python_control_plant.png", dpi=120)
    print(f"figure: {out / 'python_control_plant.png'}")


if __name__ == "__main__":
    main()
