//! Filters as zeros, poles and gain, and the Butterworth design in that form (as SciPy's
//! `butter(..., output='zpk')`): the analog prototype, the band transformations and the
//! bilinear transform, in the order and arithmetic SciPy uses, so the coefficients agree to
//! rounding.

use crate::DspError;
use nalgebra::Complex;
use std::f64::consts::PI;

type C = Complex<f64>;

/// A transfer function as zeros, poles and gain: `H(s)` or `H(z) = k Π(z − zᵢ) / Π(z − pᵢ)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Zpk {
    /// The zeros (conjugate pairs for a real filter).
    pub zeros: Vec<C>,
    /// The poles (conjugate pairs for a real filter).
    pub poles: Vec<C>,
    /// The gain `k`.
    pub gain: f64,
}

/// Which band a filter passes, with its edge frequencies (Hz for a digital design, rad/s for
/// an analog one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Band {
    /// Passes below the edge.
    Low(f64),
    /// Passes above the edge.
    High(f64),
    /// Passes between the two edges.
    Pass(f64, f64),
    /// Stops between the two edges.
    Stop(f64, f64),
}

impl Band {
    fn edges(&self) -> Vec<f64> {
        match *self {
            Band::Low(w) | Band::High(w) => vec![w],
            Band::Pass(lo, hi) | Band::Stop(lo, hi) => vec![lo, hi],
        }
    }

    fn with_edges(&self, e: &[f64]) -> Band {
        match self {
            Band::Low(_) => Band::Low(e[0]),
            Band::High(_) => Band::High(e[0]),
            Band::Pass(..) => Band::Pass(e[0], e[1]),
            Band::Stop(..) => Band::Stop(e[0], e[1]),
        }
    }
}

/// The order-`n` analog Butterworth prototype (−3 dB at 1 rad/s): poles `−exp(iπm/2n)`,
/// `m = −n+1, −n+3, …, n−1`, no zeros, gain 1 (SciPy's `buttap`).
pub fn buttap(order: usize) -> Result<Zpk, DspError> {
    if order == 0 {
        return Err(DspError::ZeroOrder);
    }
    let n = order as f64;
    let poles = (0..order)
        .map(|i| {
            let m = -(n - 1.0) + 2.0 * i as f64;
            -C::new(0.0, PI * m / (2.0 * n)).exp()
        })
        .collect();
    Ok(Zpk {
        zeros: Vec::new(),
        poles,
        gain: 1.0,
    })
}

/// A digital Butterworth filter of `order` for `band` (edges in Hz, strictly between 0 and
/// the Nyquist frequency `fs_hz / 2`, a band's edges increasing), as
/// `scipy.signal.butter(order, edges, btype, output='zpk', fs=fs_hz)`: the prototype
/// transformed at the pre-warped edges `4 tan(π Wn / 2)` (Wn = edge / Nyquist) and mapped by
/// the bilinear transform at fs = 2.
pub fn butter_zpk(order: usize, band: Band, fs_hz: f64) -> Result<Zpk, DspError> {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(DspError::BadSampleRate { fs_hz });
    }
    let nyquist_hz = fs_hz / 2.0;
    let edges = band.edges();
    for &e in &edges {
        if !(e.is_finite() && e > 0.0 && e < nyquist_hz) {
            return Err(DspError::CutoffOutOfRange {
                cutoff_hz: e,
                nyquist_hz,
            });
        }
    }
    check_increasing(&edges)?;
    // SciPy normalises to fs = 2: Wn = 2 · edge / fs, pre-warped to 2 · 2 · tan(π Wn / 2).
    let warped: Vec<f64> = edges
        .iter()
        .map(|e| 2.0 * e / fs_hz)
        .map(|wn| 2.0 * 2.0 * (PI * wn / 2.0).tan())
        .collect();
    let analog = transform(buttap(order)?, band.with_edges(&warped));
    Ok(bilinear(&analog, 2.0))
}

/// An analog Butterworth filter of `order` for `band` (edges in rad/s, positive, a band's
/// increasing), as `scipy.signal.butter(order, edges, btype, analog=True, output='zpk')`.
pub fn butter_analog_zpk(order: usize, band: Band) -> Result<Zpk, DspError> {
    let edges = band.edges();
    for &e in &edges {
        if !(e.is_finite() && e > 0.0) {
            return Err(DspError::CutoffOutOfRange {
                cutoff_hz: e,
                nyquist_hz: f64::INFINITY,
            });
        }
    }
    check_increasing(&edges)?;
    Ok(transform(buttap(order)?, band))
}

fn check_increasing(edges: &[f64]) -> Result<(), DspError> {
    match edges {
        [lo, hi] if lo >= hi => Err(DspError::BadBandEdges { low: *lo, high: *hi }),
        _ => Ok(()),
    }
}

/// The low-pass prototype moved to `band` (edges already in the analog domain, rad/s):
/// SciPy's `lp2lp_zpk`, `lp2hp_zpk`, `lp2bp_zpk` (`wo = √(w₁w₂)`, `bw = w₂ − w₁`), `lp2bs_zpk`.
fn transform(proto: Zpk, band: Band) -> Zpk {
    let Zpk {
        zeros: z,
        poles: p,
        gain: k,
    } = proto;
    let degree = p.len() - z.len();
    match band {
        Band::Low(wo) => Zpk {
            zeros: z.iter().map(|z| z * wo).collect(),
            poles: p.iter().map(|p| p * wo).collect(),
            gain: k * wo.powf(degree as f64),
        },
        Band::High(wo) => {
            let mut zeros: Vec<C> = z.iter().map(|z| C::from(wo) / z).collect();
            zeros.extend(std::iter::repeat_n(C::new(0.0, 0.0), degree));
            Zpk {
                zeros,
                poles: p.iter().map(|p| C::from(wo) / p).collect(),
                gain: k * (product(z.iter().map(|z| -z)) / product(p.iter().map(|p| -p))).re,
            }
        }
        Band::Pass(lo, hi) => {
            let (wo, bw) = ((lo * hi).sqrt(), hi - lo);
            let shift = |r: &C| -> (C, C) {
                let r = r * bw / 2.0;
                let s = (r * r - wo * wo).sqrt();
                (r + s, r - s)
            };
            let mut zeros = split(z.iter().map(shift));
            zeros.extend(std::iter::repeat_n(C::new(0.0, 0.0), degree));
            Zpk {
                zeros,
                poles: split(p.iter().map(shift)),
                gain: k * bw.powf(degree as f64),
            }
        }
        Band::Stop(lo, hi) => {
            let (wo, bw) = ((lo * hi).sqrt(), hi - lo);
            let shift = |r: &C| -> (C, C) {
                let r = C::from(bw / 2.0) / r;
                let s = (r * r - wo * wo).sqrt();
                (r + s, r - s)
            };
            let mut zeros = split(z.iter().map(shift));
            zeros.extend(std::iter::repeat_n(C::new(0.0, wo), degree));
            zeros.extend(std::iter::repeat_n(C::new(0.0, -wo), degree));
            Zpk {
                zeros,
                poles: split(p.iter().map(shift)),
                gain: k * (product(z.iter().map(|z| -z)) / product(p.iter().map(|p| -p))).re,
            }
        }
    }
}

/// `[a₀ …, b₀ …]` from pairs `(aᵢ, bᵢ)`: SciPy's `concatenate((r + s, r − s))`.
fn split(pairs: impl Iterator<Item = (C, C)>) -> Vec<C> {
    let (plus, minus): (Vec<C>, Vec<C>) = pairs.unzip();
    plus.into_iter().chain(minus).collect()
}

fn product(it: impl Iterator<Item = C>) -> C {
    it.fold(C::new(1.0, 0.0), |acc, v| acc * v)
}

/// The bilinear transform `s = 2 fs (z − 1)/(z + 1)` (SciPy's `bilinear_zpk`): zeros at
/// infinity map to z = −1.
pub fn bilinear(analog: &Zpk, fs: f64) -> Zpk {
    let fs2 = C::from(2.0 * fs);
    let degree = analog.poles.len().saturating_sub(analog.zeros.len());
    let mut zeros: Vec<C> = analog.zeros.iter().map(|z| (fs2 + z) / (fs2 - z)).collect();
    zeros.extend(std::iter::repeat_n(C::new(-1.0, 0.0), degree));
    let poles = analog.poles.iter().map(|p| (fs2 + p) / (fs2 - p)).collect();
    let gain = analog.gain
        * (product(analog.zeros.iter().map(|z| fs2 - z)) / product(analog.poles.iter().map(|p| fs2 - p))).re;
    Zpk { zeros, poles, gain }
}

impl Zpk {
    /// The transfer function `(b, a)` in descending powers (SciPy's `zpk2tf`): `b = k·poly(z)`,
    /// `a = poly(p)`, real parts (the roots come in conjugate pairs, so the imaginary parts are
    /// rounding).
    pub fn to_tf(&self) -> (Vec<f64>, Vec<f64>) {
        let b = poly(&self.zeros).into_iter().map(|c| self.gain * c).collect();
        (b, poly(&self.poles))
    }
}

/// Real coefficients of `Π (x − rᵢ)` in descending powers, by repeated convolution with
/// `[1, −rᵢ]` as `numpy.poly` (roots in conjugate pairs: the imaginary parts cancel to rounding).
pub(crate) fn poly(roots: &[C]) -> Vec<f64> {
    poly_complex(roots).into_iter().map(|v| v.re).collect()
}

/// [`poly`] before taking real parts.
pub(crate) fn poly_complex(roots: &[C]) -> Vec<C> {
    let mut c = vec![C::new(1.0, 0.0)];
    for r in roots {
        c.push(C::new(0.0, 0.0));
        for k in (1..c.len()).rev() {
            let prev = c[k - 1];
            c[k] -= r * prev;
        }
    }
    c
}

/// The product of two polynomials (coefficient vectors in the same power order).
pub(crate) fn convolve(x: &[f64], h: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len() + h.len() - 1];
    for (i, xi) in x.iter().enumerate() {
        for (j, hj) in h.iter().enumerate() {
            y[i + j] += xi * hj;
        }
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_band_pass_doubles_the_order_and_keeps_the_zeros_at_dc_and_nyquist() {
        let f = butter_zpk(3, Band::Pass(10.0, 40.0), 250.0).unwrap();
        assert_eq!((f.zeros.len(), f.poles.len()), (6, 6));
        let at = |x: f64| f.zeros.iter().filter(|z| (*z - C::from(x)).norm() < 1e-12).count();
        assert_eq!((at(1.0), at(-1.0)), (3, 3));
        assert!(f.poles.iter().all(|p| p.norm() < 1.0), "stable");
    }

    #[test]
    fn a_band_stop_puts_its_zeros_on_the_unit_circle_at_the_centre() {
        let f = butter_zpk(2, Band::Stop(20.0, 30.0), 250.0).unwrap();
        for z in &f.zeros {
            assert!((z.norm() - 1.0).abs() < 1e-12, "{z}");
        }
        // The zeros sit at the pre-warped geometric centre, mapped back: one frequency.
        let w: Vec<f64> = f.zeros.iter().map(|z| z.arg().abs()).collect();
        assert!(w.iter().all(|v| (v - w[0]).abs() < 1e-9), "{w:?}");
    }

    #[test]
    fn bad_edges_are_refused() {
        assert!(matches!(
            butter_zpk(2, Band::Pass(40.0, 10.0), 250.0),
            Err(DspError::BadBandEdges { .. })
        ));
        assert!(matches!(
            butter_zpk(2, Band::Low(125.0), 250.0),
            Err(DspError::CutoffOutOfRange { .. })
        ));
        assert!(matches!(
            butter_zpk(0, Band::Low(10.0), 250.0),
            Err(DspError::ZeroOrder)
        ));
        assert!(butter_analog_zpk(2, Band::High(-1.0)).is_err());
    }
}
