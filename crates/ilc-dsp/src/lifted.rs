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
