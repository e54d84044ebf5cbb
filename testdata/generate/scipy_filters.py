"""Writes testdata/scipy_filters.json: SciPy's Butterworth designs in every output form and band,
second-order-section filtering, and zero-phase filtering with every padtype and Gustafsson's
method, on one random input. Rerun with the SciPy version named in the file to regenerate:

    python3 testdata/generate/scipy_filters.py && (cd testdata && sha256sum *.json > SHA256SUMS)
"""

import json
from pathlib import Path

import numpy as np
import scipy
import scipy.signal as ss

FS = 250.0
rng = np.random.default_rng(20261221)
x = rng.standard_normal(200).cumsum() * 0.01 + 0.05 * rng.standard_normal(200)


def cplx(v):
    v = np.asarray(v, dtype=complex)
    return [[float(c.real), float(c.imag)] for c in v]


designs = []
for order in (1, 2, 3, 4, 5, 6, 8):
    for btype, wn in (("lowpass", 10.0), ("highpass", 30.0), ("bandpass", (5.0, 40.0)), ("bandstop", (20.0, 60.0))):
        z, p, k = ss.butter(order, wn, btype, output="zpk", fs=FS)
        b, a = ss.butter(order, wn, btype, output="ba", fs=FS)
        sos = ss.butter(order, wn, btype, output="sos", fs=FS)
        d = {
            "order": order,
            "btype": btype,
            "edges_hz": list(np.atleast_1d(wn).astype(float)),
            "zeros": cplx(z),
            "poles": cplx(p),
            "gain": float(k),
            "b": list(b),
            "a": list(a),
            "sos": sos.tolist(),
            "sosfilt": list(ss.sosfilt(sos, x)),
            "sosfilt_zi": ss.sosfilt_zi(sos).tolist(),
            "sosfiltfilt": list(ss.sosfiltfilt(sos, x)),
            "sosfiltfilt_even_padlen_20": list(ss.sosfiltfilt(sos, x, padtype="even", padlen=20)),
        }
        designs.append(d)

zero_phase = []
for order, wn in ((2, 10.0), (3, 25.0)):
    b, a = ss.butter(order, wn, fs=FS)
    d = {"order": order, "cutoff_hz": wn, "b": list(b), "a": list(a), "padtype": {}}
    for padtype in ("odd", "even", "constant", None):
        d["padtype"][str(padtype)] = list(ss.filtfilt(b, a, x, padtype=padtype))
    d["padlen_0"] = list(ss.filtfilt(b, a, x, padlen=0))
    d["gust"] = list(ss.filtfilt(b, a, x, method="gust"))
    d["gust_irlen_50"] = list(ss.filtfilt(b, a, x, method="gust", irlen=50))
    zero_phase.append(d)

analog = []
for order in (2, 3):
    for btype, wn in (("lowpass", 3.0), ("bandstop", (2.0, 5.0))):
        b, a = ss.butter(order, wn, btype, analog=True)
        analog.append({"order": order, "btype": btype, "edges_rad_s": list(np.atleast_1d(wn).astype(float)), "b": list(b), "a": list(a)})

out = {
    "note": f"SciPy {scipy.__version__}, NumPy {np.__version__}: scipy.signal.butter (zpk, ba, sos), sosfilt, sosfilt_zi, sosfiltfilt, filtfilt (padtype, padlen, method='gust', irlen) at fs = {FS} Hz on x (200 samples, seeded random walk plus noise); zeros and poles as [re, im]",
    "fs_hz": FS,
    "x": list(x),
    "designs": designs,
    "zero_phase": zero_phase,
    "analog": analog,
}
Path(__file__).resolve().parents[1].joinpath("scipy_filters.json").write_text(json.dumps(out))
