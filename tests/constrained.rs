//! Constrained norm-optimal ILC: the QP's solution is the optimum (a KKT certificate built from
//! the lifted matrices, independent of the solver), it never leaves its limits (property test),
//! it equals the unconstrained Riccati optimum when no limit is active, and bad input is refused.

use ilc::core::{InputLimits, LearningFilter};
use ilc::dsp::{StateSpace, TransferOperator, lifted_matrix};
use ilc::learn::{ConstrainedNormOptimal, NormOptimalWeights, RiccatiNormOptimal, WeightProfile};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

mod common;
use common::{assert_close, gm, resonant, signals};

const FS: f64 = 250.0;

/// A smooth error with a fast burst, different per `seed`, windowed to start and end at rest
/// (as a trial's error does: a delayed plant cannot act on the first samples).
fn signal(n: usize, seed: u64) -> Vec<f64> {
    let s = seed as f64;
    (0..n)
        .map(|i| {
            let t = i as f64 / FS;
            let window = (std::f64::consts::PI * i as f64 / n as f64).sin().powi(2);
            window * ((6.0 * t + s).sin() + 0.3 * ((31.0 + s) * t).cos() * (-(t - 0.6).powi(2) * 4.0).exp())
        })
        .collect()
}

fn weights(error: f64, input: f64, change: f64) -> NormOptimalWeights {
    NormOptimalWeights { error, input, change }
}

fn limits(max_abs: Option<f64>, max_step: Option<f64>) -> InputLimits {
    InputLimits {
        max_abs,
        max_step,
        ..InputLimits::default()
    }
}

fn peak(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn peak_step(v: &[f64]) -> f64 {
    let mut prev = 0.0;
    v.iter().fold(0.0f64, |m, &x| {
        let s = (x - prev).abs();
        prev = x;
        m.max(s)
    })
}

fn to_na(m: &faer::Mat<f64>) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// Checks the KKT conditions of `min ½ vᵀHv − fᵀv s.t. G v ≤ h` at the returned `v` with the
/// lifted model, independently of the solver: feasibility, and multipliers λ ≥ 0 on the active
/// rows that make the gradient vanish. Returns how many rows are active, or what fails.
fn kkt(
    op: &TransferOperator,
    w: NormOptimalWeights,
    lim: &InputLimits,
    uk: &[f64],
    ek: &[f64],
    next: &[f64],
) -> Result<usize, String> {
    let n = uk.len();
    let t = to_na(&lifted_matrix(op, n));
    let h = t.transpose() * &t * w.error + DMatrix::identity(n, n) * (w.input + w.change);
    let u = DVector::from_column_slice(uk);
    let f = t.transpose() * DVector::from_column_slice(ek) * w.error - &u * w.input;
    let v = DVector::from_iterator(n, next.iter().zip(uk).map(|(a, b)| a - b));
    // Rows of G v ≤ h.
    let mut g_rows: Vec<(DVector<f64>, f64)> = Vec::new();
    for i in 0..n {
        let mut e = DVector::zeros(n);
        e[i] = 1.0;
        if let Some(m) = lim.max_abs {
            g_rows.push((e.clone(), m - uk[i]));
            g_rows.push((-e.clone(), m + uk[i]));
        }
        if let Some(d) = lim.max_step {
            let mut r = e.clone();
            let before = if i > 0 { uk[i - 1] } else { 0.0 };
            if i > 0 {
                r[i - 1] = -1.0;
            }
            g_rows.push((r.clone(), d - (uk[i] - before)));
            g_rows.push((-r, d + (uk[i] - before)));
        }
    }
    let scale = lim.max_abs.into_iter().chain(lim.max_step).fold(0.0, f64::max);
    let mut active = Vec::new();
    for (r, hi) in &g_rows {
        let slack = hi - r.dot(&v);
        if slack < 0.0 {
            return Err(format!("a limit is violated by {:e}", -slack));
        }
        // The law keeps a relative margin of 1e-7 inside each limit.
        if slack <= 1e-5 * scale {
            active.push(r.clone());
        }
    }
    let grad = &h * &v - &f;
    // Multipliers λ ≥ 0 minimising ‖grad + G_Aᵀ λ‖: with several limits active at once G_A can
    // be rank-deficient, and only a non-negative solution certifies the optimum.
    let mut resid = grad.clone();
    if !active.is_empty() {
        let ga = DMatrix::from_columns(&active);
        let lam = nnls(&ga, &(-&grad));
        resid += &ga * &lam;
    }
    let fnorm = f.norm();
    if resid.norm() > 1e-6 * fnorm {
        return Err(format!(
            "stationarity residual {:e} with λ ≥ 0 against ‖f‖ = {fnorm:e}",
            resid.norm()
        ));
    }
    Ok(active.len())
}

/// Non-negative least squares `min ‖A x − b‖, x ≥ 0` (Lawson & Hanson's active-set method, on
/// the normal equations: the columns are a few hundred at most).
fn nnls(a: &DMatrix<f64>, b: &DVector<f64>) -> DVector<f64> {
    let cols = a.ncols();
    let m = a.transpose() * a;
    let c = a.transpose() * b;
    let mut x = DVector::zeros(cols);
    let mut passive = vec![false; cols];
    let tol = 1e-12 * m.norm().sqrt() * b.norm();
    let solve = |passive: &[bool]| -> DVector<f64> {
        let idx: Vec<usize> = (0..cols).filter(|&j| passive[j]).collect();
        let sub = DMatrix::from_fn(idx.len(), idx.len(), |i, j| m[(idx[i], idx[j])]);
        let rhs = DVector::from_iterator(idx.len(), idx.iter().map(|&j| c[j]));
        let zp = match sub.clone().cholesky() {
            Some(ch) => ch.solve(&rhs),
            None => sub.svd(true, true).solve(&rhs, 1e-13).unwrap(),
        };
        let mut z = DVector::zeros(cols);
        for (k, &j) in idx.iter().enumerate() {
            z[j] = zp[k];
        }
        z
    };
    for _ in 0..3 * cols + 10 {
        let w = &c - &m * &x;
        let Some((j, wj)) = (0..cols)
            .filter(|&j| !passive[j])
            .map(|j| (j, w[j]))
            .max_by(|p, q| p.1.total_cmp(&q.1))
        else {
            break;
        };
        if wj <= tol {
            break;
        }
        passive[j] = true;
        loop {
            let z = solve(&passive);
            let blocking: Vec<usize> = (0..cols).filter(|&i| passive[i] && z[i] <= 0.0).collect();
            if blocking.is_empty() {
                x = z;
                break;
            }
            let alpha = blocking
                .iter()
                .map(|&i| x[i] / (x[i] - z[i]))
                .fold(f64::INFINITY, f64::min);
            x += (z - &x) * alpha;
            for i in 0..cols {
                if passive[i] && x[i] <= 1e-300 {
                    passive[i] = false;
                    x[i] = 0.0;
                }
            }
        }
    }
    x
}

#[test]
fn the_constrained_step_is_the_optimum_by_its_kkt_conditions() {
    let n = 300;
    let w = weights(1.0, 0.0, 1e-4);
    let uk = vec![0.0; n];
    let ek: Vec<f64> = signal(n, 2).iter().map(|x| 0.01 * x).collect();
    let free = RiccatiNormOptimal::per_channel(&[gm()], &WeightProfile::uniform(w, 1, n).unwrap())
        .unwrap()
        .update(&signals(vec![uk.clone()]), &signals(vec![ek.clone()]))
        .unwrap();
    let (fp, fs) = (peak(&free.channels()[0].values), peak_step(&free.channels()[0].values));

    for (name, lim) in [
        ("amplitude", limits(Some(0.6 * fp), None)),
        ("rate", limits(None, Some(0.3 * fs))),
        ("both", limits(Some(0.7 * fp), Some(0.4 * fs))),
    ] {
        let mut law =
            ConstrainedNormOptimal::per_channel(&[gm()], &WeightProfile::uniform(w, 1, n).unwrap(), &lim).unwrap();
        let next = law
            .update(&signals(vec![uk.clone()]), &signals(vec![ek.clone()]))
            .unwrap();
        assert_eq!(law.last_qps(), 1, "{name}: the free optimum violates, so the QP runs");
        let active = kkt(&gm(), w, &lim, &uk, &ek, &next.channels()[0].values).unwrap();
        assert!(active > 5, "{name}: only {active} active rows, the case tests nothing");
        if lim.max_step.is_none() {
            // The certificate can fail: the clamped free optimum is feasible, not optimal.
            let clamped: Vec<f64> = free.channels()[0]
                .values
                .iter()
                .map(|v| v.clamp(-0.6 * fp, 0.6 * fp))
                .collect();
            let err = kkt(&gm(), w, &lim, &uk, &ek, &clamped).unwrap_err();
            assert!(err.contains("stationarity"), "{err}");
        }
    }
}

#[test]
fn with_an_earlier_input_and_input_weight_the_kkt_conditions_still_hold() {
    let n = 240;
    let w = weights(1.0, 1e-3, 1e-3);
    let uk: Vec<f64> = signal(n, 5).iter().map(|x| 0.004 * x).collect();
    let ek: Vec<f64> = signal(n, 7).iter().map(|x| 0.02 * x).collect();
    let lim = limits(Some(0.012), Some(0.0015));
    assert!(peak(&uk) < 0.012 && peak_step(&uk) < 0.0015);
    let mut law =
        ConstrainedNormOptimal::per_channel(&[resonant(2)], &WeightProfile::uniform(w, 1, n).unwrap(), &lim).unwrap();
    let next = law
        .update(&signals(vec![uk.clone()]), &signals(vec![ek.clone()]))
        .unwrap();
    assert_eq!(law.last_qps(), 1);
    let active = kkt(&resonant(2), w, &lim, &uk, &ek, &next.channels()[0].values).unwrap();
    assert!(active > 5, "only {active} active rows");
}

#[test]
fn without_an_active_limit_it_is_the_unconstrained_optimum() {
    let n = 400;
    let w = weights(1.0, 1e-4, 1e-3);
    let profile = WeightProfile::uniform(w, 2, n).unwrap();
    let models = [gm(), resonant(3)];
    let u = signals(vec![signal(n, 1).iter().map(|x| 0.001 * x).collect(), vec![0.0; n]]);
    let e = signals(vec![signal(n, 3), signal(n, 4)]);
    let free = RiccatiNormOptimal::per_channel(&models, &profile)
        .unwrap()
        .update(&u, &e)
        .unwrap();
    let lim = limits(Some(1e3), Some(1e2));
    let mut law = ConstrainedNormOptimal::per_channel(&models, &profile, &lim).unwrap();
    // The update: the feasible unconstrained optimum is returned as it is.
    let next = law.update(&u, &e).unwrap();
    assert_eq!(law.last_qps(), 0);
    assert_eq!(next, free);
    // The QP alone reaches it to its tolerance.
    let qp = law.solve_qp(&u, &e).unwrap();
    assert_eq!(law.last_qps(), 2);
    assert_close(&qp, &free, 1e-7);
}

#[test]
fn a_coupled_mimo_model_is_constrained_as_one_program() {
    let n = 200;
    let blocks = vec![
        vec![gm(), resonant(4)],
        vec![TransferOperator::gain_shift(0.0, 0).unwrap(), resonant(2)],
    ];
    let model = StateSpace::from_blocks(&blocks).unwrap();
    let w = weights(1.0, 0.0, 1e-4);
    let profile = WeightProfile::uniform(w, 2, n).unwrap();
    let u = signals(vec![vec![0.0; n], vec![0.0; n]]);
    let e = signals(vec![signal(n, 1), signal(n, 2)]);
    let free = RiccatiNormOptimal::mimo(&model, &profile)
        .unwrap()
        .update(&u, &e)
        .unwrap();
    // Wide limits: the QP alone equals the coupled Riccati optimum.
    let mut wide = ConstrainedNormOptimal::mimo(&model, &profile, &limits(Some(1e4), None)).unwrap();
    let qp = wide.solve_qp(&u, &e).unwrap();
    assert_close(&qp, &free, 1e-7);
    // Tight limits: inside them, and the predicted error is smaller than with no change.
    let cap = 0.5 * free.channels().iter().map(|c| peak(&c.values)).fold(0.0, f64::max);
    let lim = limits(Some(cap), None);
    let mut law = ConstrainedNormOptimal::mimo(&model, &profile, &lim).unwrap();
    let next = law.update(&u, &e).unwrap();
    assert_eq!(law.last_qps(), 1);
    let predicted = model
        .simulate(&next.channels().iter().map(|c| c.values.clone()).collect::<Vec<_>>())
        .unwrap();
    let mut before = 0.0;
    let mut after = 0.0;
    for ((c, y), un) in e.channels().iter().zip(&predicted).zip(next.channels()) {
        assert!(peak(&un.values) <= cap, "{}: |u| {} > {cap}", un.name, peak(&un.values));
        before += c.values.iter().map(|x| x * x).sum::<f64>();
        after += c.values.iter().zip(y).map(|(x, y)| (x - y) * (x - y)).sum::<f64>();
    }
    assert!(after < 0.5 * before, "predicted error {after:e} against {before:e}");
}

#[test]
fn bad_input_is_refused_by_name() {
    let n = 50;
    let w = weights(1.0, 0.0, 1e-3);
    let profile = WeightProfile::uniform(w, 1, n).unwrap();
    let err = ConstrainedNormOptimal::per_channel(&[gm()], &profile, &limits(None, None)).unwrap_err();
    assert!(err.to_string().contains("max_abs or limits.max_step"), "{err}");
    let err = ConstrainedNormOptimal::per_channel(&[gm()], &profile, &limits(Some(-1.0), None)).unwrap_err();
    assert!(err.to_string().contains("limits.max_abs = -1"), "{err}");
    let err = ConstrainedNormOptimal::per_channel(&[gm()], &profile, &limits(None, Some(f64::NAN))).unwrap_err();
    assert!(err.to_string().contains("limits.max_step"), "{err}");
    let advance = TransferOperator::gain_shift(1.0, 2).unwrap();
    assert!(ConstrainedNormOptimal::per_channel(&[advance], &profile, &limits(Some(1.0), None)).is_err());

    let mut law = ConstrainedNormOptimal::per_channel(&[gm()], &profile, &limits(Some(1.0), None)).unwrap();
    let mut e = vec![0.1; n];
    e[17] = f64::NAN;
    let err = law.update(&signals(vec![vec![0.0; n]]), &signals(vec![e])).unwrap_err();
    assert!(err.to_string().contains("sample 17"), "{err}");
    let err = law
        .update(&signals(vec![vec![0.0; n + 1]]), &signals(vec![vec![0.0; n + 1]]))
        .unwrap_err();
    assert!(err.to_string().contains("samples"), "{err}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, ..ProptestConfig::default() })]

    /// From a feasible input the step never leaves a limit (exactly, not to a tolerance) and never
    /// raises the predicted error (v = 0 is feasible, and S = 0).
    #[test]
    fn never_leaves_its_limits(seed in 0u64..1000, abs_frac in 0.2f64..1.2, step_frac in 0.1f64..1.2, both in any::<bool>()) {
        let n = 160;
        let op = if seed % 2 == 0 { gm() } else { resonant(1 + seed as i64 % 3) };
        let w = weights(1.0, 0.0, 1e-4);
        let profile = WeightProfile::uniform(w, 1, n).unwrap();
        let ek: Vec<f64> = signal(n, seed).iter().map(|x| 0.05 * x).collect();
        let free = RiccatiNormOptimal::per_channel(std::slice::from_ref(&op), &profile)
            .unwrap()
            .update(&signals(vec![vec![0.0; n]]), &signals(vec![ek.clone()]))
            .unwrap();
        let fv = &free.channels()[0].values;
        let lim = if both {
            limits(Some(abs_frac * peak(fv)), Some(step_frac * peak_step(fv)))
        } else if seed % 3 == 0 {
            limits(None, Some(step_frac * peak_step(fv)))
        } else {
            limits(Some(abs_frac * peak(fv)), None)
        };
        let mut law = ConstrainedNormOptimal::per_channel(std::slice::from_ref(&op), &profile, &lim).unwrap();
        let mut u = vec![0.0; n];
        let mut e = ek.clone();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
        for _ in 0..3 {
            let next = law.update(&signals(vec![u.clone()]), &signals(vec![e.clone()])).unwrap();
            let nv = next.channels()[0].values.clone();
            if let Some(m) = lim.max_abs {
                prop_assert!(peak(&nv) <= m, "|u| {} > {}", peak(&nv), m);
            }
            if let Some(d) = lim.max_step {
                prop_assert!(peak_step(&nv) <= d, "|Δu| {} > {}", peak_step(&nv), d);
            }
            let dv: Vec<f64> = nv.iter().zip(&u).map(|(a, b)| a - b).collect();
            let ty = op.apply(&dv);
            let e_next: Vec<f64> = e.iter().zip(&ty).map(|(a, b)| a - b).collect();
            prop_assert!(norm(&e_next) <= norm(&e) * (1.0 + 1e-9), "{} > {}", norm(&e_next), norm(&e));
            u = nv;
            e = e_next;
        }
    }
}
