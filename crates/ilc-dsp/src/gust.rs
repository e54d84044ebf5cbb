//! Gustafsson's forward–backward filtering (SciPy's `filtfilt(..., method='gust')`): instead of
//! padding the ends, the initial states of the forward and the backward pass are chosen so that
//! filtering forward-then-backward and backward-then-forward agree in the least-squares sense
//! (F. Gustafsson, "Determining the initial states in forward-backward filtering", IEEE Trans.
//! Signal Processing 44(4), 1996).

use crate::{DspError, Recursion};
use nalgebra::{DMatrix, DVector};

/// Gustafsson's zero-phase filter for signals of one length, its least-squares problem
/// factored once (the same for every channel of that length).
#[derive(Debug, Clone)]
pub struct Gustafsson {
    recursion: Recursion,
    order: usize,
    n: usize,
    /// Samples at each end over which the initial states act (`irlen`, or all of them).
    m: usize,
    /// The pseudo-inverse of `M` (2·order × rows), SciPy's `lstsq` with its default cutoff.
    pinv: DMatrix<f64>,
    /// `W = [Sʳ, Oʳ]` (rows × 2·order).
    w: DMatrix<f64>,
    /// A scalar filter (order 0): `(b₀/a₀)²`.
    scale: f64,
}

/// What [`Gustafsson::filter`] returns: the output and the chosen initial states.
#[derive(Debug, Clone, PartialEq)]
pub struct GustOutput {
    /// The zero-phase output.
    pub y: Vec<f64>,
    /// The forward pass's initial state.
    pub x0: Vec<f64>,
    /// The backward pass's initial state.
    pub x1: Vec<f64>,
}

impl Gustafsson {
    /// `B/A` for signals of `n` samples; `irlen` bounds the initial states' effect to that many
    /// samples at each end (SciPy's `irlen`: `None`, or `n ≤ 2·irlen`, uses the whole signal).
    pub fn new(b: &[f64], a: &[f64], n: usize, irlen: Option<usize>) -> Result<Self, DspError> {
        let mut recursion = Recursion::new(b, a)?;
        let order = recursion.order();
        if n == 0 {
            return Err(DspError::SignalTooShort { len: 0, padlen: 0 });
        }
        let m = match irlen {
            Some(l) if n > 2 * l => l,
            _ => n,
        };
        if order == 0 {
            let g = recursion.b()[0];
            return Ok(Self {
                recursion,
                order,
                n,
                m,
                pinv: DMatrix::zeros(0, 0),
                w: DMatrix::zeros(0, 0),
                scale: g * g,
            });
        }
        // O: the zero-input response to each unit initial state; column k is column 0 delayed.
        let mut o0 = vec![0.0; m];
        let mut e0 = vec![0.0; order];
        e0[0] = 1.0;
        recursion.set_state(Some(&e0))?;
        recursion.run_forward(&mut o0);
        let obs = DMatrix::from_fn(m, order, |i, k| if i >= k { o0[i - k] } else { 0.0 });
        // S: O's columns reversed in time and filtered from rest.
        let mut s = DMatrix::zeros(m, order);
        for k in 0..order {
            let mut col: Vec<f64> = obs.column(k).iter().rev().copied().collect();
            recursion.reset();
            recursion.run_forward(&mut col);
            s.column_mut(k).copy_from_slice(&col);
        }
        let rev = |x: &DMatrix<f64>| DMatrix::from_fn(m, order, |i, k| x[(m - 1 - i, k)]);
        let (sr, obsr) = (rev(&s), rev(&obs));
        let (rows, whole) = if m == n { (n, true) } else { (2 * m, false) };
        let mut mm = DMatrix::zeros(rows, 2 * order);
        let mut w = DMatrix::zeros(rows, 2 * order);
        let bottom = if whole { 0 } else { m };
        mm.view_mut((0, 0), (m, order)).copy_from(&(&sr - &obs));
        mm.view_mut((bottom, order), (m, order)).copy_from(&(&obsr - &s));
        w.view_mut((0, 0), (m, order)).copy_from(&sr);
        w.view_mut((bottom, order), (m, order)).copy_from(&obsr);
        let svd = mm.svd(true, true);
        let cutoff = f64::EPSILON * svd.singular_values.max();
        let pinv = svd.pseudo_inverse(cutoff).map_err(|e| DspError::NotInvertible {
            reason: format!("Gustafsson's least-squares problem: {e}"),
        })?;
        Ok(Self {
            recursion,
            order,
            n,
            m,
            pinv,
            w,
            scale: 1.0,
        })
    }

    /// The signal length this filter was built for.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Never true (a filter is built for at least one sample).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Filters `x` (of the length given at construction).
    pub fn filter(&mut self, x: &[f64]) -> Result<GustOutput, DspError> {
        let n = self.n;
        if x.len() != n {
            return Err(DspError::LengthMismatch {
                input: x.len(),
                output: n,
            });
        }
        if self.order == 0 {
            return Ok(GustOutput {
                y: x.iter().map(|v| self.scale * v).collect(),
                x0: Vec::new(),
                x1: Vec::new(),
            });
        }
        let r = &mut self.recursion;
        // The naive passes from rest: forward-backward and backward-forward.
        let mut y_fb = x.to_vec();
        r.reset();
        r.run_forward(&mut y_fb);
        r.reset();
        r.run_backward(&mut y_fb);
        let mut y_bf = x.to_vec();
        r.reset();
        r.run_backward(&mut y_bf);
        r.reset();
        r.run_forward(&mut y_bf);
        let m = self.m;
        let delta: DVector<f64> = if m == n {
            DVector::from_iterator(n, y_bf.iter().zip(&y_fb).map(|(u, v)| u - v))
        } else {
            let d = |i: usize| y_bf[i] - y_fb[i];
            DVector::from_iterator(2 * m, (0..m).map(d).chain((n - m..n).map(d)))
        };
        let ic = &self.pinv * delta;
        let wic = &self.w * &ic;
        if m == n {
            for (y, v) in y_fb.iter_mut().zip(wic.iter()) {
                *y += v;
            }
        } else {
            for i in 0..m {
                y_fb[i] += wic[i];
                y_fb[n - m + i] += wic[m + i];
            }
        }
        let order = self.order;
        Ok(GustOutput {
            y: y_fb,
            x0: ic.rows(0, order).iter().copied().collect(),
            x1: ic.rows(order, order).iter().copied().collect(),
        })
    }
}

/// One-shot Gustafsson filtering (SciPy `filtfilt(b, a, x, method='gust', irlen=irlen)`).
pub fn filtfilt_gust(b: &[f64], a: &[f64], x: &[f64], irlen: Option<usize>) -> Result<GustOutput, DspError> {
    Gustafsson::new(b, a, x.len(), irlen)?.filter(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BandType, butter};

    #[test]
    fn the_forward_backward_and_backward_forward_outputs_agree_with_the_chosen_states() {
        let (b, a) = butter(3, 15.0, BandType::Low, 250.0).unwrap();
        let x: Vec<f64> = (0..300).map(|i| (i as f64 * 0.05).sin() + 0.3).collect();
        let out = filtfilt_gust(&b, &a, &x, None).unwrap();
        // With the states found, forward from x0 then backward from x1 is the output.
        let mut r = Recursion::new(&b, &a).unwrap();
        let mut y = x.clone();
        r.set_state(Some(&out.x0)).unwrap();
        r.run_forward(&mut y);
        r.set_state(Some(&out.x1)).unwrap();
        r.run_backward(&mut y);
        for (u, v) in y.iter().zip(&out.y) {
            assert!((u - v).abs() < 1e-9, "{u} {v}");
        }
    }

    #[test]
    fn a_bounded_impulse_response_length_changes_only_the_ends() {
        let (b, a) = butter(2, 30.0, BandType::Low, 250.0).unwrap();
        let x: Vec<f64> = (0..400).map(|i| ((i * 13 % 17) as f64) / 17.0).collect();
        let whole = filtfilt_gust(&b, &a, &x, None).unwrap();
        let ends = filtfilt_gust(&b, &a, &x, Some(60)).unwrap();
        for (u, v) in whole.y.iter().zip(&ends.y) {
            assert!((u - v).abs() < 1e-6, "{u} {v}");
        }
        assert!(filtfilt_gust(&b, &a, &[], None).is_err());
    }
}
