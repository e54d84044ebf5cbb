"""Type stubs of the extension module ``ilc._native`` (the Rust framework's Python face).

Arrays are float64 NumPy arrays (C- or F-ordered; a contiguous input is read in place) or
sequences of numbers; signals are ``{channel: 1-D array}`` dicts of one trial's length.
"""

import os
from typing import final, Any, Dict, List, Literal, Mapping, Optional, Protocol, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str
__all__ = [
    "Estimator",
    "IlcError",
    "Law",
    "LtiPlant",
    "StableInverse",
    "TransferOperator",
    "TrialCommand",
    "__version__",
    "arx",
    "butter",
    "complementary_blend",
    "double_integral",
    "filtfilt",
    "kalman",
    "lfilter",
    "lfilter_zi",
    "load_report",
    "load_signals",
    "output_error",
    "prbs",
    "robots",
    "run_engine",
    "run_experiment",
    "sosfilt",
    "sosfilt_zi",
    "sosfiltfilt",
    "sweep_output",
    "sweep_prepare",
    "sweep_run",
    "sweep_summarize",
    "tune_complementary",
    "welch_response",
]

_FloatArray = NDArray[np.float64]
_ComplexArray = NDArray[np.complex128]
_Signals = Mapping[str, ArrayLike]
_SignalsOut = Dict[str, _FloatArray]
_Channel = Union[str, Tuple[str, str]]

class IlcError(ValueError):
    """An error of the framework (bad value, failed check, refused run), with the Rust message."""

# ---- DSP -------------------------------------------------------------------------------------

_BType = Literal["low", "lowpass", "lp", "l", "high", "highpass", "hp", "h", "band", "bandpass", "bp", "pass", "bandstop", "bs", "bands", "stop"]
_PadType = Optional[Literal["odd", "even", "constant"]]

def butter(
    N: int,
    Wn: ArrayLike,
    btype: _BType = "low",
    analog: bool = False,
    output: Literal["ba", "zpk", "sos"] = "ba",
    fs: Optional[float] = None,
) -> Any:
    """Butterworth design as ``scipy.signal.butter``: ``Wn`` a scalar (low/high) or ``[low, high]``
    (band), a fraction of Nyquist without ``fs``, Hz with ``fs``, rad/s if ``analog``; ``output``
    "ba" → ``(b, a)``, "zpk" → ``(z, p, k)``, "sos" → ``(n, 6)`` sections (digital only)."""

def lfilter(b: ArrayLike, a: ArrayLike, x: ArrayLike, axis: int = -1, zi: Optional[ArrayLike] = None) -> Any:
    """``y = B(q⁻¹)/A(q⁻¹) x`` along ``axis``, or ``(y, zf)`` from states ``zi`` (``scipy.signal.lfilter``)."""

def lfilter_zi(b: ArrayLike, a: ArrayLike) -> _FloatArray:
    """Steady-state initial state for a unit step (``scipy.signal.lfilter_zi``)."""

def filtfilt(
    b: ArrayLike,
    a: ArrayLike,
    x: ArrayLike,
    axis: int = -1,
    padtype: _PadType = "odd",
    padlen: Optional[int] = None,
    method: Literal["pad", "gust"] = "pad",
    irlen: Optional[int] = None,
) -> _FloatArray:
    """Zero-phase filtering along ``axis`` as ``scipy.signal.filtfilt`` (MATLAB's padding:
    ``padlen=3*(max(len(a), len(b)) - 1)``). The paper's Q filter (eq. 5) is ``filtfilt`` of a
    Butterworth."""

def sosfilt(sos: ArrayLike, x: ArrayLike, axis: int = -1, zi: Optional[ArrayLike] = None) -> Any:
    """Second-order-section filtering along ``axis``, or ``(y, zf)`` from ``zi`` (``scipy.signal.sosfilt``)."""

def sosfilt_zi(sos: ArrayLike) -> _FloatArray:
    """The sections' steady states for a unit step, ``(n_sections, 2)`` (``scipy.signal.sosfilt_zi``)."""

def sosfiltfilt(sos: ArrayLike, x: ArrayLike, axis: int = -1, padtype: _PadType = "odd", padlen: Optional[int] = None) -> _FloatArray:
    """Zero-phase second-order-section filtering along ``axis`` (``scipy.signal.sosfiltfilt``)."""

@final
class TransferOperator:
    """``q^shift B(q⁻¹)/A(q⁻¹)`` over one trial from zero initial state (a positive shift is a lead)."""

    def __new__(cls, b: ArrayLike, a: ArrayLike, shift: int = 0) -> "TransferOperator": ...
    @property
    def b(self) -> _FloatArray: ...
    @property
    def a(self) -> _FloatArray: ...
    @property
    def shift(self) -> int: ...
    @property
    def dc_gain(self) -> float:
        """``B(1)/A(1)``."""
    def apply(self, x: ArrayLike) -> _FloatArray:
        """``y = H x`` over one trial."""
    def impulse_response(self, n: int) -> _FloatArray: ...
    def frequency_response(self, freqs_hz: ArrayLike, fs_hz: float) -> _ComplexArray:
        """``H(e^{iωTs})`` at ``freqs_hz`` (Hz) for sample rate ``fs_hz`` (Hz)."""
    def stable_inverse(self) -> "StableInverse":
        """The stable inverse (non-minimum-phase zeros inverted anti-causally)."""

@final
class StableInverse:
    """``G⁻¹`` over one trial: minimum-phase part forward, the rest backward (the L of eq. 7).

    Each pass starts in the steady state of its edge sample (the signal held beyond the trial):
    a constant ``c`` maps to ``c / G(1)`` at every sample the shift does not bring in from
    beyond the trial (those are zero: no input reaches them).
    """

    def apply(self, x: ArrayLike) -> _FloatArray: ...
    @property
    def non_minimum_phase_zeros(self) -> int: ...

# ---- Estimation ------------------------------------------------------------------------------

def kalman(
    F: ArrayLike,
    H: ArrayLike,
    Q: ArrayLike,
    R: ArrayLike,
    x0: ArrayLike,
    P0: ArrayLike,
    y: ArrayLike,
    B: Optional[ArrayLike] = None,
    u: Optional[ArrayLike] = None,
    smooth: bool = False,
) -> Dict[str, Any]:
    """The Kalman filter (and RTS smoother with ``smooth``) of ``ilc.kalman``: a dict of the
    fields of :class:`ilc.KalmanResult`."""

def complementary_blend(yc: ArrayLike, acc: ArrayLike, cutoff_hz: float, fs_hz: float, order: int = 2) -> _FloatArray:
    """Eq. 10 on one axis: ``ẑ = G yc + (1 − G) ∬acc`` (m), ``G`` a zero-phase Butterworth."""

def tune_complementary(yc: ArrayLike, acc: ArrayLike, truth: ArrayLike, candidates_hz: ArrayLike, fs_hz: float, order: int = 2) -> Tuple[float, float]:
    """The cutoff (Hz) among ``candidates_hz`` with the smallest max |ẑ − truth|: ``(cutoff_hz, max_error_m)``."""

def double_integral(acc: ArrayLike, ts: float) -> _FloatArray:
    """Trapezoidal double integral from rest of an acceleration (m/s²) sampled every ``ts`` s (m)."""

class _Kinematics(Protocol):
    """What ``Estimator.ekf`` calls: ``inverse(p) -> q``, ``forward(q) -> p`` (m, rad), optionally
    ``jacobian(q) -> ∂p/∂q`` (3 × joints) and ``joint_count``."""

    def inverse(self, p: _FloatArray) -> ArrayLike: ...
    def forward(self, q: _FloatArray) -> ArrayLike: ...

@final
class TrialCommand:
    """One trial's command: reference r, ILC input u_k, where u enters."""

    @property
    def iteration(self) -> int: ...
    @property
    def injection(self) -> Literal["tool_reference", "motor_reference"]: ...
    @property
    def sample_time_s(self) -> float: ...
    @property
    def reference(self) -> _SignalsOut: ...
    @property
    def input(self) -> _SignalsOut: ...
    @staticmethod
    def _from_json(text: str) -> "TrialCommand": ...
    def play(self) -> _SignalsOut:
        """r + u_k, what the robot plays at the tool-reference injection point."""

@final
class Estimator:
    """A Rust estimator: usable alone (``estimate``) or as ``run_engine``'s estimator."""

    @staticmethod
    def complementary(axes: Sequence[Tuple[str, str, str]], cutoff_hz: float, fs_hz: float, order: int = 2) -> "Estimator":
        """Eq. 10 per axis ``(output, position channel, acceleration channel)``."""
    @staticmethod
    def tool_kalman(
        axes: Sequence[Tuple[str, str, str]],
        modes: Optional[Sequence[Optional[Tuple[float, float, float]]]] = None,
        jerk_psd: float = 50.0,
        bias_walk: float = 1e-6,
        position_std_m: float = 1e-4,
        accel_std: float = 0.07,
        smooth: bool = True,
    ) -> "Estimator":
        """Kalman filter (+ RTS smoother) per axis: white-jerk motion, accelerometer bias, an
        optional structural mode ``(frequency_hz, damping, coupling)``."""
    @staticmethod
    def ekf(
        kinematics: _Kinematics,
        joints: Sequence[Tuple[str, float]],
        accel: Sequence[Optional[str]],
        outputs: Tuple[str, str, str] = ("x", "y", "z"),
        modes: Optional[Sequence[Optional[Tuple[float, float, float]]]] = None,
        jerk_psd: float = 50.0,
        bias_walk: float = 1e-6,
        accel_std: float = 0.07,
        joint_std: float = 1e-4,
        constraint_std_m: float = 1e-4,
        smooth: bool = True,
        home: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> "Estimator":
        """EKF/EKS of the tool position through any robot's kinematics (a Python object)."""
    @staticmethod
    def measured(channels: Sequence[Tuple[str, str]]) -> "Estimator":
        """The measured channels as the estimate, ``(output, measured channel)``."""
    @property
    def name(self) -> str: ...
    def estimate(self, measured: _Signals, sample_time_s: float, command: Optional[TrialCommand] = None) -> _SignalsOut: ...

# ---- Learning --------------------------------------------------------------------------------

@final
class Law:
    """A Rust learning law ``u_{k+1} = f(u_k, e_k)``: usable alone or as ``run_engine``'s law."""

    @staticmethod
    def p_type(gamma: float, fs_hz: float, delta: int = 0, q_cutoff_hz: Optional[float] = None, q_order: int = 2) -> "Law":
        """``u+ = Q(u + γ q^δ e)`` (eq. 4–5; the paper's case 1: γ = 0.9, δ = 5, Q 10 Hz)."""
    @staticmethod
    def model_inverse(models: Sequence[TransferOperator], gamma: float, fs_hz: float, q_cutoff_hz: Optional[float] = None, q_order: int = 2) -> "Law":
        """``u+ = Q(u + γ G⁻¹ e)`` per channel (eq. 7, the stable inverse)."""
    @staticmethod
    def gradient(models: Sequence[TransferOperator], gamma: float, fs_hz: float, q_cutoff_hz: Optional[float] = None, q_order: int = 2) -> "Law":
        """``u+ = Q(u + γ Gᵀ e)`` (the adjoint as a time-reversed filter)."""
    @staticmethod
    def norm_optimal(models: Sequence[TransferOperator], samples: int, error: float = 1.0, input: float = 0.0, change: float = 1e-3) -> "Law":
        """Lifted norm-optimal ILC: min ‖e+‖²·error + ‖u+‖²·input + ‖u+ − u‖²·change."""
    @staticmethod
    def riccati(models: Sequence[TransferOperator], samples: int, error: float = 1.0, input: float = 0.0, change: float = 1e-3) -> "Law":
        """The same optimum by a Riccati sweep, O(N) per trial."""
    @property
    def name(self) -> str: ...
    def update(self, u: _Signals, e: _Signals, sample_time_s: float) -> _SignalsOut: ...
    def criterion(self, model: TransferOperator, freqs_hz: ArrayLike, fs_hz: float, channel: int = 0) -> Dict[str, Any]:
        """Eq. 8: ``freq_hz``, ``magnitude`` = |Q(1 − L T)|, ``magnitude_without_q``,
        ``q_magnitude``, ``max`` and ``max_freq_hz``."""
    def lifted_check(self, model: TransferOperator, samples: int, channel: int = 0) -> Dict[str, Any]:
        """``norm`` = ‖Q(I − L T)‖₂ with ``norm_upper_bound``, ``monotone`` (the bound below 1),
        ``radius`` = ρ(Q(I − L T)), matrix free."""

# ---- Identification --------------------------------------------------------------------------

def prbs(bits: int, hold: int, amplitude: float, seed: int = 1) -> _FloatArray:
    """±amplitude maximum-length sequence of a ``bits``-bit register, each bit held ``hold`` samples."""

def arx(u: ArrayLike, y: ArrayLike, na: int, nb: int, nk: int = 0) -> Dict[str, Any]:
    """Least-squares ARX: ``a``, ``b``, ``nk``, ``loss``, ``fit_percent``, ``model`` (TransferOperator)."""

def output_error(
    u: ArrayLike,
    y: ArrayLike,
    na: int,
    nb: int,
    nk: int = 0,
    max_iter: int = 50,
    method: Literal["pem", "steiglitz-mcbride"] = "pem",
) -> Dict[str, Any]:
    """Output-error fit, same dict as ``arx``: "pem" the least-squares minimum of the simulation
    error (Levenberg–Marquardt from Steiglitz–McBride), "steiglitz-mcbride" its fixed point."""

def welch_response(
    u: ArrayLike,
    y: ArrayLike,
    segment: int,
    freqs_hz: ArrayLike,
    fs_hz: float,
    detrend: Union[Literal["constant", "linear"], Literal[False], None] = "constant",
) -> Tuple[_ComplexArray, _FloatArray]:
    """H1 estimate ``S_yu/S_uu`` (periodic Hann, 50 % overlap) and the coherence at ``freqs_hz``;
    each segment detrended as SciPy's ``csd`` does (its mean by default)."""

# ---- The engine ------------------------------------------------------------------------------

class _Plant(Protocol):
    """Any object the engine runs trials on: ``describe()`` → ``{"name", "sample_time_s",
    "measured", "truth", "injection_points"}``; ``run_trial(command)`` →
    ``{"measured": signals, "truth": signals | None}`` or ``(measured, truth)``."""

    def describe(self) -> Mapping[str, Any]: ...
    def run_trial(self, command: TrialCommand) -> Any: ...

@final
class LtiPlant:
    """``y_i = G_i (r_i + u_i) + noise`` per channel, a seeded Rust plant."""

    def __new__(cls, operators: Sequence[TransferOperator], channels: Sequence[str], sample_time_s: float, noise_std: float = 0.0, seed: int = 0) -> "LtiPlant": ...
    def describe(self) -> Dict[str, Any]: ...
    def run_trial(self, command: TrialCommand) -> Dict[str, Any]: ...

def run_engine(
    plant: Union[LtiPlant, _Plant],
    reference: _Signals,
    law: Any,
    estimator: Any = None,
    iterations: int = 10,
    injection: Literal["tool_reference", "motor_reference"] = "tool_reference",
    checkpoint: Optional[str] = None,
    resume: bool = False,
    divergence_factor: Optional[float] = 2.0,
    tolerance_rms: Optional[float] = None,
    max_abs: Optional[float] = None,
    max_step: Optional[float] = None,
    keep: Literal["all", "last", "none"] = "all",
) -> Dict[str, Any]:
    """The ILC loop (eq. 3–6 with the estimate): ``records``, ``stop``, ``best_k``,
    ``best_input``, ``last_input``, ``signals`` (of the iterations ``keep`` says: all, the last
    one, none). A Python exception in the plant, estimator or law is raised as itself; with
    ``checkpoint`` the finished iterations stay resumable."""

# ---- The workbench ---------------------------------------------------------------------------

def robots() -> List[Tuple[str, str]]: ...
def run_experiment(
    file: Union[str, os.PathLike[str], Dict[str, Any]],
    out: Optional[str] = None,
    seed: Optional[int] = None,
    resume: bool = False,
    replace: bool = False,
    allow_failing_design: bool = False,
    plant: Optional[_Plant] = None,
) -> str:
    """Runs an experiment file (or an experiment dict of the file's keys) as ``ilc run`` does;
    returns the run folder."""

def load_report(dir: str) -> Dict[str, Any]: ...
def load_signals(dir: str, k: int) -> Dict[str, Any]: ...
def sweep_prepare(file: str) -> List[Tuple[str, List[Tuple[str, str]], str, str]]: ...
def sweep_run(experiment: str, out: str) -> str: ...
def sweep_summarize(file: str) -> List[Dict[str, Any]]: ...
def sweep_output(file: str) -> str: ...
