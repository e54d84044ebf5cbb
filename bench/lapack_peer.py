#!/usr/bin/env python3
"""LAPACK's Cholesky (scipy.linalg.cho_factor, OpenBLAS) at the lifted solver's sizes, beyond the
shared peers.py's 3000: the peer of `cargo run --release --example cholesky_peer` (faer), on the
same kind of matrix (symmetric, entries uniform in (-1, 1), diagonal N: strictly diagonally
dominant, so positive definite; the factorisation's cost does not depend on the values).

Setup once:  python3 -m venv .venv-peers && .venv-peers/bin/pip install scipy numpy
Run:         .venv-peers/bin/python bench/lapack_peer.py 1500 3000 6000 15000
Prints one JSON object: milliseconds per factorisation (median of 3 up to N = 3000, one run above).
"""
import json, sys, time
import numpy as np
from scipy import linalg


def spd(n):
    b = np.random.default_rng(1).uniform(-1.0, 1.0, (n, n))
    s = 0.5 * (b + b.T)
    s[np.diag_indices(n)] = n
    return s


def main():
    sizes = [int(a) for a in sys.argv[1:]] or [1500, 3000, 6000, 15000]
    out = {}
    for n in sizes:
        s = spd(n)
        runs = 3 if n <= 3000 else 1
        ts = []
        for _ in range(runs):
            t = time.perf_counter()
            linalg.cho_factor(s, overwrite_a=False, check_finite=False)
            ts.append(time.perf_counter() - t)
        out[f"lapack_cholesky_{n}_ms"] = 1e3 * float(np.median(ts))
        del s
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
