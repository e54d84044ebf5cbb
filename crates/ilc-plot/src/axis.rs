//! Axes: how values map to pixels, and which ticks carry labels.

/// How an axis maps values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scale {
    /// Linear.
    #[default]
    Linear,
    /// Base-10 logarithmic; values ≤ 0 are gaps in the line.
    Log,
}

/// Which steps a linear axis's ticks take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Ticks {
    /// 1, 2 or 5 times a power of ten.
    #[default]
    Decimal,
    /// Whole numbers only (an iteration axis).
    Integer,
    /// Angles in degrees: multiples of 15°, 30°, 45°, 90°, 180° or 360°.
    Degrees,
}

/// Linear tick positions covering `[lo, hi]` at a 1-2-5 step, about `target` of them.
pub(crate) fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let span = (hi - lo).max(f64::MIN_POSITIVE);
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    multiples(lo, hi, step)
}

fn multiples(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// Degree ticks over `[lo, hi]`, about `target` of them, at a step a reader of a Bode plot
/// expects (multiples of 45° and 90° first).
pub(crate) fn degree_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    let raw = (hi - lo).max(f64::MIN_POSITIVE) / target.max(1) as f64;
    match [1.0, 5.0, 15.0, 30.0, 45.0, 90.0, 180.0, 360.0, 720.0, 1440.0]
        .iter()
        .find(|s| **s >= raw)
    {
        Some(step) => multiples(lo, hi, *step),
        None => linear_ticks(lo, hi, target),
    }
}

/// 10^e correctly rounded (10^|e| is exact up to 10^22, and one division rounds once).
fn decade(e: i32) -> f64 {
    if e >= 0 { 10f64.powi(e) } else { 1.0 / 10f64.powi(-e) }
}

/// Labelled and unlabelled (minor) ticks of a log axis over `[lo, hi]` (both > 0). Three
/// decades or more: decades (every other one on wide ranges). Fewer: 1-2-5 in each decade, as
/// the paper's Fig. 9 labels 2, 5, 10, 20, 50, 100; within a factor of ten or so every digit;
/// within a factor of two, linear steps. Always at least three labels where the range allows.
pub(crate) fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let span = (hi / lo).log10();
    let inside = |v: &f64| *v >= lo * (1.0 - 1e-9) && *v <= hi * (1.0 + 1e-9);
    let with = |mantissas: &[u32]| -> (Vec<f64>, Vec<f64>) {
        let mut major = Vec::new();
        let mut minor = Vec::new();
        for e in a..=b {
            for m in 1..10u32 {
                let v = m as f64 * decade(e);
                if mantissas.contains(&m) {
                    major.push(v);
                } else {
                    minor.push(v);
                }
            }
        }
        (
            major.into_iter().filter(inside).collect(),
            minor.into_iter().filter(inside).collect(),
        )
    };
    if span >= 3.0 {
        let stride = ((b - a) / 7 + 1).max(1);
        let mut major = Vec::new();
        let mut minor = Vec::new();
        for e in a..=b {
            let d = decade(e);
            if (e - a) % stride == 0 {
                major.push(d);
            } else {
                minor.push(d);
            }
            if b - a <= 6 {
                minor.extend((2..10).map(|m| m as f64 * d));
            }
        }
        return (
            major.into_iter().filter(inside).collect(),
            minor.into_iter().filter(inside).collect(),
        );
    }
    for set in [&[1, 2, 5][..], &[1, 2, 3, 4, 5, 6, 7, 8, 9][..]] {
        let (major, minor) = with(set);
        if major.len() >= 3 {
            return (major, minor);
        }
    }
    let t = linear_ticks(lo, hi, 4);
    (if t.len() >= 3 { t } else { linear_ticks(lo, hi, 8) }, Vec::new())
}

/// A linear tick value as a short decimal (`0.25`, `-3`, never `-0`).
pub(crate) fn fmt_linear(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.replace('-', "−") }
}

/// `10⁻³`-style labels for decades outside 1…1000, plain numbers otherwise.
pub(crate) fn fmt_log(v: f64) -> String {
    let e = v.log10().round();
    if (v / 10f64.powf(e) - 1.0).abs() > 1e-9 {
        return if (1e-3..1e4).contains(&v) {
            fmt_linear(v)
        } else {
            format!("{v:.0e}")
        };
    }
    if (0.0..=3.0).contains(&e) {
        return fmt_linear(v);
    }
    const SUP: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::from("10");
    if e < 0.0 {
        s.push('⁻');
    }
    for c in format!("{}", e.abs() as i64).chars() {
        s.push(SUP[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

/// One axis: data range → pixels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Axis {
    pub scale: Scale,
    pub ticks: Ticks,
    pub lo: f64,
    pub hi: f64,
    pub p0: f64,
    pub p1: f64,
    /// `value(lo)` and pixels per unit of `value`: computed once, not per point.
    origin: f64,
    gain: f64,
}

impl Axis {
    pub fn new(scale: Scale, ticks: Ticks, lo: f64, hi: f64, p0: f64, p1: f64) -> Self {
        let mut a = Self {
            scale,
            ticks,
            lo,
            hi,
            p0,
            p1,
            origin: 0.0,
            gain: 0.0,
        };
        let (va, vb) = (a.value(lo), a.value(hi));
        a.origin = va;
        a.gain = (p1 - p0) / (vb - va);
        a
    }

    fn value(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Linear => v,
            Scale::Log => v.log10(),
        }
    }

    /// Pixel of `v`, or None where the scale has no place for it.
    pub fn px(&self, v: f64) -> Option<f64> {
        if !v.is_finite() || (self.scale == Scale::Log && v <= 0.0) {
            return None;
        }
        Some(self.p0 + (self.value(v) - self.origin) * self.gain)
    }

    /// (labelled, minor) ticks.
    pub fn ticks(&self) -> (Vec<f64>, Vec<f64>) {
        if self.scale == Scale::Log {
            return log_ticks(self.lo, self.hi);
        }
        let n = (((self.p1 - self.p0).abs() / 55.0).round() as usize).clamp(3, 10);
        let pick = |n: usize| match self.ticks {
            Ticks::Degrees => degree_ticks(self.lo, self.hi, n),
            _ => linear_ticks(self.lo, self.hi, n),
        };
        let mut t = pick(n);
        // A 1-2-5 step can leave a short axis one tick: ask for a finer one.
        if t.len() < 3 {
            t = pick(2 * n);
        }
        if self.ticks == Ticks::Integer {
            t.retain(|v| v.fract() == 0.0);
            if t.len() < 2 {
                t = (self.lo.ceil() as i64..=self.hi.floor() as i64)
                    .map(|v| v as f64)
                    .collect();
            }
        }
        (t, Vec::new())
    }

    pub fn label(&self, v: f64) -> String {
        match self.scale {
            Scale::Linear => fmt_linear(v),
            Scale::Log => fmt_log(v),
        }
    }
}

/// The range of the values a scale can show, padded by `pad` of its span (in log space for a
/// log scale); None without any.
pub(crate) fn range(values: impl Iterator<Item = f64>, scale: Scale, pad: f64) -> Option<(f64, f64)> {
    let ok = |v: &f64| v.is_finite() && (scale == Scale::Linear || *v > 0.0);
    let (lo, hi) = values
        .filter(ok)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !lo.is_finite() {
        return None;
    }
    Some(match scale {
        Scale::Linear => {
            let (lo, hi) = if hi - lo < 1e-300 {
                (lo - 1.0, hi + 1.0)
            } else {
                (lo, hi)
            };
            let p = pad * (hi - lo);
            (lo - p, hi + p)
        }
        Scale::Log => {
            let (a, b) = (lo.log10(), hi.log10());
            let (a, b) = if b - a < 1e-12 { (a - 0.5, b + 0.5) } else { (a, b) };
            let p = pad * (b - a);
            (10f64.powf(a - p), 10f64.powf(b + p))
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x / y - 1.0).abs() < 1e-12)
    }

    #[test]
    fn linear_ticks_are_round_and_cover_the_range() {
        assert_eq!(linear_ticks(0.0, 6.0, 6), vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let t = linear_ticks(-0.23, 0.31, 6);
        assert!(t.iter().all(|v| (v * 10.0 - (v * 10.0).round()).abs() < 1e-9), "{t:?}");
        assert!(t[0] >= -0.23 && *t.last().unwrap() <= 0.31 && t.len() >= 4, "{t:?}");
        assert_eq!(fmt_linear(-0.5), "−0.5");
        assert_eq!(fmt_linear(-0.0000001), "0");
    }

    #[test]
    fn log_ticks_label_decades_on_wide_ranges_and_1_2_5_on_narrow_ones() {
        let (major, minor) = log_ticks(3e-4, 2.0);
        assert!(close(&major, &[1e-3, 1e-2, 1e-1, 1.0]), "{major:?}");
        let has = |v: f64| minor.iter().any(|m| (m / v - 1.0).abs() < 1e-12);
        assert!(has(5e-4) && has(3e-3) && has(2.0) && !has(2e-4), "{minor:?}");
        // The error reduction of a run: 1.3 … 110 % (padded), as the paper's Fig. 9 labels it.
        let (major, _) = log_ticks(1.0, 150.0);
        assert!(close(&major, &[1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]), "{major:?}");
        // Within a factor of six: every digit.
        assert!(close(&log_ticks(1.5, 9.0).0, &[2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]));
        // Within a factor of 1.5: linear steps, still three labels or more.
        let (major, minor) = log_ticks(1.1, 1.6);
        assert!(major.len() >= 3 && minor.is_empty(), "{major:?}");
        // Eighteen decades: every third labelled, no minor per-digit ticks.
        let (major, minor) = log_ticks(1e-12, 1e6);
        assert_eq!(major.len(), 7);
        assert!(minor.iter().all(|v| (v.log10() - v.log10().round()).abs() < 1e-12));
        assert_eq!(fmt_log(1e-3), "10⁻³");
        assert_eq!(fmt_log(1e5), "10⁵");
        assert_eq!(fmt_log(10.0), "10");
        assert_eq!(fmt_log(20.0), "20");
    }

    #[test]
    fn every_log_range_gets_three_labels() {
        for i in 0..400 {
            let lo = 10f64.powf(-6.0 + 0.037 * i as f64);
            for f in [1.05, 1.3, 2.0, 3.7, 9.0, 30.0, 200.0, 1e3, 1e5] {
                let (major, _) = log_ticks(lo, lo * f);
                assert!(major.len() >= 3, "{lo} × {f}: {major:?}");
                assert!(
                    major
                        .iter()
                        .all(|v| *v >= lo * (1.0 - 1e-9) && *v <= lo * f * (1.0 + 1e-9))
                );
            }
        }
    }

    #[test]
    fn phase_ticks_are_multiples_of_45_or_90_degrees() {
        let t = degree_ticks(-380.0, 10.0, 5);
        assert_eq!(t, vec![-360.0, -270.0, -180.0, -90.0, 0.0]);
        let t = degree_ticks(-100.0, 5.0, 5);
        assert!(t.iter().all(|v| v % 45.0 == 0.0 || v % 30.0 == 0.0), "{t:?}");
    }
}
