"""The linear Kalman filter and RTS smoother on arrays, with one result type for both.

``x_{t+1} = F_t x_t + B_t u_t + w_t``, ``y_t = H_t x_t + v_t``, ``w ~ N(0, Q_t)``,
``v ~ N(0, R_t)``; ``x0``, ``P0`` are the prior of sample 0 (pykalman's convention: sample 0 is
updated with ``y[0]`` before any prediction), and sample t's ``F``, ``Q`` and ``B u[t]`` carry it
to t + 1 (pykalman's ``transition_offsets[t] = B @ u[t]``). Any state size; ``F``, ``H``, ``Q``,
``R``, ``B`` are matrices or ``(samples, rows, cols)`` stacks; ``R`` is a full covariance or a
vector of variances; NaN in ``y`` marks a measurement not taken (the others of that sample
still update). Constant models with diagonal ``R``, at most 8 states and 4 measurements and no
control run a fixed-size filter (the engine's); everything else a general one; both give the
same numbers to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterator, Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _native

_Array = NDArray[np.float64]


@dataclass(frozen=True)
class KalmanResult:
    """A filter pass and, from :func:`rts_smoother`, the smoother's.

    ``filtered_mean`` (samples × n) and ``filtered_cov`` (samples × n × n) are ``x_{t|t}``,
    ``P_{t|t}``; ``predicted_*`` ``x_{t|t−1}``, ``P_{t|t−1}`` (the prior for t = 0);
    ``smoothed_*`` ``x_{t|T}``, ``P_{t|T}`` (None from :func:`kalman_filter`); ``loglik`` is
    ``ln p(y₀ … y_{T−1})``, the innovations' Gaussian log-densities summed (pykalman's
    ``loglikelihood``). ``mean`` / ``cov`` are the best estimate there is: smoothed if smoothed.
    For code written against earlier versions, ``result["mean"]`` reads the fields by name and
    ``mean, cov = rts_smoother(...)`` unpacks as before.
    """

    filtered_mean: _Array
    filtered_cov: _Array
    predicted_mean: _Array
    predicted_cov: _Array
    smoothed_mean: Optional[_Array]
    smoothed_cov: Optional[_Array]
    loglik: float

    @property
    def mean(self) -> _Array:
        """The smoothed means if smoothed, else the filtered ones (samples × n)."""
        return self.smoothed_mean if self.smoothed_mean is not None else self.filtered_mean

    @property
    def cov(self) -> _Array:
        """The smoothed covariances if smoothed, else the filtered ones (samples × n × n)."""
        return self.smoothed_cov if self.smoothed_cov is not None else self.filtered_cov

    def __getitem__(self, key: str) -> Any:
        return getattr(self, key)

    def __iter__(self) -> Iterator[_Array]:
        return iter((self.mean, self.cov))


def _run(F: ArrayLike, H: ArrayLike, Q: ArrayLike, R: ArrayLike, x0: ArrayLike, P0: ArrayLike, y: ArrayLike,
         B: Optional[ArrayLike], u: Optional[ArrayLike], smooth: bool) -> KalmanResult:
    d = _native.kalman(F, H, Q, R, x0, P0, y, B, u, smooth)
    return KalmanResult(**d)


def kalman_filter(
    F: ArrayLike,
    H: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    x0: ArrayLike,
    P0: ArrayLike,
    y: ArrayLike,
    B: Optional[ArrayLike] = None,
    u: Optional[ArrayLike] = None,
) -> KalmanResult:
    """The causal Kalman filter (Joseph-form updates) on ``y`` (samples × m, a vector when m = 1)."""
    return _run(F, H, Q, R, x0, P0, y, B, u, False)


def rts_smoother(
    F: ArrayLike,
    H: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    x0: ArrayLike,
    P0: ArrayLike,
    y: ArrayLike,
    B: Optional[ArrayLike] = None,
    u: Optional[ArrayLike] = None,
) -> KalmanResult:
    """The Kalman filter followed by the Rauch–Tung–Striebel smoother (same arguments)."""
    return _run(F, H, Q, R, x0, P0, y, B, u, True)
