"""Estimation-based iterative learning control for robots, from NumPy.

The Python face of the Rust framework ``ilc`` (the same code the CLI, the benches and the
tests run; nothing here is a second implementation):

* DSP shaped like ``scipy.signal`` (same names, arguments, defaults; N-D arrays along ``axis``):
  :func:`butter` (every band; ``output`` "ba", "zpk", "sos"), :func:`lfilter`, :func:`lfilter_zi`,
  :func:`filtfilt` (``padtype``, ``padlen``, ``method="gust"``), :func:`sosfilt`, :func:`sosfilt_zi`,
  :func:`sosfiltfilt`; and :class:`TransferOperator`, :class:`StableInverse`;
* estimation: :func:`kalman_filter`, :func:`rts_smoother` (any size, time-varying, full R,
  control, log-likelihood; one :class:`KalmanResult`), :func:`complementary_blend`,
  :class:`Estimator` (complementary filter, eq. 10; tool Kalman model; measured channels);
* learning: :class:`Law` (P-type, model-inverse, gradient, norm-optimal lifted and by Riccati)
  with ``update(u, e, sample_time_s)``, the criterion of eq. 8 and the lifted checks;
* identification: :func:`prbs`, :func:`arx`, :func:`output_error`, :func:`welch_response`;
* the engine: :func:`run_engine` runs the ILC loop on a Rust :class:`LtiPlant` or on any Python
  object with ``describe()`` and ``run_trial(command)``, with Rust or Python estimators and laws;
* the workbench: :func:`run_experiment` (an experiment file or dict of any registered robot, as
  ``ilc run``), :class:`Run` (a finished run folder), :mod:`ilc.sweep` (a grid of experiments on
  any ``concurrent.futures``-style executor, Dask included).

Errors of the framework are :class:`IlcError`, a ``ValueError`` carrying the Rust message; a
wrong type (say an int array where float64 is expected, outside the SciPy-named functions, which
convert real numbers as SciPy does) is a ``TypeError``.
"""

from __future__ import annotations

from pathlib import Path  # noqa: F401 (re-exported for scripts)
from typing import Any, Dict, List, Optional, Union

import numpy as np

from . import _native
from .kalman import KalmanResult, kalman_filter, rts_smoother
from ._native import (
    Estimator,
    IlcError,
    Law,
    LtiPlant,
    StableInverse,
    TransferOperator,
    TrialCommand,
    __version__,
    arx,
    butter,
    complementary_blend,
    double_integral,
    filtfilt,
    lfilter,
    lfilter_zi,
    load_report,
    load_signals,
    output_error,
    prbs,
    robots,
    run_engine,
    run_experiment,
    sosfilt,
    sosfilt_zi,
    sosfiltfilt,
    tune_complementary,
    welch_response,
)

__all__ = [
    "Estimator",
    "IlcError",
    "KalmanResult",
    "Law",
    "LtiPlant",
    "Run",
    "StableInverse",
    "TransferOperator",
    "TrialCommand",
    "__version__",
    "arx",
    "butter",
    "complementary_blend",
    "double_integral",
    "filtfilt",
    "kalman_filter",
    "lfilter",
    "lfilter_zi",
    "load_report",
    "load_signals",
    "output_error",
    "prbs",
    "robots",
    "rts_smoother",
    "run_engine",
    "run_experiment",
    "sosfilt",
    "sosfilt_zi",
    "sosfiltfilt",
    "tune_complementary",
    "welch_response",
]


class Run:
    """A finished (or checkpointed) run folder of ``ilc run`` / :func:`run_experiment`.

    ``report`` is report.json as Python objects (the design, the per-iteration records with
    the errors as norms and in % of iteration 0's error, eqs. 17/18; Table 3 of the paper; the
    stop reason);
    :meth:`signals` reads iteration ``k``'s signals as arrays.
    """

    def __init__(self, folder: Union[str, Path]):
        self.folder = Path(folder)
        self.report: Dict[str, Any] = load_report(str(self.folder))

    @property
    def iterations(self) -> List[Dict[str, Any]]:
        """The per-iteration records of report.json (``k``, error norms and the errors in % of
        iteration 0's, eqs. 17/18, the estimate's RMS error, the input's RMS)."""
        records: List[Dict[str, Any]] = self.report["iterations"]
        return records

    def signals(self, k: int) -> Dict[str, Dict[str, np.ndarray]]:
        """Iteration ``k``'s signals: ``{group: {channel: array}}``, groups ``r`` (reference),
        ``u`` (ILC input), ``zhat`` (estimate), ``eps`` (error r − ẑ), ``y`` (measured),
        ``truth``; ``t_s`` the time, s."""
        return load_signals(str(self.folder), k)

    def metric(self, name: str, channel: Optional[str] = None) -> np.ndarray:
        """One per-iteration metric of report.json as an array over k (e.g.
        ``"tool_error_percent"`` for channel ``"x"``)."""
        out = []
        for rec in self.iterations:
            v = rec[name]
            out.append(v[channel] if channel is not None else v)
        return np.asarray(out, dtype=float)

    def __repr__(self) -> str:
        return f"Run({str(self.folder)!r}, iterations={len(self.iterations)})"
