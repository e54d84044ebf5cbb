//! Constrained norm-optimal ILC: the cost of [`crate::RiccatiNormOptimal`] minimised subject to
//! the engine's input limits, `|u_{k+1}[t]| ≤ max_abs` and `|u_{k+1}[t] − u_{k+1}[t−1]| ≤ max_step`
//! with `u[−1] = 0` ([`InputLimits`]), as a sparse convex QP solved by Clarabel's interior-point
//! method. The limits hold inside the optimisation: nothing is clamped afterwards, so the
//! engine's own limit pass finds nothing to change.
//!
//! The QP keeps the state-space model as equality constraints instead of forming the lifted
//! N×N matrix (Amann, Owens & Rogers 1996 in the constrained form of Chu & Owens 2010): per
//! sample `t` the variables are `v_t = u_{k+1}[t] − u_k[t]` (m), the predicted error `e_t` (p)
//! and the next state `x_{t+1}` (n), with (a SISO model's delay `d` kept out of the states)
//!
//! - `x_{t+1} = A x_t + B v_{t−d}`, `x_0 = 0`, `v_{<0} = 0`;
//! - `e_t = ε_k[t] − C x_t − D v_{t−d}`;
//! - minimise `Σ_t ‖e_t‖²_{W_t} + ‖u_k[t] + v_t‖²_{S_t} + ‖v_t‖²_{R_t}`.
//!
//! A model whose canonical powers `A^k` grow enters in contractive coordinates (`‖A‖₂ < 1`,
//! [`StateSpace::contractive`]) so the constraints stay well conditioned over any horizon. The
//! KKT matrix is banded after ordering, so one interior-point step costs O(N·(n + m)³) and
//! memory is linear in N. When the unconstrained optimum already respects every limit it is the
//! constrained optimum too (the problem is convex), so an update first runs the O(N) Riccati
//! law and solves the QP only for the channels (or the coupled model) where that optimum leaves
//! a limit.

use crate::{RiccatiNormOptimal, WeightProfile};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use ilc_core::{InputLimits, LearnError, LearningFilter, Signals};
use ilc_dsp::{StateSpace, TransferOperator};

/// Relative margin by which the QP tightens each limit, so that the interior-point solution,
/// accurate to its tolerances, lands inside the user's limit rather than on it ± rounding
/// (1.2 nm on a 12 mm limit).
const MARGIN: f64 = 1e-7;

/// Interior-point tolerances (gap and feasibility, on data scaled to O(1)): below the margin.
const TOLERANCE: f64 = 1e-9;

/// What the solver may still call a solution when it stalls just short of [`TOLERANCE`].
const REDUCED_TOLERANCE: f64 = 1e-8;

/// One QP: a model over some channels, its weights, and the fixed sparse matrices.
#[derive(Debug, Clone)]
struct Program {
    channels: Vec<usize>,
    model: StateSpace,
    profile: WeightProfile,
    /// `½ zᵀ P z` (upper triangle; diagonal here).
    p: CscMatrix<f64>,
    /// Equalities then inequalities, `A z + s = b`.
    a: CscMatrix<f64>,
    cones: Vec<SupportedConeT<f64>>,
    /// Inequality rows: (channel within the group, sample, kind).
    rows: Vec<(usize, usize, Row)>,
}

/// Which limit an inequality row carries.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Row {
    AbsUpper,
    AbsLower,
    StepUpper,
    StepLower,
}

/// Norm-optimal ILC with the input limits inside the optimisation: `u_{k+1}` minimises the cost
/// of [`RiccatiNormOptimal`] subject to `|u_{k+1}[t]| ≤ max_abs` and
/// `|u_{k+1}[t] − u_{k+1}[t−1]| ≤ max_step` (`u[−1] = 0`), the limits of [`InputLimits`].
///
/// Each update first computes the free optimum by Riccati (O(N)); if it respects every limit it
/// is the answer (the problem is convex). Otherwise a sparse QP on the state-space model — the
/// input change, predicted error and state of every sample as variables, the dynamics as
/// equality rows — is solved by Clarabel's interior-point method, with memory linear in N and
/// tens of iterations of one sparse factorisation each (54–68 per QP in
/// `examples/optimal_ilc_scaling`). The QP keeps a relative margin of 10⁻⁷
/// inside each limit and checks its answer against the limits; with `S = 0` and a feasible
/// `u_k` the error on the model never grows (`u_{k+1} = u_k` is a candidate).
#[derive(Debug, Clone)]
pub struct ConstrainedNormOptimal {
    unconstrained: RiccatiNormOptimal,
    programs: Vec<Program>,
    limits: InputLimits,
    channels: usize,
    samples: usize,
    /// QPs solved in the last update (0: the unconstrained optimum was feasible).
    last_solved: usize,
    /// Interior-point iterations of the last update, summed over its QPs.
    last_iterations: u32,
}

impl ConstrainedNormOptimal {
    /// Decoupled channels, one causal SISO model each, under the same limits on every channel.
    pub fn per_channel(
        models: &[TransferOperator],
        profile: &WeightProfile,
        limits: &InputLimits,
    ) -> Result<Self, LearnError> {
        check_limits(limits)?;
        // Refuses advances (no causal realisation), so every shift below is a delay.
        let unconstrained = RiccatiNormOptimal::per_channel(models, profile)?;
        let programs = models
            .iter()
            .enumerate()
            .map(|(i, op)| {
                // The delay stays out of the states: v_{t−d} drives the model directly, so the
                // five delay states of eq. 20 cost no variables and no KKT rows.
                let fail = |e: ilc_dsp::DspError| LearnError::Failed(format!("constrained norm-optimal: {e}"));
                let delay = op.shift().unsigned_abs() as usize;
                let undelayed = TransferOperator::new(op.b(), op.a(), 0).map_err(fail)?;
                let model = StateSpace::from_operator(&undelayed).map_err(fail)?;
                Program::new(vec![i], well_conditioned(model), delay, profile.select(&[i]), limits)
            })
            .collect::<Result<_, _>>()?;
        Self::assemble(unconstrained, programs, limits, profile)
    }

    /// Coupled channels through one MIMO model (as [`RiccatiNormOptimal::mimo`]).
    pub fn mimo(model: &StateSpace, profile: &WeightProfile, limits: &InputLimits) -> Result<Self, LearnError> {
        check_limits(limits)?;
        let unconstrained = RiccatiNormOptimal::mimo(model, profile)?;
        let program = Program::new(
            (0..model.inputs()).collect(),
            well_conditioned(model.clone()),
            0,
            profile.clone(),
            limits,
        )?;
        Self::assemble(unconstrained, vec![program], limits, profile)
    }

    fn assemble(
        unconstrained: RiccatiNormOptimal,
        programs: Vec<Program>,
        limits: &InputLimits,
        profile: &WeightProfile,
    ) -> Result<Self, LearnError> {
        Ok(Self {
            unconstrained,
            programs,
            limits: limits.clone(),
            channels: profile.channels(),
            samples: profile.samples(),
            last_solved: 0,
            last_iterations: 0,
        })
    }

    /// The limits the law optimises under.
    pub fn limits(&self) -> &InputLimits {
        &self.limits
    }

    /// QPs solved by the last update: 0 when the unconstrained optimum respected every limit.
    pub fn last_qps(&self) -> usize {
        self.last_solved
    }

    /// Interior-point iterations of the last update, summed over its QPs.
    pub fn last_iterations(&self) -> u32 {
        self.last_iterations
    }

    /// The constrained optimum through the QP for every channel group, without first trying the
    /// unconstrained optimum: what [`LearningFilter::update`] returns to the solver's tolerance,
    /// for checks and benchmarks of the QP itself.
    pub fn solve_qp(&mut self, u: &Signals, error: &Signals) -> Result<Signals, LearnError> {
        crate::norm_optimal::check_layout(self.channels, self.samples, u, error)?;
        check_finite(u, error)?;
        let mut out: Vec<Vec<f64>> = u.channels().iter().map(|c| c.values.clone()).collect();
        self.last_solved = 0;
        self.last_iterations = 0;
        for prog in &self.programs {
            self.last_iterations += prog.solve(&self.limits, u, error, &mut out)?;
            self.last_solved += 1;
        }
        crate::norm_optimal::signals_like(u, out)
    }
}

/// Refuses limits the law cannot optimise under, naming the key.
fn check_limits(limits: &InputLimits) -> Result<(), LearnError> {
    if let Some((key, v)) = limits.invalid() {
        return Err(LearnError::Failed(format!("limits.{key} = {v} must be finite and > 0")));
    }
    if !limits.any() {
        return Err(LearnError::Failed(
            "constrained norm-optimal needs limits.max_abs or limits.max_step (without limits use norm-optimal)".into(),
        ));
    }
    Ok(())
}

/// Largest `‖A^k‖` (Frobenius, k ≤ 10⁴) of a realisation, stopping once the powers decay
/// below 10⁻³ of the largest seen.
fn power_growth(a: &nalgebra::DMatrix<f64>) -> f64 {
    let mut ak = a.clone();
    let mut worst = 0.0f64;
    for _ in 0..10_000 {
        let size = ak.norm();
        worst = worst.max(size);
        if !size.is_finite() || size < 1e-3 * worst {
            break;
        }
        ak = a * &ak;
    }
    worst
}

/// A realisation the QP can solve accurately and fast. The QP carries the dynamics as
/// constraints, and a canonical realisation whose `A^k` grows by 10⁵ over the trial (an
/// identified flexible axis with clustered poles) stalls the interior-point method at a
/// residual of 10⁻⁸; contractive coordinates ([`StateSpace::contractive`]) cure that but make
/// `A` dense, which doubles the KKT fill. So the sparse canonical form stays where its powers
/// stay small, and an unstable model, having no contractive coordinates, keeps its own.
fn well_conditioned(model: StateSpace) -> StateSpace {
    if power_growth(model.a()) <= 10.0 * (model.states().max(1) as f64).sqrt() {
        return model;
    }
    model.contractive().unwrap_or(model)
}

/// A NaN would pass every limit comparison unnoticed; refuse it by name instead.
fn check_finite(u: &Signals, error: &Signals) -> Result<(), LearnError> {
    for (what, s) in [("u", u), ("error", error)] {
        for c in s.channels() {
            if let Some(t) = c.values.iter().position(|v| !v.is_finite()) {
                return Err(LearnError::Failed(format!(
                    "constrained norm-optimal: {what} of channel {} is {} at sample {t}",
                    c.name, c.values[t]
                )));
            }
        }
    }
    Ok(())
}

impl LearningFilter for ConstrainedNormOptimal {
    fn name(&self) -> String {
        let mut limits = Vec::new();
        if let Some(m) = self.limits.max_abs {
            limits.push(format!("|u| ≤ {m}"));
        }
        if let Some(d) = self.limits.max_step {
            limits.push(format!("|Δu| ≤ {d}"));
        }
        let base = self.unconstrained.name();
        let base = base.strip_prefix("norm-optimal (Riccati, ").unwrap_or(&base);
        format!("constrained norm-optimal (QP, Clarabel, {base}; {}", limits.join(", "))
    }

    fn update(&mut self, u: &Signals, error: &Signals) -> Result<Signals, LearnError> {
        crate::norm_optimal::check_layout(self.channels, self.samples, u, error)?;
        check_finite(u, error)?;
        let free = self.unconstrained.update(u, error)?;
        let mut out: Vec<Vec<f64>> = free.channels().iter().map(|c| c.values.clone()).collect();
        self.last_solved = 0;
        self.last_iterations = 0;
        for prog in &self.programs {
            if prog
                .channels
                .iter()
                .any(|&c| self.limits.first_violation(&out[c]).is_some())
            {
                self.last_iterations += prog.solve(&self.limits, u, error, &mut out)?;
                self.last_solved += 1;
            }
        }
        crate::norm_optimal::signals_like(u, out)
    }
}

/// Compressed-column matrix from triplets, duplicates summed (Clarabel's own builder).
fn csc(rows: usize, cols: usize, t: Vec<(usize, usize, f64)>) -> CscMatrix<f64> {
    let (i, rest): (Vec<usize>, Vec<(usize, f64)>) = t.into_iter().map(|(i, j, v)| (i, (j, v))).unzip();
    let (j, v): (Vec<usize>, Vec<f64>) = rest.into_iter().unzip();
    CscMatrix::new_from_triplets(rows, cols, i, j, v)
}

impl Program {
    /// The fixed part of the QP; `q` and `b` follow each trial's `u_k`, `ε_k`. `v_{t−delay}`
    /// drives the model at sample t.
    fn new(
        channels: Vec<usize>,
        model: StateSpace,
        delay: usize,
        profile: WeightProfile,
        limits: &InputLimits,
    ) -> Result<Self, LearnError> {
        let (n, m, p) = (model.states(), model.inputs(), model.outputs());
        let samples = profile.samples();
        let width = m + p + n;
        let v = |t: usize, i: usize| t * width + i;
        let e = |t: usize, i: usize| t * width + m + i;
        // x_{t+1} lives in block t; x_t in block t − 1.
        let x_next = |t: usize, i: usize| t * width + m + p + i;

        let mut pt = Vec::with_capacity(samples * (m + p));
        for t in 0..samples {
            for c in 0..m {
                let w = profile.at(c, t);
                pt.push((v(t, c), v(t, c), 2.0 * (w.input + w.change)));
            }
            for c in 0..p {
                pt.push((e(t, c), e(t, c), 2.0 * profile.at(c, t).error));
            }
        }

        let (am, bm, cm, dm) = (model.a(), model.b(), model.c(), model.d());
        let mut at = Vec::new();
        let mut row = 0;
        for t in 0..samples {
            // x_{t+1} − A x_t − B v_t = 0
            for i in 0..n {
                at.push((row, x_next(t, i), 1.0));
                for j in 0..n {
                    if t > 0 && am[(i, j)] != 0.0 {
                        at.push((row, x_next(t - 1, j), -am[(i, j)]));
                    }
                }
                for j in 0..m {
                    if t >= delay && bm[(i, j)] != 0.0 {
                        at.push((row, v(t - delay, j), -bm[(i, j)]));
                    }
                }
                row += 1;
            }
            // e_t + C x_t + D v_t = ε_k[t]
            for i in 0..p {
                at.push((row, e(t, i), 1.0));
                for j in 0..n {
                    if t > 0 && cm[(i, j)] != 0.0 {
                        at.push((row, x_next(t - 1, j), cm[(i, j)]));
                    }
                }
                for j in 0..m {
                    if t >= delay && dm[(i, j)] != 0.0 {
                        at.push((row, v(t - delay, j), dm[(i, j)]));
                    }
                }
                row += 1;
            }
        }
        let equalities = row;
        let mut rows = Vec::new();
        for t in 0..samples {
            for c in 0..m {
                if limits.max_abs.is_some() {
                    at.push((row, v(t, c), 1.0));
                    at.push((row + 1, v(t, c), -1.0));
                    rows.push((c, t, Row::AbsUpper));
                    rows.push((c, t, Row::AbsLower));
                    row += 2;
                }
                if limits.max_step.is_some() {
                    at.push((row, v(t, c), 1.0));
                    at.push((row + 1, v(t, c), -1.0));
                    if t > 0 {
                        at.push((row, v(t - 1, c), -1.0));
                        at.push((row + 1, v(t - 1, c), 1.0));
                    }
                    rows.push((c, t, Row::StepUpper));
                    rows.push((c, t, Row::StepLower));
                    row += 2;
                }
            }
        }
        let vars = samples * width;
        let mut cones = vec![SupportedConeT::ZeroConeT(equalities)];
        if row > equalities {
            cones.push(SupportedConeT::NonnegativeConeT(row - equalities));
        }
        Ok(Self {
            channels,
            p: csc(vars, vars, pt),
            a: csc(row, vars, at),
            cones,
            rows,
            model,
            profile,
        })
    }

    fn settings() -> DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .tol_gap_abs(TOLERANCE)
            .tol_gap_rel(TOLERANCE)
            .tol_feas(TOLERANCE)
            .reduced_tol_gap_abs(REDUCED_TOLERANCE)
            .reduced_tol_gap_rel(REDUCED_TOLERANCE)
            .reduced_tol_feas(REDUCED_TOLERANCE)
            // Limits binding over long stretches take this method 50–70 iterations per QP in
            // examples/optimal_ilc_scaling; 200 leaves room for harder data.
            .max_iter(200)
            // The data are scaled to O(1) already; Clarabel's own equilibration on top of that
            // cost 2–3× the iterations (and failed to converge within 100) on the benches and
            // the Gantry-Tau case 2, measured.
            .equilibrate_enable(false)
            .build()
            .expect("constant solver settings are valid")
    }

    /// Solves this group's QP for `u_{k+1}`, written into `out[channel]`; returns the
    /// interior-point iterations.
    fn solve(
        &self,
        limits: &InputLimits,
        u: &Signals,
        error: &Signals,
        out: &mut [Vec<f64>],
    ) -> Result<u32, LearnError> {
        let (n, m, p) = (self.model.states(), self.model.inputs(), self.model.outputs());
        let samples = self.profile.samples();
        let width = m + p + n;
        let uk: Vec<&[f64]> = self
            .channels
            .iter()
            .map(|&c| u.channels()[c].values.as_slice())
            .collect();
        let ek: Vec<&[f64]> = self
            .channels
            .iter()
            .map(|&c| error.channels()[c].values.as_slice())
            .collect();
        // Scale every signal and limit by one factor so the solver sees O(1) data: the QP is
        // homogeneous in (u_k, ε_k, limits), so its solution scales back exactly.
        let peak = |s: &[&[f64]]| s.iter().flat_map(|c| c.iter()).fold(0.0f64, |a, v| a.max(v.abs()));
        let mut scale = peak(&uk).max(peak(&ek));
        for l in [limits.max_abs, limits.max_step].into_iter().flatten() {
            scale = scale.max(l);
        }
        if scale == 0.0 {
            scale = 1.0;
        }
        let inv = 1.0 / scale;

        let mut q = vec![0.0; samples * width];
        for t in 0..samples {
            for c in 0..m {
                q[t * width + c] = 2.0 * self.profile.at(c, t).input * uk[c][t] * inv;
            }
        }
        // Per sample: n dynamics rows (= 0), then p output rows (= ε_k[t]); then the limits.
        let mut b = Vec::with_capacity(self.a.m);
        for t in 0..samples {
            b.extend(std::iter::repeat_n(0.0, n));
            b.extend(ek.iter().map(|c| c[t] * inv));
        }
        let amax = limits.max_abs.unwrap_or(0.0) * inv * (1.0 - MARGIN);
        let dmax = limits.max_step.unwrap_or(0.0) * inv * (1.0 - MARGIN);
        for &(c, t, kind) in &self.rows {
            let here = uk[c][t] * inv;
            let before = if t > 0 { uk[c][t - 1] * inv } else { 0.0 };
            b.push(match kind {
                Row::AbsUpper => amax - here,
                Row::AbsLower => amax + here,
                Row::StepUpper => dmax - (here - before),
                Row::StepLower => dmax + (here - before),
            });
        }
        let mut solver = DefaultSolver::new(&self.p, &q, &self.a, &b, &self.cones, Self::settings())
            .map_err(|e| LearnError::Failed(format!("constrained norm-optimal: the QP was refused: {e}")))?;
        solver.solve();
        let sol = &solver.solution;
        if !matches!(sol.status, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            return Err(LearnError::Failed(format!(
                "constrained norm-optimal: the QP for channel(s) {:?} ended {:?} after {} interior-point iterations (primal residual {:.1e}, dual {:.1e})",
                self.channels, sol.status, sol.iterations, sol.r_prim, sol.r_dual
            )));
        }
        for (gi, &c) in self.channels.iter().enumerate() {
            for t in 0..samples {
                out[c][t] = uk[gi][t] + sol.x[t * width + gi] * scale;
            }
        }
        // The margin keeps the solution inside; a violation here means the solver's answer is
        // not the optimum it claims, and sending it would break the promise of the law.
        for &c in &self.channels {
            if let Some(v) = limits.first_violation(&out[c]) {
                return Err(LearnError::Failed(format!(
                    "constrained norm-optimal: the QP solution leaves limits.{} = {} at channel {c}, sample {} ({}); solver accuracy too low for these data",
                    v.limit_name, v.limit, v.sample, v.value
                )));
            }
        }
        Ok(sol.iterations)
    }
}
