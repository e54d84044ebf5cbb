"""A sweep over seeds and estimators on a local Dask cluster (worker processes).

The sweep file is the one ``ilc sweep`` reads; each run is an ordinary run folder, resumed
from its own checkpoint if the sweep is run again; the summary table does not depend on which
worker ran what or in which order. Point ``--scheduler`` at a running ``dask scheduler`` to
use a real cluster (the workers need the package and the sweep's folder on a shared disk).

    python crates/ilc-py/examples/dask_sweep.py [--workers 2] [--scheduler tcp://host:8786]
"""

import argparse
import time
from pathlib import Path

from distributed import Client, LocalCluster

import ilc.sweep

REPO = Path(__file__).resolve().parents[3]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sweep", default=str(REPO / "robots/gantry-tau/experiments/sweep_seeds.toml"))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler")
    args = p.parse_args()

    start = time.perf_counter()
    if args.scheduler:
        client = Client(args.scheduler)
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    with client:
        print(f"dask: {len(client.scheduler_info()['workers'])} workers")
        rows = ilc.sweep.run(args.sweep, client.get_executor())
    print(f"{len(rows)} runs in {time.perf_counter() - start:.1f} s -> {ilc.sweep._native.sweep_output(args.sweep)}")

    keys = list(rows[0]["values"])
    axes = list(rows[0]["final_tool_error_percent"])
    header = keys + [f"tool error {a}, %" for a in axes] + [f"Table 3 {a}, %" for a in axes]
    print("  ".join(f"{h:>16}" for h in header))
    for r in rows:
        cells = [str(r["values"][k]) for k in keys]
        cells += [f"{r['final_tool_error_percent'][a]:.3f}" for a in axes]
        # Table 3 needs the paper's 10 iterations; a shorter sweep has none.
        cells += [f"{r['table3'][a]:.3f}" if a in r["table3"] else "-" for a in axes]
        print("  ".join(f"{c:>16}" for c in cells))

if __name__ == "__main__":
    main()
