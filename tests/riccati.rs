//! State-space models and norm-optimal ILC by Riccati: the state-space response equals the
//! operator's, the Riccati update equals the lifted solve (SISO, coupled MIMO, time-varying
//! weights) to 1e-9, and it converges monotonically on its model (property test).

use faer::Mat;
use faer::linalg::solvers::Solve;
use ilc::core::{LearningFilter, Signals};
use ilc::dsp::{StateSpace, TransferOperator, lifted_matrix};
use ilc::learn::{NormOptimal, NormOptimalWeights, RiccatiNormOptimal, WeightProfile};
use proptest::prelude::*;

mod common;
use common::{assert_close, gm, max_abs, resonant, signals};

const FS: f64 = 250.0;

/// Deterministic test signal: two tones and a chirp-like burst, different per `seed`.
fn signal(n: usize, seed: u64) -> Vec<f64> {
    let s = seed as f64;
    (0..n)
        .map(|i| {
            let t = i as f64 / FS;
            (2.0 * t + s).sin() + 0.3 * ((11.0 + s) * t).cos() * (-(t - 1.0).powi(2)).exp()
        })
        .collect()
}

#[test]
fn state_space_response_equals_the_operator_to_rounding() {
    let ops = [
        gm(),
        resonant(3),
        resonant(0),
        TransferOperator::new(&[0.5, -0.2, 0.1], &[1.0], 0).unwrap(),
        TransferOperator::new(&[2.0, 0.4], &[1.0, -0.5, 0.06], -1).unwrap(),
        TransferOperator::gain_shift(1.7, 0).unwrap(),
        TransferOperator::gain_shift(-0.4, -4).unwrap(),
    ];
    let x = signal(800, 1);
    for op in &ops {
        let ss = StateSpace::from_operator(op).unwrap();
        let y = ss.simulate(std::slice::from_ref(&x)).unwrap().remove(0);
        let want = op.apply(&x);
        let worst = y.iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst <= 1e-13 * max_abs(&want).max(1e-300), "{op:?}: {worst:e}");
    }
    // The delay of eq. 20 becomes states: q⁻⁵ · 0.03/(1 − 0.97 q⁻¹) has 5.
    assert_eq!(StateSpace::from_operator(&gm()).unwrap().states(), 5);
    assert_eq!(StateSpace::from_operator(&ops[5]).unwrap().states(), 0);
}

#[test]
fn mimo_blocks_respond_as_the_sum_of_their_operators() {
    let blocks = vec![
        vec![gm(), TransferOperator::new(&[0.004], &[1.0, -0.9], -2).unwrap()],
        vec![TransferOperator::gain_shift(0.1, -1).unwrap(), resonant(2)],
    ];
    let ss = StateSpace::from_blocks(&blocks).unwrap();
    let u = vec![signal(500, 2), signal(500, 3)];
    let y = ss.simulate(&u).unwrap();
    for (i, row) in blocks.iter().enumerate() {
        let mut want = vec![0.0; 500];
        for (j, op) in row.iter().enumerate() {
            for (w, v) in want.iter_mut().zip(op.apply(&u[j])) {
                *w += v;
            }
        }
        let worst = y[i].iter().zip(&want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst <= 1e-13 * max_abs(&want), "output {i}: {worst:e}");
    }
}

#[test]
fn non_causal_and_malformed_models_are_refused_with_the_reason() {
    let advance = TransferOperator::gain_shift(0.9, 5).unwrap();
    let e = StateSpace::from_operator(&advance).unwrap_err().to_string();
    assert!(e.contains("non-causal advance"), "{e}");
    let e = StateSpace::from_blocks(&[vec![gm()], vec![]]).unwrap_err().to_string();
    assert!(e.contains("rows of equal length"), "{e}");
    let m = nalgebra::DMatrix::<f64>::zeros;
    let e = StateSpace::new(m(2, 2), m(3, 1), m(1, 2), m(1, 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("B is 3×1"), "{e}");
    let mut a = m(1, 1);
    a[(0, 0)] = f64::NAN;
    let e = StateSpace::new(a, m(1, 1), m(1, 1), m(1, 1)).unwrap_err().to_string();
    assert!(e.contains("A[0, 0] = NaN"), "{e}");
    let ss = StateSpace::from_operator(&gm()).unwrap();
    assert!(ss.simulate(&[vec![0.0; 3], vec![0.0; 3]]).is_err());
}

const W: NormOptimalWeights = NormOptimalWeights {
    error: 1.0,
    input: 1e-4,
    change: 1e-2,
};

#[test]
fn riccati_equals_the_lifted_solve_siso() {
    for (model, n) in [(gm(), 60), (gm(), 700), (resonant(3), 2000), (resonant(0), 500)] {
        let uk = signals(vec![signal(n, 4).iter().map(|v| 0.1 * v).collect()]);
        let ek = signals(vec![signal(n, 5)]);
        let mut lifted = NormOptimal::per_channel(std::slice::from_ref(&model), n, W).unwrap();
        let profile = WeightProfile::uniform(W, 1, n).unwrap();
        let mut riccati = RiccatiNormOptimal::per_channel(std::slice::from_ref(&model), &profile).unwrap();
        let want = lifted.update(&uk, &ek).unwrap();
        let got = riccati.update(&uk, &ek).unwrap();
        assert_close(&got, &want, 1e-9);
    }
}

#[test]
fn riccati_equals_the_lifted_solve_for_coupled_mimo() {
    let n = 400;
    let blocks = vec![
        vec![
            gm(),
            TransferOperator::new(&[0.004], &[1.0, -0.9], -2).unwrap(),
            TransferOperator::gain_shift(0.0, 0).unwrap(),
        ],
        vec![TransferOperator::gain_shift(0.1, -3).unwrap(), resonant(2), gm()],
        vec![
            TransferOperator::new(&[0.01], &[1.0, -0.5], -1).unwrap(),
            TransferOperator::gain_shift(0.0, 0).unwrap(),
            resonant(4),
        ],
    ];
    let c = blocks.len();
    let mut t = Mat::<f64>::zeros(c * n, c * n);
    for (i, row) in blocks.iter().enumerate() {
        for (j, op) in row.iter().enumerate() {
            let b = lifted_matrix(op, n);
            t.submatrix_mut(i * n, j * n, n, n).copy_from(&b);
        }
    }
    let uk = signals(
        (0..c)
            .map(|i| signal(n, 10 + i as u64).iter().map(|v| 0.05 * v).collect())
            .collect(),
    );
    let ek = signals((0..c).map(|i| signal(n, 20 + i as u64)).collect());
    let want = NormOptimal::mimo(t, c, W).unwrap().update(&uk, &ek).unwrap();
    let ss = StateSpace::from_blocks(&blocks).unwrap();
    let profile = WeightProfile::uniform(W, c, n).unwrap();
    let got = RiccatiNormOptimal::mimo(&ss, &profile)
        .unwrap()
        .update(&uk, &ek)
        .unwrap();
    assert_close(&got, &want, 1e-9);
}

/// The lifted optimum with diagonal, time-varying weights, solved densely:
/// `(TᵀWT + S + R) u = TᵀW(T u_k + ε_k) + R u_k`.
fn dense_weighted(t: &Mat<f64>, profile: &WeightProfile, uk: &[f64], ek: &[f64]) -> Vec<f64> {
    let (c, n) = (profile.channels(), profile.samples());
    let w = |i: usize| profile.at(i / n, i % n);
    let rows = c * n;
    let wt = Mat::<f64>::from_fn(rows, rows, |i, j| w(i).error * t[(i, j)]);
    let mut m = t.transpose() * &wt;
    for i in 0..rows {
        m[(i, i)] += w(i).input + w(i).change;
    }
    let uk_m = Mat::<f64>::from_fn(rows, 1, |i, _| uk[i]);
    let mut y = t * &uk_m;
    for i in 0..rows {
        y[(i, 0)] = w(i).error * (y[(i, 0)] + ek[i]);
    }
    let mut rhs = t.transpose() * &y;
    for i in 0..rows {
        rhs[(i, 0)] += w(i).change * uk[i];
    }
    let x = m.llt(faer::Side::Lower).unwrap().solve(&rhs);
    (0..rows).map(|i| x[(i, 0)]).collect()
}

#[test]
fn riccati_equals_the_lifted_solve_with_time_varying_weights() {
    let n = 300;
    // Ignore the error over the plant's delay, weigh the middle of the trial up, and let the
    // input weight rise at the end, differently per channel.
    let profile = WeightProfile::from_fn(2, n, |c, t| NormOptimalWeights {
        error: if t < 5 {
            0.0
        } else {
            1.0 + 3.0 * (-(((t as f64) - 150.0) / 40.0).powi(2)).exp()
        },
        input: 1e-4 * (1.0 + c as f64) * (1.0 + t as f64 / n as f64),
        change: 1e-2 * (1.0 + 0.5 * ((t as f64) / 30.0).sin()),
    })
    .unwrap();
    let blocks = vec![
        vec![gm(), TransferOperator::gain_shift(0.02, -6).unwrap()],
        vec![TransferOperator::new(&[0.01], &[1.0, -0.8], -5).unwrap(), resonant(5)],
    ];
    let mut t = Mat::<f64>::zeros(2 * n, 2 * n);
    for (i, row) in blocks.iter().enumerate() {
        for (j, op) in row.iter().enumerate() {
            t.submatrix_mut(i * n, j * n, n, n).copy_from(&lifted_matrix(op, n));
        }
    }
    let uk: Vec<Vec<f64>> = (0..2)
        .map(|i| signal(n, 30 + i).iter().map(|v| 0.1 * v).collect())
        .collect();
    let ek: Vec<Vec<f64>> = (0..2).map(|i| signal(n, 40 + i)).collect();
    let want = dense_weighted(&t, &profile, &uk.concat(), &ek.concat());
    let want = signals(want.chunks(n).map(<[f64]>::to_vec).collect());
    let got = RiccatiNormOptimal::mimo(&StateSpace::from_blocks(&blocks).unwrap(), &profile)
        .unwrap()
        .update(&signals(uk.clone()), &signals(ek.clone()))
        .unwrap();
    assert_close(&got, &want, 1e-9);

    // Per channel (decoupled) with the diagonal of the same blocks.
    let diag = [blocks[0][0].clone(), blocks[1][1].clone()];
    let mut td = Mat::<f64>::zeros(2 * n, 2 * n);
    for (i, op) in diag.iter().enumerate() {
        td.submatrix_mut(i * n, i * n, n, n).copy_from(&lifted_matrix(op, n));
    }
    let want = dense_weighted(&td, &profile, &uk.concat(), &ek.concat());
    let want = signals(want.chunks(n).map(<[f64]>::to_vec).collect());
    let got = RiccatiNormOptimal::per_channel(&diag, &profile)
        .unwrap()
        .update(&signals(uk), &signals(ek))
        .unwrap();
    assert_close(&got, &want, 1e-9);
}

#[test]
fn identical_channels_share_their_gains_and_constant_weights_keep_only_the_transient() {
    let n = 100_000;
    let profile = WeightProfile::uniform(W, 3, n).unwrap();
    let shared = RiccatiNormOptimal::per_channel(&[gm(), gm(), gm()], &profile).unwrap();
    let distinct = RiccatiNormOptimal::per_channel(&[gm(), resonant(1), gm()], &profile).unwrap();
    assert_eq!((shared.designs(), distinct.designs()), (1, 2));
    // One u32 index per sample plus the gains of the transient at the trial's end.
    let bytes = shared.gain_bytes();
    assert!(bytes >= 4 * n && bytes < 4 * n + 200_000, "{bytes} bytes");
    // Time-varying weights keep a gain per sample: K (5 numbers) and H⁻¹ (1) for eq. 20.
    let varying = WeightProfile::from_fn(1, 2000, |_, t| NormOptimalWeights {
        error: 1.0 + (t % 2) as f64,
        ..W
    })
    .unwrap();
    let law = RiccatiNormOptimal::per_channel(&[gm()], &varying).unwrap();
    assert_eq!(law.gain_bytes(), 2000 * (8 * 6 + 4));
}

/// Over a long trial the stationary gains stand in for the sweep: the update still equals the
/// lifted solve where that one can run, with the transient at the end and the start of the trial.
#[test]
fn stationary_gains_reproduce_the_full_sweep() {
    let n = 3000;
    let model = resonant(2);
    let uk = signals(vec![signal(n, 7).iter().map(|v| 0.1 * v).collect()]);
    let ek = signals(vec![signal(n, 8)]);
    let want = NormOptimal::per_channel(std::slice::from_ref(&model), n, W)
        .unwrap()
        .update(&uk, &ek)
        .unwrap();
    let profile = WeightProfile::uniform(W, 1, n).unwrap();
    let law = RiccatiNormOptimal::per_channel(std::slice::from_ref(&model), &profile).unwrap();
    assert!(
        law.gain_bytes() < 4 * n + 8 * 7 * 1500,
        "the sweep never turned stationary"
    );
    let got = { law }.update(&uk, &ek).unwrap();
    assert_close(&got, &want, 1e-9);
}

#[test]
fn bad_designs_and_inputs_are_refused_with_the_reason() {
    // No input or change weight over a delayed model: the last samples cannot be decided.
    let w0 = NormOptimalWeights {
        error: 1.0,
        input: 0.0,
        change: 0.0,
    };
    let e = RiccatiNormOptimal::per_channel(&[gm()], &WeightProfile::uniform(w0, 1, 50).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("not positive definite at sample 49"), "{e}");
    let e = WeightProfile::from_fn(1, 10, |_, t| NormOptimalWeights {
        error: if t == 7 { f64::NAN } else { 1.0 },
        ..W
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("weights.error: NaN at channel 0, sample 7"), "{e}");
    let bad = NormOptimalWeights { error: 0.0, ..W };
    assert!(
        WeightProfile::uniform(bad, 1, 10)
            .unwrap_err()
            .to_string()
            .contains("weights.error")
    );
    let advance = TransferOperator::gain_shift(0.9, 2).unwrap();
    let profile = WeightProfile::uniform(W, 1, 10).unwrap();
    let e = RiccatiNormOptimal::per_channel(&[advance], &profile)
        .unwrap_err()
        .to_string();
    assert!(e.contains("non-causal"), "{e}");
    let e = RiccatiNormOptimal::per_channel(&[gm(), gm()], &profile)
        .unwrap_err()
        .to_string();
    assert!(e.contains("2 models for a weight profile of 1 channels"), "{e}");
    let mut law = RiccatiNormOptimal::per_channel(&[gm()], &profile).unwrap();
    let short = signals(vec![vec![0.0; 9]]);
    let e = law.update(&short, &short).unwrap_err().to_string();
    assert!(e.contains("1 channels × 10 samples, got 1 × 9"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// With S = 0, each update lowers the error on the model: ‖ε_{k+1}‖ ≤ ‖ε_k‖.
    #[test]
    fn riccati_converges_monotonically_on_its_model(
        pole in 0.0f64..0.98,
        pole2 in -0.5f64..0.5,
        gain in 0.01f64..2.0,
        delay in 0i64..6,
        change in 1e-4f64..1.0,
        seed in 0u64..1000,
    ) {
        let model = TransferOperator::new(&[gain, 0.3 * gain], &[1.0, -(pole + pole2), pole * pole2], -delay).unwrap();
        let n = 240;
        let w = NormOptimalWeights { error: 1.0, input: 0.0, change };
        let mut law = RiccatiNormOptimal::per_channel(
            std::slice::from_ref(&model),
            &WeightProfile::uniform(w, 1, n).unwrap(),
        ).unwrap();
        let reference = signal(n, seed);
        let mut u = signals(vec![vec![0.0; n]]);
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let err = |u: &Signals| {
            let y = model.apply(&u.channels()[0].values);
            signals(vec![reference.iter().zip(&y).map(|(r, y)| r - y).collect()])
        };
        let mut e = err(&u);
        for _ in 0..6 {
            u = law.update(&u, &e).unwrap();
            let next = err(&u);
            let (before, after) = (norm(&e.channels()[0].values), norm(&next.channels()[0].values));
            prop_assert!(after <= before * (1.0 + 1e-12), "{after} > {before}");
            e = next;
        }
    }
}

#[test]
fn contractive_coordinates_keep_the_response_and_bound_the_powers() {
    // An identified 6th-order flexible axis (Gantry-Tau x at 250 Hz): poles clustered near 1,
    // so the canonical realisation's ‖A^k‖ grows to ~10⁵ before it decays.
    let op = TransferOperator::new(
        &[
            0.009282296089042848,
            -0.029331505797148633,
            0.028032945058911345,
            0.0009883996423964495,
            -0.01501639229375086,
            0.006088041961436495,
        ],
        &[
            1.0,
            -5.282809088720795,
            11.618559882495617,
            -13.57578893797308,
            8.852026924529605,
            -3.0354173642905864,
            0.42347275658981687,
        ],
        -4,
    )
    .unwrap();
    let canonical = StateSpace::from_operator(&op).unwrap();
    let growth = |a: &nalgebra::DMatrix<f64>| {
        let mut ak = nalgebra::DMatrix::<f64>::identity(a.nrows(), a.ncols());
        (0..3000).fold(0.0f64, |m, _| {
            ak = a * &ak;
            m.max(ak.norm())
        })
    };
    assert!(growth(canonical.a()) > 1e4);
    for model in [
        canonical.clone(),
        StateSpace::from_operator(&resonant(2)).unwrap(),
        StateSpace::from_blocks(&[vec![gm(), resonant(1)], vec![resonant(0), gm()]]).unwrap(),
    ] {
        let c = model.contractive().unwrap();
        let norm = c.a().clone().svd(false, false).singular_values.max();
        // 1 − 1/λmax(P) in exact arithmetic, so within rounding of 1 when P spans 10⁸.
        assert!(norm < 1.0 + 1e-4, "‖A'‖₂ = {norm}");
        let inputs: Vec<Vec<f64>> = (0..model.inputs()).map(|j| signal(1500, j as u64 + 3)).collect();
        let want = model.simulate(&inputs).unwrap();
        let got = c.simulate(&inputs).unwrap();
        for (g, w) in got.iter().zip(&want) {
            let scale = max_abs(w);
            let worst = g.iter().zip(w).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            assert!(worst <= 1e-9 * scale, "response changed by {worst:e} of {scale:e}");
        }
    }
    // Frobenius norms: ‖A'^k‖_F ≤ √n ‖A'^k‖₂ ≤ √n (the canonical form reached 10⁴ and more).
    let tamed = growth(canonical.contractive().unwrap().a());
    let bound = (canonical.states() as f64).sqrt() * 1.01;
    assert!(tamed <= bound, "max ‖A'^k‖_F = {tamed} > {bound}");
    // An integrator has no contractive coordinates.
    let integrator = TransferOperator::new(&[0.1], &[1.0, -1.0], -1).unwrap();
    let err = StateSpace::from_operator(&integrator)
        .unwrap()
        .contractive()
        .unwrap_err();
    assert!(err.to_string().contains("not stable"), "{err}");
}
