"""The paper's case 2 on the simulated Gantry-Tau, from Python, with Matplotlib figures.

ILC on the tool reference driven by the complementary-filter estimate of the tool position
(eq. 10): the same experiment file, run folder and report as ``ilc run``; then the figures an
ILC researcher looks at first, drawn from the run folder's arrays.

    python crates/ilc-py/examples/case2_gantry_tau.py [--out out/py_case2]
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402

import ilc  # noqa: E402

REPO = Path(__file__).resolve().parents[3]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--experiment", default=str(REPO / "robots/gantry-tau/experiments/case2.toml"))
    p.add_argument("--out", default="out/py_case2")
    p.add_argument("--seed", type=int, default=None)
    args = p.parse_args()

    # Resumes a run that was interrupted; a finished one is only re-reported.
    resume = (Path(args.out) / "checkpoint.json").exists()
    run = ilc.Run(ilc.run_experiment(args.experiment, out=args.out, seed=args.seed, resume=resume))
    rep = run.report
    print(f"{rep['case']} on {rep['robot']}: {rep['estimator']}; {rep['learning']}")
    print(f"stop: {rep['stop']}, best iteration {rep['best_k']}")

    k = np.array([r["k"] for r in run.iterations])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for c, color in (("x", "C0"), ("y", "C1")):
        ax[0].semilogy(k, run.metric("tool_error_percent", c), "o-", color=color, label=f"tool {c} (true)")
        ax[0].semilogy(
            k, run.metric("control_error_percent", c), "s--", color=color, mfc="none", label=f"estimate {c} (what ILC sees)"
        )
    ax[0].set(xlabel="iteration k", ylabel="RMS error, % of the reference's RMS", title="Error reduction")
    ax[0].grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=8)

    first, best = run.signals(0), run.signals(rep["best_k"])
    ax[1].plot(1e3 * first["r"]["x"], 1e3 * first["r"]["y"], "k--", lw=1, label="reference")
    ax[1].plot(1e3 * first["truth"]["x"], 1e3 * first["truth"]["y"], lw=1, label="tool, k = 0")
    ax[1].plot(1e3 * best["truth"]["x"], 1e3 * best["truth"]["y"], lw=1, label=f"tool, k = {rep['best_k']}")
    ax[1].set(xlabel="x, mm", ylabel="y, mm", title="Tool path")
    ax[1].set_aspect("equal", adjustable="datalim")
    ax[1].xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(6))
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(run.folder / "py_error_and_path.png", dpi=120)

    fig, ax = plt.subplots(2, 2, figsize=(12, 5.5), sharex=True)
    t = best["t_s"]
    kb = rep["best_k"]
    for i, c in enumerate("xy"):
        ax[i, 0].plot(t, 1e6 * (first["truth"][c] - first["r"][c]), lw=0.8, color="C0")
        ax[i, 0].set(ylabel=f"{c}, µm")
        ax[i, 1].plot(t, 1e6 * (best["truth"][c] - best["r"][c]), lw=0.8, color="C1", label="tool − reference")
        ax[i, 1].plot(t, 1e6 * (best["zhat"][c] - best["truth"][c]), lw=0.8, color="C2", label="estimate − tool")
        for a in ax[i]:
            a.grid(True, alpha=0.3)
    ax[0, 0].set_title("Tool error, k = 0 (no learning)")
    ax[0, 1].set_title(f"Tool error and estimate error, k = {kb}")
    ax[0, 1].legend(fontsize=8)
    for a in ax[1]:
        a.set(xlabel="time, s")
    fig.tight_layout()
    fig.savefig(run.folder / "py_error_time.png", dpi=120)
    print(f"figures: {run.folder / 'py_error_and_path.png'}, {run.folder / 'py_error_time.png'}")


if __name__ == "__main__":
    main()
