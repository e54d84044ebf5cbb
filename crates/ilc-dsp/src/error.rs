use thiserror::Error;

/// Everything that can go wrong in a DSP routine, with the offending values.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DspError {
    /// The denominator's leading coefficient `a[0]` is zero or not finite.
    #[error("the denominator's leading coefficient a[0] = {value} must be finite and non-zero")]
    BadLeadingCoefficient {
        /// The offending `a[0]`.
        value: f64,
    },
    /// A polynomial was empty.
    #[error("the {which} polynomial has no coefficients")]
    EmptyPolynomial {
        /// `"numerator"` or `"denominator"`.
        which: &'static str,
    },
    /// A coefficient is NaN or infinite.
    #[error("coefficient {index} of the {which} is not finite ({value})")]
    NonFiniteCoefficient {
        /// `"numerator"` or `"denominator"`.
        which: &'static str,
        /// Index in the coefficient vector.
        index: usize,
        /// The value found.
        value: f64,
    },
    /// A filter order of zero was asked for.
    #[error("filter order must be at least 1")]
    ZeroOrder,
    /// The sample rate is not a positive finite number.
    #[error("sample rate {fs_hz} Hz must be positive and finite")]
    BadSampleRate {
        /// The offending sample rate, Hz.
        fs_hz: f64,
    },
    /// A cutoff frequency outside the open interval (0, Nyquist).
    #[error("cutoff {cutoff_hz} Hz must lie strictly between 0 and the Nyquist frequency {nyquist_hz} Hz")]
    CutoffOutOfRange {
        /// The offending cutoff, Hz.
        cutoff_hz: f64,
        /// Half the sample rate, Hz.
        nyquist_hz: f64,
    },
    /// The signal is too short for the edge padding of zero-phase filtering.
    #[error(
        "signal of {len} samples is too short for zero-phase filtering with {padlen} samples of padding (need more than {padlen})"
    )]
    SignalTooShort {
        /// Samples in the signal.
        len: usize,
        /// Padding length required at each end.
        padlen: usize,
    },
    /// Input and output buffers differ in length.
    #[error("length mismatch: input has {input} samples, output has {output}")]
    LengthMismatch {
        /// Input length.
        input: usize,
        /// Output length.
        output: usize,
    },
    /// The steady state of the filter does not exist (the denominator has a root at z = 1).
    #[error("the filter has a pole at z = 1, so its step steady state (lfilter_zi) does not exist")]
    NoSteadyState,
    /// An initial state of the wrong size was given.
    #[error("initial state has {got} entries, the filter needs {expected}")]
    BadInitialState {
        /// Entries required (filter order).
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// State-space matrices of inconsistent sizes, not finite, or a model with no realisation.
    #[error("state-space model: {reason}")]
    BadStateSpace {
        /// Why.
        reason: String,
    },
    /// A band's edges are not increasing.
    #[error("band edges {low} and {high} must be increasing (low < high)")]
    BadBandEdges {
        /// The lower edge given.
        low: f64,
        /// The upper edge given.
        high: f64,
    },
    /// Second-order sections that are not `[b₀, b₁, b₂, 1, a₁, a₂]` rows of finite numbers.
    #[error("second-order sections: {reason}")]
    BadSections {
        /// Why.
        reason: String,
    },
    /// The model has no stable inverse.
    #[error("the model cannot be inverted: {reason}")]
    NotInvertible {
        /// Why.
        reason: String,
    },
}
