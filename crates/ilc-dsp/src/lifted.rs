//! Lifted (Toeplitz) matrices: a linear operator over one N-sample trial as an N×N matrix.

use crate::TransferOperator;
use faer::Mat;

/// The N×N lifted matrix `T` of `H(q) = q^shift B/A` over one trial, so that
/// `T x = H.apply(x)` (zero initial state, zero outside the trial).
///
/// `T[i, j] = h[i + shift − j]` for `i + shift < N` (h the causal impulse response of `B/A`,
/// zero at negative lags) and 0 otherwise: lower-triangular Toeplitz for a causal operator,
/// with `shift` super-diagonals for an advance.
pub fn lifted_matrix(op: &TransferOperator, n: usize) -> Mat<f64> {
    let h = op.impulse_response(n + op.shift().unsigned_abs() as usize);
    let shift = op.shift();
    Mat::from_fn(n, n, |i, j| {
        let row = i as i64 + shift;
        let lag = row - j as i64;
        if row < n as i64 && lag >= 0 {
            h[lag as usize]
        } else {
            0.0
        }
    })
}

/// The N×N matrix of any linear map over N samples, built column by column from its response
/// to unit impulses (N applications; for maps with no closed Toeplitz form such as zero-phase
/// filtering with edge padding).
///
/// `map(x, y)` must write the response to `x` into `y` and be linear in `x`.
pub fn lifted_from_map<E>(n: usize, mut map: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>) -> Result<Mat<f64>, E> {
    let mut m = Mat::zeros(n, n);
    let mut e = vec![0.0; n];
    let mut y = vec![0.0; n];
    for j in 0..n {
        e[j] = 1.0;
        map(&e, &mut y)?;
        e[j] = 0.0;
        for (i, v) in y.iter().enumerate() {
            m[(i, j)] = *v;
        }
    }
    Ok(m)
}

/// The N×N lifted matrix of any [`LinearOperator`](crate::LinearOperator) (column by column, N applications).
pub fn lifted_operator(op: &dyn crate::LinearOperator, n: usize) -> Mat<f64> {
    let mut scratch = Vec::new();
    lifted_from_map::<std::convert::Infallible>(n, |x, y| {
        op.apply_into(x, y, &mut scratch);
        Ok(())
    })
    .unwrap_or_else(|e| match e {})
}

/// `‖M‖₂` with a bound: see [`spectral_norm_bounds`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormBound {
    /// `√θ`, θ the largest Ritz value of `MᵀM`: never above the true norm (interlacing).
    pub estimate: f64,
    /// `√(θ + r)`, r the residual `‖MᵀM y − θ y‖` of its Ritz vector: an eigenvalue of `MᵀM`
    /// lies within r of θ, so this is at least the norm (see [`spectral_norm_bounds`]).
    pub upper: f64,
    /// Whether `r ≤ rel_tol · θ` was reached within the budget of products.
    pub converged: bool,
}

/// Largest singular value `‖M‖₂` of a matrix (Lanczos on `MᵀM`, [`spectral_norm_bounds`]).
///
/// Returns `(estimate, converged)`; [`spectral_norm_bounds`] also gives the upper bound.
pub fn spectral_norm(m: faer::MatRef<'_, f64>, rel_tol: f64, max_iter: usize) -> (f64, bool) {
    let b = spectral_norm_dense_bounds(m, rel_tol, max_iter);
    (b.estimate, b.converged)
}

/// [`spectral_norm`] with its bound.
pub fn spectral_norm_dense_bounds(m: faer::MatRef<'_, f64>, rel_tol: f64, max_products: usize) -> NormBound {
    let (rows, cols) = (m.nrows(), m.ncols());
    let apply = |x: &[f64], y: &mut [f64]| -> Result<(), std::convert::Infallible> {
        y.iter_mut().for_each(|v| *v = 0.0);
        for (j, xj) in x.iter().enumerate() {
            for (i, yi) in y.iter_mut().enumerate() {
                *yi += m[(i, j)] * xj;
            }
        }
        Ok(())
    };
    let apply_t = |x: &[f64], y: &mut [f64]| -> Result<(), std::convert::Infallible> {
        for (j, yj) in y.iter_mut().enumerate() {
            *yj = (0..x.len()).map(|i| m[(i, j)] * x[i]).sum();
        }
        Ok(())
    };
    if rows == 0 || cols == 0 {
        return NormBound {
            estimate: 0.0,
            upper: 0.0,
            converged: true,
        };
    }
    spectral_norm_bounds(cols, rows, apply, apply_t, rel_tol, max_products).unwrap_or_else(|e| match e {})
}

/// Largest singular value `‖M‖₂` of a linear map given only by its products `y = M x` and
/// `y = Mᵀ x` over `n` samples, O(N · 40) memory: the matrix-free [`spectral_norm`].
///
/// Returns `(estimate, converged)`, or the first error a product returned.
pub fn spectral_norm_matrix_free<E>(
    n: usize,
    apply: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    apply_transpose: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    rel_tol: f64,
    max_iter: usize,
) -> Result<(f64, bool), E> {
    let b = spectral_norm_bounds(n, n, apply, apply_transpose, rel_tol, max_iter)?;
    Ok((b.estimate, b.converged))
}

/// Vectors in one Lanczos cycle before a restart from the top Ritz vector.
const KRYLOV: usize = 40;

/// `‖M‖₂` of an `m × n` map given by its products, with a bound that makes a verdict
/// `‖M‖₂ < 1` safe.
///
/// Lanczos on `MᵀM` with full reorthogonalisation, restarted from the top Ritz vector every
/// 40 vectors, from a deterministic start with weight on every direction; it stops when the
/// top Ritz pair `(θ, y)` has residual `r = ‖MᵀM y − θ y‖ ≤ rel_tol · θ`, or after
/// `max_products` products with `MᵀM`. Two facts bracket the norm: θ never exceeds
/// `λ_max(MᵀM)` (Cauchy interlacing), and some eigenvalue of the symmetric `MᵀM` lies within
/// r of θ; Lanczos converges to the extreme eigenvalue first, so that one is `λ_max` unless
/// the start is numerically orthogonal to its eigenvectors. Hence
/// `estimate = √θ ≤ ‖M‖₂ ≤ √(θ + r) = upper`. (Plain power iteration, used before, stops
/// when two estimates agree, which can happen well below the norm when the top singular
/// values cluster — as they do for the near-Toeplitz matrices of ILC — and gives no bound.)
pub fn spectral_norm_bounds<E>(
    n: usize,
    m: usize,
    mut apply: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    mut apply_transpose: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    rel_tol: f64,
    max_products: usize,
) -> Result<NormBound, E> {
    if n == 0 || m == 0 {
        return Ok(NormBound {
            estimate: 0.0,
            upper: 0.0,
            converged: true,
        });
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut mx = vec![0.0; m];
    let mut ata = |x: &[f64], y: &mut [f64]| -> Result<(), E> {
        apply(x, &mut mx)?;
        apply_transpose(&mx, y)
    };
    let mut start: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64 * 0.618_033_988_75).fract()).collect();
    let cycle = KRYLOV.min(n);
    let mut products = 0;
    let bound = |theta: f64, r: f64, converged: bool| NormBound {
        estimate: theta.max(0.0).sqrt(),
        upper: (theta.max(0.0) + r).sqrt(),
        converged,
    };
    loop {
        let s = dot(&start, &start).sqrt();
        start.iter_mut().for_each(|x| *x /= s);
        let mut basis: Vec<Vec<f64>> = vec![start.clone()];
        let (mut alphas, mut betas) = (Vec::with_capacity(cycle), Vec::with_capacity(cycle));
        let mut w = vec![0.0; n];
        loop {
            let j = basis.len() - 1;
            ata(&basis[j], &mut w)?;
            products += 1;
            let alpha = dot(&basis[j], &w);
            // Full reorthogonalisation, twice ("twice is enough"): the basis stays orthonormal
            // to rounding, so no spurious copies of the top Ritz value appear.
            for _ in 0..2 {
                for v in &basis {
                    let c = dot(v, &w);
                    w.iter_mut().zip(v).for_each(|(wi, vi)| *wi -= c * vi);
                }
            }
            let beta = dot(&w, &w).sqrt();
            alphas.push(alpha);
            let k = alphas.len();
            let t = nalgebra::DMatrix::from_fn(k, k, |a, b| {
                if a == b {
                    alphas[a]
                } else if a == b + 1 {
                    betas[b]
                } else if b == a + 1 {
                    betas[a]
                } else {
                    0.0
                }
            });
            let eig = nalgebra::SymmetricEigen::new(t);
            let top = eig.eigenvalues.imax();
            let theta = eig.eigenvalues[top];
            let s = eig.eigenvectors.column(top);
            let r = beta * s[k - 1].abs();
            // An invariant subspace (β = 0) gives an exact Ritz value.
            let exact = k == n || beta <= f64::EPSILON * theta.abs().max(f64::MIN_POSITIVE);
            if r <= rel_tol * theta || exact {
                return Ok(bound(theta, r, true));
            }
            if products >= max_products {
                return Ok(bound(theta, r, false));
            }
            if k == cycle {
                // Restart from the top Ritz vector y = V s.
                start.iter_mut().for_each(|x| *x = 0.0);
                for (v, c) in basis.iter().zip(s.iter()) {
                    start.iter_mut().zip(v).for_each(|(y, vi)| *y += c * vi);
                }
                break;
            }
            betas.push(beta);
            basis.push(w.iter().map(|x| x / beta).collect());
        }
    }
}

/// Spectral radius `ρ(M) = max |λ|` of a linear map given only by its product `y = M x` over
/// `n` samples: Arnoldi with a Krylov basis of `krylov` vectors (O(N·krylov) memory), restarted
/// from the Ritz vector of the largest Ritz value until that value changes by at most
/// `rel_tol` between restarts. `ρ < 1` is the asymptotic convergence test of an ILC iteration
/// `u_{k+1} = M u_k + c`, at any trial length.
///
/// The Ritz values of a strongly non-normal map (a nearly triangular Toeplitz `I − L T`) lie in
/// its pseudospectrum, so near a defective eigenvalue the estimate converges slowly and may
/// exceed ρ by the pseudospectral radius at the working precision; `converged` says whether
/// the stopping rule was met.
///
/// Returns `(estimate, converged)`, or the first error a product returned.
pub fn spectral_radius_matrix_free<E>(
    n: usize,
    mut apply: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    krylov: usize,
    rel_tol: f64,
    max_restarts: usize,
) -> Result<(f64, bool), E> {
    use nalgebra::{Complex, DMatrix, DVector};
    if n == 0 {
        return Ok((0.0, true));
    }
    let m = krylov.clamp(1, n);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut start: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64 * 0.618_033_988_75).fract()).collect();
    let mut previous = f64::NAN;
    let mut rho = 0.0;
    for _ in 0..max_restarts.max(1) {
        let s = dot(&start, &start).sqrt();
        start.iter_mut().for_each(|x| *x /= s);
        let mut basis = vec![std::mem::take(&mut start)];
        let mut h = DMatrix::<f64>::zeros(m + 1, m);
        let mut size = m;
        let mut invariant = false;
        let mut w = vec![0.0; n];
        for j in 0..m {
            apply(&basis[j], &mut w)?;
            let scale = dot(&w, &w).sqrt();
            // Gram–Schmidt twice: one pass loses orthogonality once the basis nears an
            // invariant subspace, exactly when the Ritz values are converging.
            for _ in 0..2 {
                for (i, b) in basis.iter().enumerate() {
                    let c = dot(b, &w);
                    h[(i, j)] += c;
                    w.iter_mut().zip(b).for_each(|(x, y)| *x -= c * y);
                }
            }
            let beta = dot(&w, &w).sqrt();
            h[(j + 1, j)] = beta;
            if beta <= 1e-13 * scale.max(f64::MIN_POSITIVE) {
                size = j + 1;
                invariant = true;
                break;
            }
            if j + 1 < m {
                basis.push(w.iter().map(|x| x / beta).collect());
            }
        }
        let hk = h.view((0, 0), (size, size)).into_owned();
        let ritz = hk.complex_eigenvalues();
        let Some(lead) = ritz.iter().copied().max_by(|a, b| a.norm().total_cmp(&b.norm())) else {
            return Ok((0.0, true));
        };
        rho = lead.norm();
        if invariant || (rho - previous).abs() <= rel_tol * rho {
            return Ok((rho, true));
        }
        previous = rho;
        // The Ritz vector of `lead` by two steps of inverse iteration on the small Hessenberg
        // matrix, shifted a hair off the eigenvalue so the solve stays regular.
        let shift = lead + Complex::new(1e-10 * rho.max(f64::MIN_POSITIVE), 0.0);
        let hc = DMatrix::<Complex<f64>>::from_fn(size, size, |i, j| {
            Complex::new(hk[(i, j)], 0.0) - if i == j { shift } else { Complex::new(0.0, 0.0) }
        });
        let lu = hc.lu();
        let mut y = DVector::<Complex<f64>>::from_element(size, Complex::new(1.0, 0.0));
        for _ in 0..2 {
            match lu.solve(&y) {
                Some(z) => {
                    let zn = z.norm();
                    y = z / Complex::new(zn.max(f64::MIN_POSITIVE), 0.0);
                }
                None => break,
            }
        }
        // A real restart vector spanning the Ritz pair: Re y + Im y.
        start = vec![0.0; n];
        for (b, c) in basis.iter().zip(y.iter()) {
            let k = c.re + c.im;
            start.iter_mut().zip(b).for_each(|(x, v)| *x += k * v);
        }
        if !start.iter().any(|x| *x != 0.0) || !start.iter().all(|x| x.is_finite()) {
            start = (0..n).map(|i| 1.0 + (i as f64 * 0.414_213_562_37).fract()).collect();
        }
    }
    Ok((rho, false))
}
