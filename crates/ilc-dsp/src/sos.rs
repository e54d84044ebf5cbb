//! Second-order sections: a filter as a cascade of biquads `[b₀, b₁, b₂, 1, a₁, a₂]`, the form
//! that stays accurate at high orders and low cutoffs where `(b, a)` is ill-conditioned
//! (SciPy's `sos`, `zpk2sos`, `sosfilt`, `sosfilt_zi`).

use crate::{DspError, Recursion, Zpk, zpk::convolve, zpk::poly_complex};
use nalgebra::Complex;

type C = Complex<f64>;

/// A cascade of second-order sections, each `H_s(z) = (b₀ + b₁z⁻¹ + b₂z⁻²)/(1 + a₁z⁻¹ + a₂z⁻²)`.
///
/// Filtering runs each section over the whole buffer in turn, which is the same arithmetic as
/// SciPy's sample-by-sample `sosfilt` (each section's output at a sample depends only on its
/// input up to that sample), so results agree bit for bit with the same coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct Sos {
    rows: Vec<[f64; 6]>,
    stages: Vec<Recursion>,
}

impl Sos {
    /// Sections from rows `[b₀, b₁, b₂, a₀, a₁, a₂]`; `a₀` must be 1 (as SciPy requires), every
    /// value finite, at least one row.
    pub fn new(rows: Vec<[f64; 6]>) -> Result<Self, DspError> {
        if rows.is_empty() {
            return Err(DspError::BadSections {
                reason: "no sections".into(),
            });
        }
        for (i, r) in rows.iter().enumerate() {
            if let Some(j) = r.iter().position(|v| !v.is_finite()) {
                return Err(DspError::BadSections {
                    reason: format!("section {i}, coefficient {j} is {} (not finite)", r[j]),
                });
            }
            if r[3] != 1.0 {
                return Err(DspError::BadSections {
                    reason: format!("section {i} has a₀ = {}; every section's a₀ must be 1", r[3]),
                });
            }
        }
        let stages = rows
            .iter()
            .map(|r| Recursion::section(&r[..3], &r[3..]))
            .collect::<Result<_, _>>()?;
        Ok(Self { rows, stages })
    }

    /// The rows `[b₀, b₁, b₂, 1, a₁, a₂]`.
    pub fn rows(&self) -> &[[f64; 6]] {
        &self.rows
    }

    /// The number of sections.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Never true (a cascade has at least one section); for clippy's `len` convention.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The filter's taps as `sosfiltfilt` counts them for its default padding:
    /// `2·sections + 1` less the trailing zero coefficients that every section has in both
    /// `b₂` and `a₂` (an odd-order filter's first-order section).
    pub fn ntaps(&self) -> usize {
        let zb = self.rows.iter().filter(|r| r[2] == 0.0).count();
        let za = self.rows.iter().filter(|r| r[5] == 0.0).count();
        2 * self.rows.len() + 1 - zb.min(za)
    }

    pub(crate) fn stages(&self) -> &[Recursion] {
        &self.stages
    }

    /// The cascade as one transfer function `(b, a)` (products of the sections' polynomials).
    pub fn to_tf(&self) -> (Vec<f64>, Vec<f64>) {
        let mut b = vec![1.0];
        let mut a = vec![1.0];
        for r in &self.rows {
            b = convolve(&b, &r[..3]);
            a = convolve(&a, &r[3..]);
        }
        (b, a)
    }

    /// Filters `x` from rest (SciPy `sosfilt(sos, x)`).
    pub fn filter(&mut self, x: &[f64]) -> Vec<f64> {
        let mut y = x.to_vec();
        for s in &mut self.stages {
            s.reset();
            s.run_forward(&mut y);
        }
        y
    }

    /// Filters `x` from the states `zi` (one `[z₀, z₁]` per section), returning the output and
    /// the final states (SciPy `sosfilt(sos, x, zi=zi)`).
    pub fn filter_with_state(&mut self, x: &[f64], zi: &[[f64; 2]]) -> Result<(Vec<f64>, Vec<[f64; 2]>), DspError> {
        if zi.len() != self.stages.len() {
            return Err(DspError::BadInitialState {
                expected: self.stages.len(),
                got: zi.len(),
            });
        }
        let mut y = x.to_vec();
        let mut zf = Vec::with_capacity(zi.len());
        for (s, z) in self.stages.iter_mut().zip(zi) {
            s.set_state(Some(z))?;
            s.run_forward(&mut y);
            let st = s.state();
            zf.push([st[0], st[1]]);
        }
        Ok((y, zf))
    }

    /// The section states for which a unit step is already in steady state (SciPy's
    /// `sosfilt_zi`): each section's `lfilter_zi` scaled by the DC gain of the sections before it.
    pub fn steady_state(&self) -> Result<Vec<[f64; 2]>, DspError> {
        let mut scale = 1.0;
        let mut out = Vec::with_capacity(self.rows.len());
        for (r, s) in self.rows.iter().zip(&self.stages) {
            let zi = s.steady_state()?;
            out.push([scale * zi[0], scale * zi[1]]);
            scale *= (r[0] + r[1] + r[2]) / (r[3] + r[4] + r[5]);
        }
        Ok(out)
    }

    /// Sections from zeros, poles and gain as SciPy's `zpk2sos(z, p, k)` with its default
    /// pairing for digital filters ("nearest"): the pole nearest the unit circle goes into the
    /// last section with the zero nearest to it, and so on inwards; the gain goes into the
    /// first section. Odd counts get a pole and a zero at the origin.
    pub fn from_zpk(f: &Zpk) -> Result<Self, DspError> {
        let (mut z, mut p) = (f.zeros.clone(), f.poles.clone());
        if z.is_empty() && p.is_empty() {
            return Self::new(vec![[f.gain, 0.0, 0.0, 1.0, 0.0, 0.0]]);
        }
        let n = z.len().max(p.len());
        p.resize(n, C::new(0.0, 0.0));
        z.resize(n, C::new(0.0, 0.0));
        let sections = n.div_ceil(2);
        if n % 2 == 1 {
            p.push(C::new(0.0, 0.0));
            z.push(C::new(0.0, 0.0));
        }
        let mut z = cplxreal(&z)?;
        let mut p = cplxreal(&p)?;
        let mut rows = vec![[0.0; 6]; sections];
        for si in (0..sections).rev() {
            let p1 = p.remove(worst(&p, |_| true));
            let real_left = p.iter().filter(|v| v.im == 0.0).count();
            rows[si] = if p1.im == 0.0 && real_left == 0 {
                // The last real pole: with a real zero and a pole at the origin.
                let z1 = z.remove(nearest(&z, p1, Which::Real));
                section(&[z1, C::new(0.0, 0.0)], &[p1, C::new(0.0, 0.0)])
            } else if p.len() + 1 == z.len()
                && p1.im != 0.0
                && real_left == 1
                && z.iter().filter(|v| v.im == 0.0).count() == 1
            {
                // One real pole and one real zero left beside pairs: this pair takes a complex zero.
                let z1 = z.remove(nearest(&z, p1, Which::Complex));
                section(&[z1, z1.conj()], &[p1, p1.conj()])
            } else {
                let p2 = if p1.im == 0.0 {
                    p.remove(worst(&p, |v| v.im == 0.0))
                } else {
                    p1.conj()
                };
                if z.is_empty() {
                    section(&[], &[p1, p2])
                } else {
                    let z1 = z.remove(nearest(&z, p1, Which::Any));
                    if z1.im != 0.0 {
                        section(&[z1, z1.conj()], &[p1, p2])
                    } else if z.is_empty() {
                        section(&[z1], &[p1, p2])
                    } else {
                        let z2 = z.remove(nearest(&z, p1, Which::Real));
                        section(&[z1, z2], &[p1, p2])
                    }
                }
            };
        }
        for c in &mut rows[0][..3] {
            *c *= f.gain;
        }
        Self::new(rows)
    }
}

/// The index of the pole nearest the unit circle among those `keep` accepts (the first on a
/// tie, as `numpy.argmin`).
fn worst(p: &[C], keep: impl Fn(&C) -> bool) -> usize {
    let mut best: Option<(usize, f64)> = None;
    for (i, v) in p.iter().enumerate().filter(|(_, v)| keep(v)) {
        let d = (1.0 - v.norm()).abs();
        if best.is_none_or(|(_, b)| d < b) {
            best = Some((i, d));
        }
    }
    best.map_or(0, |(i, _)| i)
}

enum Which {
    Real,
    Complex,
    Any,
}

/// The index of the entry of `from` nearest `to` that is of the kind asked for.
fn nearest(from: &[C], to: C, which: Which) -> usize {
    let mut order: Vec<usize> = (0..from.len()).collect();
    order.sort_by(|&i, &j| (from[i] - to).norm().total_cmp(&(from[j] - to).norm()));
    order
        .into_iter()
        .find(|&i| match which {
            Which::Any => true,
            Which::Real => from[i].im == 0.0,
            Which::Complex => from[i].im != 0.0,
        })
        .unwrap_or(0)
}

/// One section `[b, a]` (in z, right-aligned: fewer zeros than poles means leading zeros in b)
/// from up to two zeros and two poles, gain 1 (SciPy's `_single_zpksos`).
fn section(z: &[C], p: &[C]) -> [f64; 6] {
    let mut row = [0.0; 6];
    let b = poly_complex(z);
    let a = poly_complex(p);
    for (dst, v) in row[3 - b.len()..3].iter_mut().zip(&b) {
        *dst = v.re;
    }
    for (dst, v) in row[6 - a.len()..6].iter_mut().zip(&a) {
        *dst = v.re;
    }
    row
}

/// SciPy's `_cplxreal` concatenated: one member of each conjugate pair (positive imaginary
/// part, the pair averaged), sorted by real part, then the real roots (imaginary part exactly
/// zero), sorted.
fn cplxreal(z: &[C]) -> Result<Vec<C>, DspError> {
    let tol = 100.0 * f64::EPSILON;
    let mut sorted = z.to_vec();
    sorted.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.abs().total_cmp(&b.im.abs())));
    let is_real = |v: &C| v.im.abs() <= tol * v.norm();
    let real: Vec<C> = sorted
        .iter()
        .filter(|v| is_real(v))
        .map(|v| C::new(v.re, 0.0))
        .collect();
    let pos: Vec<C> = sorted.iter().filter(|v| !is_real(v) && v.im > 0.0).copied().collect();
    let mut neg: Vec<C> = sorted.iter().filter(|v| !is_real(v) && v.im < 0.0).copied().collect();
    if pos.len() != neg.len() {
        return Err(DspError::BadSections {
            reason: "the roots do not come in conjugate pairs (a complex filter?)".into(),
        });
    }
    // Runs of equal real part are ordered by the imaginary part's magnitude, on both halves.
    let mut pos = pos;
    let mut start = 0;
    while start < pos.len() {
        let mut stop = start + 1;
        while stop < pos.len() && pos[stop].re - pos[stop - 1].re <= tol * pos[stop - 1].norm() {
            stop += 1;
        }
        pos[start..stop].sort_by(|a, b| a.im.abs().total_cmp(&b.im.abs()));
        neg[start..stop].sort_by(|a, b| a.im.abs().total_cmp(&b.im.abs()));
        start = stop;
    }
    let mut out = Vec::with_capacity(pos.len() + real.len());
    for (p, n) in pos.iter().zip(&neg) {
        if (p - n.conj()).norm() > tol * n.norm() {
            return Err(DspError::BadSections {
                reason: format!("the roots {p} and {n} are not a conjugate pair"),
            });
        }
        out.push((p + n.conj()) / 2.0);
    }
    out.extend(real);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Band, butter, butter_sos, lfilter};

    #[test]
    fn sections_filter_as_the_transfer_function_where_it_is_well_conditioned() {
        let (b, a) = butter(4, 20.0, crate::BandType::Low, 250.0).unwrap();
        let mut sos = butter_sos(4, Band::Low(20.0), 250.0).unwrap();
        let x: Vec<f64> = (0..400).map(|i| ((i * 37 % 101) as f64 / 50.0) - 1.0).collect();
        let ya = lfilter(&b, &a, &x).unwrap();
        let yb = sos.filter(&x);
        for (u, v) in ya.iter().zip(&yb) {
            assert!((u - v).abs() < 1e-12, "{u} {v}");
        }
        let (b2, a2) = sos.to_tf();
        for (u, v) in b.iter().zip(&b2).chain(a.iter().zip(&a2)) {
            assert!((u - v).abs() < 1e-12 * u.abs().max(1.0));
        }
    }

    #[test]
    fn the_steady_state_holds_a_step_still() {
        let mut sos = butter_sos(5, Band::Pass(5.0, 30.0), 250.0).unwrap();
        let zi = sos.steady_state().unwrap();
        // A band-pass passes no DC: from its steady state a unit step gives zero at once.
        let (y, _) = sos.filter_with_state(&[1.0; 50], &zi).unwrap();
        assert!(y.iter().all(|v| v.abs() < 1e-12), "{y:?}");
        let mut low = butter_sos(3, Band::Low(10.0), 250.0).unwrap();
        let zi = low.steady_state().unwrap();
        let (y, _) = low.filter_with_state(&[1.0; 50], &zi).unwrap();
        assert!(y.iter().all(|v| (v - 1.0).abs() < 1e-12), "{y:?}");
    }

    #[test]
    fn an_odd_order_has_one_first_order_section_and_fewer_taps() {
        let sos = butter_sos(3, Band::Low(10.0), 250.0).unwrap();
        assert_eq!(sos.len(), 2);
        assert_eq!(sos.ntaps(), 4, "{:?}", sos.rows());
    }

    #[test]
    fn malformed_sections_are_refused() {
        assert!(Sos::new(vec![]).is_err());
        assert!(Sos::new(vec![[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]]).is_err());
        assert!(Sos::new(vec![[1.0, f64::NAN, 0.0, 1.0, 0.0, 0.0]]).is_err());
    }
}
