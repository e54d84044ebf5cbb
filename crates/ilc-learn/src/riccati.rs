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
//! Design costs O(N·n³) at most, each update O(N·(nnz + n·m)). With constant weights the sweep
//! turns stationary after its transient, which is all it computes and stores beyond one index
//! per sample; time-varying weights keep N·m·(n + m) numbers.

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
    /// One row of `channels` triples when uniform, else `[t · channels + c]`.
    values: Vec<NormOptimalWeights>,
    uniform: bool,
}

impl WeightProfile {
    /// The same weights at every sample and channel (checked as the lifted law checks them).
    pub fn uniform(weights: NormOptimalWeights, channels: usize, samples: usize) -> Result<Self, LearnError> {
        crate::norm_optimal::check_weights(&weights)?;
        Ok(Self {
            channels,
            samples,
            values: vec![weights; channels],
            uniform: true,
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
            uniform: false,
        })
    }

    /// The weights of channel `c` at sample `t`.
    ///
    /// # Panics
    /// If `c` or `t` is out of range (a caller bug).
    #[track_caller]
    pub fn at(&self, c: usize, t: usize) -> NormOptimalWeights {
        assert!(c < self.channels && t < self.samples, "weight index out of range");
        self.row(t)[c]
    }

    /// The weights of every channel at sample `t`.
    fn row(&self, t: usize) -> &[NormOptimalWeights] {
        if self.uniform {
            &self.values
        } else {
            &self.values[t * self.channels..(t + 1) * self.channels]
        }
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
    pub(crate) fn select(&self, cs: &[usize]) -> Self {
        let rows = if self.uniform { 1 } else { self.samples };
        let values = (0..rows)
            .flat_map(|t| cs.iter().map(move |&c| self.row(t)[c]))
            .collect();
        Self {
            channels: cs.len(),
            samples: self.samples,
            values,
            uniform: self.uniform,
        }
    }
}

/// The non-zero entries of a model matrix: realisations are sparse (a companion block has
/// 2n − 1 of n² entries), and a trial spends most of its time in these products.
#[derive(Debug)]
struct Sparse {
    entries: Vec<(usize, usize, f64)>,
}

impl Sparse {
    fn new(m: &DMatrix<f64>) -> Self {
        let mut entries = Vec::new();
        for i in 0..m.nrows() {
            for j in 0..m.ncols() {
                if m[(i, j)] != 0.0 {
                    entries.push((i, j, m[(i, j)]));
                }
            }
        }
        Self { entries }
    }

    /// `y += M x`.
    fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for &(i, j, v) in &self.entries {
            y[i] += v * x[j];
        }
    }

    /// `y += Mᵀ x`.
    fn tmul_add(&self, x: &[f64], y: &mut [f64]) {
        for &(i, j, v) in &self.entries {
            y[j] += v * x[i];
        }
    }
}

/// The model and its gains, flat and row-major so a trial allocates nothing but its work
/// buffers. Where the weights stay constant the Riccati recursion reaches its stationary
/// solution within a few time constants, so sample `t` points (`slot[t]`) into a short list of
/// distinct gains instead of holding its own: memory O(N) indexes plus the transients.
#[derive(Debug)]
struct Gains {
    n: usize,
    m: usize,
    a: Sparse,
    b: Sparse,
    c: Sparse,
    d: Sparse,
    /// `K`, m×n per distinct gain.
    k: Vec<f64>,
    /// `H⁻¹`, m×m per distinct gain.
    h_inv: Vec<f64>,
    /// The gain of each sample.
    slot: Vec<u32>,
    profile: WeightProfile,
}

/// Relative change of `P` per step below which the sweep is stationary (a few ulps: the gains
/// kept are those the full sweep would compute, to rounding).
const STATIONARY: f64 = 8.0 * f64::EPSILON;

fn flat(m: &DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(m.len());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            v.push(m[(i, j)]);
        }
    }
    v
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Gains {
    /// The backward Riccati sweep.
    fn design(model: &StateSpace, profile: WeightProfile) -> Result<Self, LearnError> {
        let (n, m) = (model.states(), model.inputs());
        let (a, b, c, d) = (model.a(), model.b(), model.c(), model.d());
        let samples = profile.samples;
        let (mut k, mut h_inv) = (Vec::new(), Vec::new());
        let mut slot = vec![0u32; samples];
        let mut p = DMatrix::<f64>::zeros(n, n);
        let mut stationary = false;
        for t in (0..samples).rev() {
            let same_weights = t + 1 < samples && profile.row(t) == profile.row(t + 1);
            if stationary && same_weights {
                slot[t] = slot[t + 1];
                continue;
            }
            let diag = |f: fn(&NormOptimalWeights) -> f64| {
                DMatrix::from_fn(m, m, |i, j| if i == j { f(&profile.row(t)[i]) } else { 0.0 })
            };
            let w = diag(|w| w.error);
            let sr = diag(|w| w.input + w.change);
            let pb = &p * b;
            let h = d.transpose() * &w * d + sr + b.transpose() * &pb;
            let mm = c.transpose() * &w * d + a.transpose() * &pb;
            let chol = nalgebra::Cholesky::new(h).ok_or_else(|| {
                LearnError::Failed(format!(
                    "norm-optimal (Riccati): the step matrix DᵀWD + S + R + BᵀPB is not positive definite at sample {t}: raise the input or change weight"
                ))
            })?;
            let hi = chol.inverse();
            let kt = &hi * mm.transpose();
            let mut next = c.transpose() * &w * c + a.transpose() * &p * a - &mm * &kt;
            // Rounding breaks the symmetry of P a little every step; it would grow over 10⁵ steps.
            next = (&next + next.transpose()) * 0.5;
            let change = (&next - &p).amax();
            stationary = same_weights && change <= STATIONARY * next.amax();
            p = next;
            slot[t] = u32::try_from(h_inv.len() / (m * m))
                .map_err(|_| LearnError::Failed("norm-optimal (Riccati): more than 2³² distinct gains".into()))?;
            k.extend_from_slice(&flat(&kt));
            h_inv.extend_from_slice(&flat(&hi));
        }
        Ok(Self {
            n,
            m,
            a: Sparse::new(a),
            b: Sparse::new(b),
            c: Sparse::new(c),
            d: Sparse::new(d),
            k,
            h_inv,
            slot,
            profile,
        })
    }

    /// Heap bytes of the gains and their index.
    fn bytes(&self) -> usize {
        8 * (self.k.len() + self.h_inv.len()) + 4 * self.slot.len()
    }

    /// One trial: `u_{k+1}` of this group's channels from `u_k` and `ε_k`, each `[channel][t]`,
    /// written to `out`.
    fn update(&self, u: &[&[f64]], e: &[&[f64]], out: &mut [&mut [f64]]) {
        let (n, m) = (self.n, self.m);
        let samples = self.profile.samples;
        // H_t⁻¹ s_t per sample: all the forward pass needs from the backward one.
        let mut g = vec![0.0; samples * m];
        let (mut xi, mut xi_next) = (vec![0.0; n], vec![0.0; n]);
        let (mut s, mut we) = (vec![0.0; m], vec![0.0; m]);
        for t in (0..samples).rev() {
            let w = self.profile.row(t);
            let at = self.slot[t] as usize;
            for i in 0..m {
                we[i] = w[i].error * e[i][t];
                s[i] = -w[i].input * u[i][t];
            }
            // s = DᵀWε − S u + Bᵀξ
            self.d.tmul_add(&we, &mut s);
            self.b.tmul_add(&xi, &mut s);
            let hi = &self.h_inv[at * m * m..(at + 1) * m * m];
            let gt = &mut g[t * m..(t + 1) * m];
            for (i, gi) in gt.iter_mut().enumerate() {
                *gi = dot(&hi[i * m..(i + 1) * m], &s);
            }
            // ξ_t = Aᵀξ + CᵀWε − Kᵀ s
            xi_next.fill(0.0);
            self.a.tmul_add(&xi, &mut xi_next);
            self.c.tmul_add(&we, &mut xi_next);
            let kt = &self.k[at * m * n..(at + 1) * m * n];
            for (row, &si) in kt.chunks_exact(n.max(1)).zip(&s) {
                for (x, &kij) in xi_next.iter_mut().zip(row) {
                    *x -= kij * si;
                }
            }
            std::mem::swap(&mut xi, &mut xi_next);
        }
        let (mut x, mut x_next) = (vec![0.0; n], vec![0.0; n]);
        let mut v = vec![0.0; m];
        for t in 0..samples {
            let at = self.slot[t] as usize;
            let kt = &self.k[at * m * n..(at + 1) * m * n];
            for i in 0..m {
                v[i] = g[t * m + i] - dot(&kt[i * n..(i + 1) * n], &x);
                out[i][t] = u[i][t] + v[i];
            }
            x_next.fill(0.0);
            self.a.mul_add(&x, &mut x_next);
            self.b.mul_add(&v, &mut x_next);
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

    /// Distinct gain designs (channels with equal models and weights share one).
    pub fn designs(&self) -> usize {
        self.distinct().len()
    }

    /// Heap bytes held by the gains of all designs.
    pub fn gain_bytes(&self) -> usize {
        self.distinct().iter().map(|g| g.bytes()).sum()
    }

    fn distinct(&self) -> Vec<&Gains> {
        let mut seen: Vec<&Gains> = Vec::new();
        for g in &self.groups {
            if !seen.iter().any(|s| std::ptr::eq(*s, &*g.gains)) {
                seen.push(&g.gains);
            }
        }
        seen
    }
}

fn state_space(model: &TransferOperator) -> Result<StateSpace, LearnError> {
    StateSpace::from_operator(model).map_err(|e| LearnError::Failed(format!("norm-optimal (Riccati): {e}")))
}

impl LearningFilter for RiccatiNormOptimal {
    fn name(&self) -> String {
        let first = &self.groups[0].gains.profile;
        let uniform = self
            .groups
            .iter()
            .all(|g| g.gains.profile.uniform && g.gains.profile.values.iter().all(|v| *v == first.values[0]));
        if uniform {
            let w = first.values[0];
            format!(
                "norm-optimal (Riccati, {}, N = {}): W = {}, S = {}, R = {}",
                self.label, self.samples, w.error, w.input, w.change
            )
        } else {
            format!(
                "norm-optimal (Riccati, {}, N = {}): time-varying weights",
                self.label, self.samples
            )
        }
    }

    fn update(&mut self, u: &Signals, error: &Signals) -> Result<Signals, LearnError> {
        crate::norm_optimal::check_layout(self.channels, self.samples, u, error)?;
        let mut outs: Vec<Vec<f64>> = vec![Vec::new(); self.channels];
        for g in &self.groups {
            fn pick<'a>(s: &'a Signals, cs: &[usize]) -> Vec<&'a [f64]> {
                cs.iter().map(|&c| s.channels()[c].values.as_slice()).collect()
            }
            let mut mine: Vec<Vec<f64>> = vec![vec![0.0; self.samples]; g.channels.len()];
            {
                let mut views: Vec<&mut [f64]> = mine.iter_mut().map(Vec::as_mut_slice).collect();
                g.gains
                    .update(&pick(u, &g.channels), &pick(error, &g.channels), &mut views);
            }
            for (&c, values) in g.channels.iter().zip(mine) {
                outs[c] = values;
            }
        }
        crate::norm_optimal::signals_like(u, outs)
    }
}
