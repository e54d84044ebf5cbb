//! Norm-optimal ILC in O(N): the lifted optimum computed on a state-space model by a backward
//! Riccati sweep (once per design) and a backward–forward pass per trial (Amann, Owens & Rogers
//! 1996; Owens 2016).
//!
//! The update minimises, over `v = u_{k+1} − u_k` and the model `x[t+1] = A x + B v`,
//! `ε_{k+1}[t] = ε_k[t] − (C x + D v)[t]` from rest,
//!
//! `J = Σ_t ‖ε_{k+1}[t]‖²_{W_t} + ‖u_k[t] + v[t]‖²_{S_t} + ‖v[t]‖²_{R_t}`,
//!
//! exactly the cost [`crate::NormOptimal`] minimises with lifted matrices. With the value
//! function `V_t(x) = xᵀ P_t x − 2 ξ_tᵀ x + c`, `H_t = DᵀW_tD + S_t + R_t + BᵀP_{t+1}B`,
//! `M_t = CᵀW_tD + AᵀP_{t+1}B` and `K_t = H_t⁻¹ M_tᵀ`:
//!
//! - design (data-free): `P_t = CᵀW_tC + AᵀP_{t+1}A − M_t K_t`, `P_N = 0`;
//! - trial, backward: `s_t = DᵀW_tε_k[t] − S_t u_k[t] + Bᵀξ_{t+1}`,
//!   `ξ_t = CᵀW_tε_k[t] + Aᵀξ_{t+1} − K_tᵀ s_t`, `ξ_N = 0`;
//! - trial, forward: `v[t] = H_t⁻¹ s_t − K_t x[t]`, `x[t+1] = A x[t] + B v[t]`, `x[0] = 0`.
//!
//! Design costs O(N·n³), each update O(N·(n² + n·m)), and the gains take N·m·(n + m) numbers.

use crate::NormOptimalWeights;
use ilc_core::{LearnError, LearningFilter, Signals};
use ilc_dsp::{StateSpace, TransferOperator};
use nalgebra::DMatrix;
use std::sync::Arc;

/// Per-sample, per-channel weights of the norm-optimal cost: `W_t`, `S_t`, `R_t` diagonal.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightProfile {
    channels: usize,
    samples: usize,
    /// `[t · channels + c]`, one triple per sample and channel.
    values: Vec<NormOptimalWeights>,
}

impl WeightProfile {
    /// The same weights at every sample and channel (checked as the lifted law checks them).
    pub fn uniform(weights: NormOptimalWeights, channels: usize, samples: usize) -> Result<Self, LearnError> {
        crate::norm_optimal::check_weights(&weights)?;
        Ok(Self {
            channels,
            samples,
            values: vec![weights; channels * samples],
        })
    }

    /// Time-varying weights `f(channel, t)`; each must be finite and ≥ 0 (an error weight of 0
    /// ignores that sample, e.g. the first samples of a delayed plant).
    pub fn from_fn(
        channels: usize,
        samples: usize,
        mut f: impl FnMut(usize, usize) -> NormOptimalWeights,
    ) -> Result<Self, LearnError> {
        let mut values = Vec::with_capacity(channels * samples);
        for t in 0..samples {
            for c in 0..channels {
                let w = f(c, t);
                for (key, v) in [("error", w.error), ("input", w.input), ("change", w.change)] {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(LearnError::Failed(format!(
                            "weights.{key}: {v} at channel {c}, sample {t} must be finite and >= 0"
                        )));
                    }
                }
                values.push(w);
            }
        }
        Ok(Self {
            channels,
            samples,
            values,
        })
    }

    /// The weights of channel `c` at sample `t`.
    ///
    /// # Panics
    /// If `c` or `t` is out of range (a caller bug).
    #[track_caller]
    pub fn at(&self, c: usize, t: usize) -> NormOptimalWeights {
        assert!(c < self.channels && t < self.samples, "weight index out of range");
        self.values[t * self.channels + c]
    }

    /// Channels.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Samples.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The profile of the channels `cs` only, in that order.
    fn select(&self, cs: &[usize]) -> Self {
        let values = (0..self.samples)
            .flat_map(|t| cs.iter().map(move |&c| (t, c)))
            .map(|(t, c)| self.at(c, t))
            .collect();
        Self {
            channels: cs.len(),
            samples: self.samples,
            values,
        }
    }
}

/// The model and its time-varying gains, flat and row-major so a trial allocates nothing but
/// its output.
#[derive(Debug)]
struct Gains {
    n: usize,
    m: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
    /// `K_t`, m×n per sample.
    k: Vec<f64>,
    /// `H_t⁻¹`, m×m per sample.
    h_inv: Vec<f64>,
    profile: WeightProfile,
}

fn flat(m: &DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.len());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

impl Gains {
    /// The backward Riccati sweep.
    fn design(model: &StateSpace, profile: WeightProfile) -> Result<Self, LearnError> {
        let (n, m) = (model.states(), model.inputs());
        let (a, b, c, d) = (model.a(), model.b(), model.c(), model.d());
        let samples = profile.samples;
        let mut k = vec![0.0; samples * m * n];
        let mut h_inv = vec![0.0; samples * m * m];
        let mut p = DMatrix::<f64>::zeros(n, n);
        for t in (0..samples).rev() {
            let diag = |f: fn(&NormOptimalWeights) -> f64| {
                DMatrix::from_fn(m, m, |i, j| if i == j { f(&profile.at(i, t)) } else { 0.0 })
            };
            let w = diag(|w| w.error);
            let sr = diag(|w| w.input + w.change);
            let pb = &p * b;
            let h = d.transpose() * &w * d + sr + b.transpose() * &pb;
            let mm = c.transpose() * &w * d + a.transpose() * &pb;
            let chol = nalgebra::Cholesky::new(h.clone()).ok_or_else(|| {
                LearnError::Failed(format!(
                    "norm-optimal (Riccati): the step matrix DᵀWD + S + R + BᵀPB is not positive definite at sample {t}: raise the input or change weight"
                ))
            })?;
            let hi = chol.inverse();
            let kt = &hi * mm.transpose();
            p = c.transpose() * &w * c + a.transpose() * &p * a - &mm * &kt;
            // Rounding breaks the symmetry of P a little every step; it would grow over 10⁵ steps.
            p = (&p + p.transpose()) * 0.5;
            k[t * m * n..(t + 1) * m * n].copy_from_slice(&flat(&kt));
            h_inv[t * m * m..(t + 1) * m * m].copy_from_slice(&flat(&hi));
        }
        Ok(Self {
            n,
            m,
            a: flat(a),
            b: flat(b),
            c: flat(c),
            d: flat(d),
            k,
            h_inv,
            profile,
        })
    }

    /// One trial: `u_{k+1}` of this group's channels from `u_k` and `ε_k`, each `[channel][t]`,
    /// written to `out`. `g` (N·m) and `xi`, `x`, `s`, `tmp` (n or m) are work buffers.
    fn update(&self, u: &[&[f64]], e: &[&[f64]], out: &mut [&mut [f64]]) {
        let (n, m) = (self.n, self.m);
        let samples = self.profile.samples;
        let mut g = vec![0.0; samples * m];
        let mut xi = vec![0.0; n];
        let mut xi_next = vec![0.0; n];
        let mut s = vec![0.0; m];
        let mut we = vec![0.0; m];
        for t in (0..samples).rev() {
            for i in 0..m {
                let w = self.profile.values[t * m + i];
                we[i] = w.error * e[i][t];
                s[i] = -w.input * u[i][t];
            }
            // s = DᵀWε − S u + Bᵀξ
            for (j, sj) in s.iter_mut().enumerate() {
                let mut acc = 0.0;
                for i in 0..m {
                    acc += self.d[i * m + j] * we[i];
                }
                for i in 0..n {
                    acc += self.b[i * m + j] * xi[i];
                }
                *sj += acc;
            }
            let hi = &self.h_inv[t * m * m..(t + 1) * m * m];
            for i in 0..m {
                g[t * m + i] = (0..m).map(|j| hi[i * m + j] * s[j]).sum();
            }
            // ξ_t = CᵀWε + Aᵀξ − Kᵀ s
            let kt = &self.k[t * m * n..(t + 1) * m * n];
            for (j, out) in xi_next.iter_mut().enumerate() {
                let mut acc = 0.0;
                for i in 0..m {
                    acc += self.c[i * n + j] * we[i] - kt[i * n + j] * s[i];
                }
                for i in 0..n {
                    acc += self.a[i * n + j] * xi[i];
                }
                *out = acc;
            }
            std::mem::swap(&mut xi, &mut xi_next);
        }
        let (mut x, mut x_next) = (vec![0.0; n], vec![0.0; n]);
        let mut v = vec![0.0; m];
        for t in 0..samples {
            let kt = &self.k[t * m * n..(t + 1) * m * n];
            for i in 0..m {
                let kx: f64 = (0..n).map(|j| kt[i * n + j] * x[j]).sum();
                v[i] = g[t * m + i] - kx;
                out[i][t] = u[i][t] + v[i];
            }
            for (i, xn) in x_next.iter_mut().enumerate() {
                let ax: f64 = (0..n).map(|j| self.a[i * n + j] * x[j]).sum();
                let bv: f64 = (0..m).map(|j| self.b[i * m + j] * v[j]).sum();
                *xn = ax + bv;
            }
            std::mem::swap(&mut x, &mut x_next);
        }
    }
}

#[derive(Debug, Clone)]
struct Group {
    channels: Vec<usize>,
    gains: Arc<Gains>,
}

/// Norm-optimal ILC by Riccati: the optimum of [`crate::NormOptimal`] in O(N) time and memory,
/// with time-varying weights ([`WeightProfile`]). Channels are decoupled (one SISO model each,
/// [`RiccatiNormOptimal::per_channel`]) or coupled through one MIMO state-space model
/// ([`RiccatiNormOptimal::mimo`]). With `S = 0` the error on the model decreases monotonically
/// in the W-norm: `v = 0` is always a candidate.
#[derive(Debug, Clone)]
pub struct RiccatiNormOptimal {
    groups: Vec<Group>,
    channels: usize,
    samples: usize,
    label: String,
}

impl RiccatiNormOptimal {
    /// Decoupled channels: channel i learns through its own causal SISO model `models[i]`
    /// (delays included) over the profile's samples. Channels with identical models and weights
    /// share one set of gains.
    pub fn per_channel(models: &[TransferOperator], profile: &WeightProfile) -> Result<Self, LearnError> {
        if profile.channels != models.len() {
            return Err(LearnError::Failed(format!(
                "{} models for a weight profile of {} channels",
                models.len(),
                profile.channels
            )));
        }
        let mut groups: Vec<Group> = Vec::with_capacity(models.len());
        for (i, model) in models.iter().enumerate() {
            let mine = profile.select(&[i]);
            let shared = (0..i)
                .find(|&j| models[j] == *model && groups[j].gains.profile == mine)
                .map(|j| groups[j].gains.clone());
            let gains = match shared {
                Some(g) => g,
                None => Arc::new(Gains::design(&state_space(model)?, mine)?),
            };
            groups.push(Group {
                channels: vec![i],
                gains,
            });
        }
        Ok(Self {
            groups,
            channels: models.len(),
            samples: profile.samples,
            label: "per channel".into(),
        })
    }

    /// Coupled channels through one MIMO model with as many inputs as outputs (input j and
    /// error j are channel j), e.g. [`StateSpace::from_blocks`].
    pub fn mimo(model: &StateSpace, profile: &WeightProfile) -> Result<Self, LearnError> {
        let c = model.inputs();
        if model.outputs() != c || profile.channels != c {
            return Err(LearnError::Failed(format!(
                "a MIMO norm-optimal law needs as many inputs as outputs as weighted channels, got {} inputs, {} outputs, {} channels",
                c,
                model.outputs(),
                profile.channels
            )));
        }
        Ok(Self {
            groups: vec![Group {
                channels: (0..c).collect(),
                gains: Arc::new(Gains::design(model, profile.clone())?),
            }],
            channels: c,
            samples: profile.samples,
            label: format!("coupled, {} states", model.states()),
        })
    }

    /// Samples per channel the law was built for.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Numbers held by the gains (for memory accounting): Σ N·m·(n + m) over distinct groups.
    pub fn gain_len(&self) -> usize {
        let mut seen: Vec<*const Gains> = Vec::new();
        let mut total = 0;
        for g in &self.groups {
            let p = Arc::as_ptr(&g.gains);
            if !seen.contains(&p) {
                seen.push(p);
                total += g.gains.k.len() + g.gains.h_inv.len();
            }
        }
        total
    }
}

fn state_space(model: &TransferOperator) -> Result<StateSpace, LearnError> {
    StateSpace::from_operator(model).map_err(|e| LearnError::Failed(format!("norm-optimal (Riccati): {e}")))
}

impl LearningFilter for RiccatiNormOptimal {
    fn name(&self) -> String {
        let w = self.groups[0].gains.profile.values.first().copied();
        let uniform = self
            .groups
            .iter()
            .all(|g| g.gains.profile.values.iter().all(|v| Some(*v) == w));
        match (w, uniform) {
            (Some(w), true) => format!(
                "norm-optimal (Riccati, {}, N = {}): W = {}, S = {}, R = {}",
                self.label, self.samples, w.error, w.input, w.change
            ),
            _ => format!(
                "norm-optimal (Riccati, {}, N = {}): time-varying weights",
                self.label, self.samples
            ),
        }
    }

    fn update(&mut self, u: &Signals, error: &Signals) -> Result<Signals, LearnError> {
        u.check_same_layout(error)?;
        if u.channels().len() != self.channels || u.len() != self.samples {
            return Err(LearnError::Failed(format!(
                "norm-optimal law built for {} channels × {} samples, got {} × {}",
                self.channels,
                self.samples,
                u.channels().len(),
                u.len()
            )));
        }
        let mut next = u.clone();
        for g in &self.groups {
            let us: Vec<&[f64]> = g.channels.iter().map(|&c| u.channels()[c].values.as_slice()).collect();
            let es: Vec<&[f64]> = g
                .channels
                .iter()
                .map(|&c| error.channels()[c].values.as_slice())
                .collect();
            let mut outs: Vec<Vec<f64>> = vec![vec![0.0; self.samples]; g.channels.len()];
            {
                let mut views: Vec<&mut [f64]> = outs.iter_mut().map(Vec::as_mut_slice).collect();
                g.gains.update(&us, &es, &mut views);
            }
            for (&c, values) in g.channels.iter().zip(outs) {
                next.values_mut(c).copy_from_slice(&values);
            }
        }
        Ok(next)
    }
}
