//! The paper's learning law `u_{k+1} = Q(u_k + L ε_k)` (eq. 3).

use ilc_core::{LearnError, LearningFilter, Signals};
use ilc_dsp::{BandType, Padding, TransferOperator, ZeroPhase};

/// `u_{k+1} = Q (u_k + L ε_k)` applied channel by channel (eq. 3), `L` any transfer operator —
/// typically `γ q^δ` (eq. 21) — and `Q` a zero-phase filter, or none (`Q = 1`).
///
/// Converges (asymptotically, for long trials) when `|Q(1 − L T)| < 1` on the unit circle
/// (eq. 8), T the map from `u` to the estimate; see [`crate::criterion`].
#[derive(Debug, Clone)]
pub struct QLearning {
    l: TransferOperator,
    q: Option<ZeroPhase>,
    label: String,
    scratch: Vec<f64>,
}

impl QLearning {
    /// Learning law with operator `l` and robustness filter `q` (`None`: no filtering).
    /// `label` describes both for reports.
    pub fn new(l: TransferOperator, q: Option<ZeroPhase>, label: impl Into<String>) -> Self {
        Self {
            l,
            q,
            label: label.into(),
            scratch: Vec::new(),
        }
    }

    /// P-type law `L = γ q^δ` with `Q` an `order`th-order Butterworth low-pass at `cutoff_hz`
    /// applied forward–backward with MATLAB's padding, as in the paper (eq. 21: γ = 0.9, δ = 5,
    /// 2nd order, 10 Hz). `cutoff_hz = None` leaves Q out.
    pub fn p_type(gamma: f64, delta: i64, q: Option<(usize, f64)>, fs_hz: f64) -> Result<Self, LearnError> {
        let l = TransferOperator::gain_shift(gamma, delta)?;
        let (qf, qlabel) = match q {
            Some((order, cutoff_hz)) => (
                Some(ZeroPhase::butterworth(
                    order,
                    cutoff_hz,
                    BandType::Low,
                    fs_hz,
                    Padding::Matlab,
                )?),
                format!("Q = butter({order}, {cutoff_hz} Hz) zero-phase"),
            ),
            None => (None, "Q = 1".to_owned()),
        };
        Ok(Self::new(l, qf, format!("u+ = Q(u + {gamma} q^{delta} e), {qlabel}")))
    }

    /// The learning operator L.
    pub fn l(&self) -> &TransferOperator {
        &self.l
    }

    /// The robustness filter Q, if any.
    pub fn q(&self) -> Option<&ZeroPhase> {
        self.q.as_ref()
    }
}

impl LearningFilter for QLearning {
    fn name(&self) -> String {
        self.label.clone()
    }

    fn update(&mut self, u: &Signals, error: &Signals) -> Result<Signals, LearnError> {
        u.check_same_layout(error)?;
        let mut next = u.clone();
        let mut le = vec![0.0; u.len()];
        for (i, e) in error.channels().iter().enumerate() {
            self.l.apply_into(&e.values, &mut le, &mut self.scratch);
            let v = next.values_mut(i);
            for (vi, d) in v.iter_mut().zip(&le) {
                *vi += d;
            }
            if let Some(q) = &mut self.q {
                q.filter_in_place(v)?;
            }
        }
        Ok(next)
    }
}
