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

/// Largest singular value `‖M‖₂` of a matrix by power iteration on `MᵀM`, stopping when the
/// estimate changes by less than `rel_tol` (relative) or after `max_iter` steps.
///
/// Returns `(estimate, converged)`. The estimate never exceeds the true norm (it is a Rayleigh
/// quotient), so a value near 1 must be confirmed with a tighter tolerance, not trusted.
pub fn spectral_norm(m: faer::MatRef<'_, f64>, rel_tol: f64, max_iter: usize) -> (f64, bool) {
    let n = m.ncols();
    if n == 0 || m.nrows() == 0 {
        return (0.0, true);
    }
    // A deterministic start with weight on every direction.
    let mut v = Mat::<f64>::from_fn(n, 1, |i, _| 1.0 + (i as f64 * 0.618_033_988_75).fract());
    let norm = |x: &Mat<f64>| x.norm_l2();
    let s = norm(&v);
    v /= faer::Scale(s);
    let mut sigma = 0.0;
    for _ in 0..max_iter {
        let mv = m * &v;
        let new_sigma = norm(&mv);
        let mut w = m.transpose() * &mv;
        let wn = norm(&w);
        if wn == 0.0 {
            return (0.0, true);
        }
        w /= faer::Scale(wn);
        v = w;
        if (new_sigma - sigma).abs() <= rel_tol * new_sigma {
            return (new_sigma, true);
        }
        sigma = new_sigma;
    }
    (sigma, false)
}

/// Largest singular value `‖M‖₂` of a linear map given only by its products `y = M x` and
/// `y = Mᵀ x` over `n` samples: the matrix-free [`spectral_norm`], O(N) memory and O(cost of
/// two products) per step, so it runs at N = 10⁵ and beyond. Same start, same stopping rule and
/// the same guarantee (the estimate is a lower bound that converged to `rel_tol`).
///
/// Returns `(estimate, converged)`, or the first error a product returned.
pub fn spectral_norm_matrix_free<E>(
    n: usize,
    mut apply: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    mut apply_transpose: impl FnMut(&[f64], &mut [f64]) -> Result<(), E>,
    rel_tol: f64,
    max_iter: usize,
) -> Result<(f64, bool), E> {
    if n == 0 {
        return Ok((0.0, true));
    }
    let norm = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut v: Vec<f64> = (0..n).map(|i| 1.0 + (i as f64 * 0.618_033_988_75).fract()).collect();
    let s = norm(&v);
    v.iter_mut().for_each(|x| *x /= s);
    let (mut mv, mut w) = (vec![0.0; n], vec![0.0; n]);
    let mut sigma = 0.0;
    for _ in 0..max_iter {
        apply(&v, &mut mv)?;
        let new_sigma = norm(&mv);
        apply_transpose(&mv, &mut w)?;
        let wn = norm(&w);
        if wn == 0.0 {
            return Ok((0.0, true));
        }
        for (vi, wi) in v.iter_mut().zip(&w) {
            *vi = wi / wn;
        }
        if (new_sigma - sigma).abs() <= rel_tol * new_sigma {
            return Ok((new_sigma, true));
        }
        sigma = new_sigma;
    }
    Ok((sigma, false))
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
