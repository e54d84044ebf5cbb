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
