//! Norm-optimal ILC in the lifted domain.

use faer::linalg::solvers::{Llt, Solve};
use faer::{Mat, Side};
use ilc_core::{LearnError, LearningFilter, Signals};
use ilc_dsp::{TransferOperator, lifted_matrix};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Weights of the norm-optimal cost, each a multiple of the identity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NormOptimalWeights {
    /// Weight on the predicted error `‖ε_{k+1}‖²` (1/unit² of the error), > 0.
    pub error: f64,
    /// Weight on the input size `‖u_{k+1}‖²`, ≥ 0 (> 0 trades accuracy for a smaller input).
    pub input: f64,
    /// Weight on the input change `‖u_{k+1} − u_k‖²`, ≥ 0 (larger: slower, more robust learning).
    pub change: f64,
}

/// One factorised system: the lifted model over its channels and the Cholesky factor of
/// `w TᵀT + (s + r) I`.
#[derive(Debug)]
struct Factored {
    t: Mat<f64>,
    llt: Llt<f64>,
}

#[derive(Debug, Clone)]
struct Group {
    channels: Vec<usize>,
    system: Arc<Factored>,
}

/// Norm-optimal ILC: `u_{k+1} = argmin ‖ε_{k+1}‖²_W + ‖u_{k+1}‖²_S + ‖u_{k+1} − u_k‖²_R` with the
/// predicted error `ε_{k+1} = ε_k − T (u_{k+1} − u_k)` over the lifted model `T`, i.e.
///
/// `u_{k+1} = (w TᵀT + s + r)⁻¹ (w Tᵀ(T u_k + ε_k) + r u_k)`.
///
/// The matrix is factorised once (Cholesky, faer); each update is two matrix–vector products and
/// two triangular solves, O(N²) per channel group. Channels are either decoupled (one model per
/// channel, [`NormOptimal::per_channel`]) or coupled through one MIMO lifted model
/// ([`NormOptimal::mimo`]). With `s = 0` the error on the model decreases monotonically.
#[derive(Debug, Clone)]
pub struct NormOptimal {
    groups: Vec<Group>,
    channels: usize,
    samples: usize,
    weights: NormOptimalWeights,
}

impl NormOptimal {
    /// Decoupled channels: channel i learns through its own SISO model `models[i]` over
    /// `samples` samples. Identical models share one factorisation.
    pub fn per_channel(
        models: &[TransferOperator],
        samples: usize,
        weights: NormOptimalWeights,
    ) -> Result<Self, LearnError> {
        check_weights(&weights)?;
        let distinct = models
            .iter()
            .enumerate()
            .filter(|(i, m)| !models[..*i].contains(m))
            .count();
        check_memory(samples, distinct)?;
        let mut groups: Vec<Group> = Vec::with_capacity(models.len());
        for (i, m) in models.iter().enumerate() {
            let shared = models[..i]
                .iter()
                .position(|o| o == m)
                .map(|j| groups[j].system.clone());
            let system = match shared {
                Some(s) => s,
                None => {
                    let t = lifted_matrix(m, samples);
                    // A causal or delayed model lifts to a lower-triangular Toeplitz matrix,
                    // whose Gram matrix takes O(N²) instead of a matrix product's O(N³).
                    let gram = (m.shift() <= 0).then(|| toeplitz_gram(&t));
                    Arc::new(factor(t, gram, &weights)?)
                }
            };
            groups.push(Group {
                channels: vec![i],
                system,
            });
        }
        Ok(Self {
            groups,
            channels: models.len(),
            samples,
            weights,
        })
    }

    /// Coupled channels through one lifted MIMO model `t` of size `(c·N) × (c·N)`, stacked by
    /// channel: block `(i, j)` maps input channel `j` to error channel `i`.
    pub fn mimo(t: Mat<f64>, channels: usize, weights: NormOptimalWeights) -> Result<Self, LearnError> {
        check_weights(&weights)?;
        if channels == 0 || t.nrows() != t.ncols() || !t.nrows().is_multiple_of(channels) {
            return Err(LearnError::Failed(format!(
                "a lifted MIMO model for {channels} channels must be square with a multiple of {channels} rows, got {}×{}",
                t.nrows(),
                t.ncols()
            )));
        }
        let samples = t.nrows() / channels;
        check_memory(t.nrows(), 1)?;
        Ok(Self {
            groups: vec![Group {
                channels: (0..channels).collect(),
                system: Arc::new(factor(t, None, &weights)?),
            }],
            channels,
            samples,
            weights,
        })
    }

    /// Samples per channel the law was built for.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The cost weights.
    pub fn weights(&self) -> NormOptimalWeights {
        self.weights
    }
}

pub(crate) fn check_weights(w: &NormOptimalWeights) -> Result<(), LearnError> {
    let ok = |v: f64| v.is_finite() && v >= 0.0;
    let bad = [
        ("error", w.error, ok(w.error) && w.error > 0.0, "> 0"),
        ("input", w.input, ok(w.input), ">= 0"),
        ("change", w.change, ok(w.change), ">= 0"),
    ];
    match bad.iter().find(|b| !b.2) {
        Some((key, v, _, rule)) => Err(LearnError::Failed(format!(
            "weights.{key}: the norm-optimal weight {v} must be finite and {rule}"
        ))),
        None => Ok(()),
    }
}

/// Both signals have the layout a norm-optimal law was built for.
pub(crate) fn check_layout(channels: usize, samples: usize, u: &Signals, error: &Signals) -> Result<(), LearnError> {
    u.check_same_layout(error)?;
    if u.channels().len() != channels || u.len() != samples {
        return Err(LearnError::Failed(format!(
            "norm-optimal law built for {channels} channels × {samples} samples, got {} × {}",
            u.channels().len(),
            u.len()
        )));
    }
    Ok(())
}

/// New values in the layout (names, units, sample time) of `u`.
pub(crate) fn signals_like(u: &Signals, out: Vec<Vec<f64>>) -> Result<Signals, LearnError> {
    let channels = u
        .channels()
        .iter()
        .zip(out)
        .map(|(c, values)| ilc_core::Channel::new(c.name.clone(), c.unit.clone(), values))
        .collect();
    Ok(Signals::new(u.sample_time_s(), channels)?)
}

/// `TᵀT` of a lower-triangular Toeplitz `T` (`T[i, j] = c[i − j]`, c its first column), by
/// `G[i+1, j+1] = G[i, j] − c[N−1−i] c[N−1−j]` from the first row.
pub fn toeplitz_gram(t: &Mat<f64>) -> Mat<f64> {
    let n = t.nrows();
    let c: Vec<f64> = (0..n).map(|i| t[(i, 0)]).collect();
    let mut g = Mat::<f64>::zeros(n, n);
    for j in 0..n {
        g[(0, j)] = (j..n).map(|k| c[k] * c[k - j]).sum();
    }
    for i in 0..n.saturating_sub(1) {
        for j in i..n - 1 {
            g[(i + 1, j + 1)] = g[(i, j)] - c[n - 1 - i] * c[n - 1 - j];
        }
    }
    for i in 0..n {
        for j in 0..i {
            g[(i, j)] = g[(j, i)];
        }
    }
    g
}

/// Refuses a lifted design whose matrices would not fit: per distinct model the lifted `T`
/// and its Cholesky factor stay (2 N×N), and the Gram matrix and faer's workspace are built
/// beside them (2 more at the peak).
fn check_memory(n: usize, distinct_models: usize) -> Result<(), LearnError> {
    let bytes = (2 * distinct_models as u128 + 2) * (n as u128).pow(2) * 8;
    ilc_core::memory::check(
        &format!("the lifted norm-optimal design over N = {n} samples ({distinct_models} model(s), N×N matrices of f64)"),
        bytes,
        "use the Riccati form (RiccatiNormOptimal; Law.riccati from Python; the workbench's `norm-optimal`), O(N) memory and equal to the lifted solve to 1e-9",
    )
    .map_err(LearnError::Failed)
}

fn factor(t: Mat<f64>, gram: Option<Mat<f64>>, w: &NormOptimalWeights) -> Result<Factored, LearnError> {
    let n = t.nrows();
    let mut m = gram.unwrap_or_else(|| t.transpose() * &t);
    m *= faer::Scale(w.error);
    for i in 0..n {
        m[(i, i)] += w.input + w.change;
    }
    let llt = m.llt(Side::Lower).map_err(|e| {
        LearnError::Failed(format!(
            "norm-optimal matrix w TᵀT + s + r is not positive definite ({e:?}): raise input or change weight"
        ))
    })?;
    Ok(Factored { t, llt })
}

impl LearningFilter for NormOptimal {
    fn name(&self) -> String {
        let w = self.weights;
        format!(
            "norm-optimal (lifted, N = {}): W = {}, S = {}, R = {}",
            self.samples, w.error, w.input, w.change
        )
    }

    fn update(&mut self, u: &Signals, error: &Signals) -> Result<Signals, LearnError> {
        check_layout(self.channels, self.samples, u, error)?;
        let n = self.samples;
        let w = self.weights;
        let mut next = u.clone();
        for g in &self.groups {
            let rows = g.channels.len() * n;
            let stack =
                |s: &Signals| Mat::<f64>::from_fn(rows, 1, |i, _| s.channels()[g.channels[i / n]].values[i % n]);
            let (uk, ek) = (stack(u), stack(error));
            let sys = &g.system;
            let mut y = &sys.t * &uk;
            y += &ek;
            let mut rhs = sys.t.transpose() * &y;
            rhs *= faer::Scale(w.error);
            rhs += faer::Scale(w.change) * &uk;
            sys.llt.solve_in_place(rhs.as_mut());
            for (k, &c) in g.channels.iter().enumerate() {
                let dst = next.values_mut(c);
                for (i, v) in dst.iter_mut().enumerate() {
                    *v = rhs[(k * n + i, 0)];
                }
            }
        }
        Ok(next)
    }
}
