//! Lines on screen: clipped to the plot area and thinned to what a screen shows.

use crate::axis::Axis;

/// Pixel points of one line, split at gaps, thinned to what a screen shows: where x only grows
/// (a time series), each pixel column keeps its first, lowest, highest and last point, so the
/// drawn envelope is exact; elsewhere (a path) a point closer than 0.4 px to the last kept is
/// dropped.
pub(crate) fn pixel_runs(x: &[f64], y: &[f64], xa: &Axis, ya: &Axis) -> Vec<Vec<(f64, f64)>> {
    let area = (xa.p0.min(xa.p1), xa.p0.max(xa.p1), ya.p0.min(ya.p1), ya.p0.max(ya.p1));
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    let mut prev: Option<(f64, f64)> = None;
    for (x, y) in x.iter().zip(y) {
        let Some(p) = xa.px(*x).zip(ya.px(*y)) else {
            prev = None;
            continue;
        };
        match prev {
            // A lone point (the first of a run) is kept where the area holds it.
            None if inside(p, area) => {
                if !run.is_empty() {
                    runs.push(std::mem::take(&mut run));
                }
                run.push(p);
            }
            None => {}
            Some(q) => match clip((q, p), area) {
                Some((a, b)) => {
                    if run.last() != Some(&a) {
                        if !run.is_empty() {
                            runs.push(std::mem::take(&mut run));
                        }
                        run.push(a);
                    }
                    run.push(b);
                }
                None => {
                    if !run.is_empty() {
                        runs.push(std::mem::take(&mut run));
                    }
                }
            },
        }
        prev = Some(p);
    }
    if !run.is_empty() {
        runs.push(run);
    }
    let monotone = runs.iter().all(|r| r.windows(2).all(|w| w[1].0 >= w[0].0));
    runs.into_iter()
        .map(|r| if monotone { thin_columns(&r) } else { thin_distance(&r) })
        .collect()
}

pub(crate) fn inside(p: (f64, f64), (x0, x1, y0, y1): (f64, f64, f64, f64)) -> bool {
    p.0 >= x0 && p.0 <= x1 && p.1 >= y0 && p.1 <= y1
}

/// The part of segment `a → b` inside the rectangle (Liang–Barsky), or None. Lines are clipped
/// here rather than by an SVG clip: a clip path needs an id, and ids collide when figures are
/// inlined side by side into one page (a nested `<svg>` clips too, at a renderer's layer cost).
pub(crate) fn clip(
    (a, b): ((f64, f64), (f64, f64)),
    (x0, x1, y0, y1): (f64, f64, f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, a.0 - x0), (dx, x1 - a.0), (-dy, a.1 - y0), (dy, y1 - a.1)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            a
        } else if t == 1.0 {
            b
        } else {
            (a.0 + t * dx, a.1 + t * dy)
        }
    };
    Some((at(t0), at(t1)))
}

fn thin_columns(r: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(r.len().min(4096));
    let mut i = 0;
    while i < r.len() {
        let col = r[i].0.floor();
        let mut j = i;
        let (mut lo, mut hi) = (i, i);
        while j < r.len() && r[j].0.floor() == col {
            if r[j].1 < r[lo].1 {
                lo = j;
            }
            if r[j].1 > r[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut keep = [i, lo, hi, j - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(r[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

fn thin_distance(r: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(r.len().min(4096));
    for (k, p) in r.iter().enumerate() {
        let far = out
            .last()
            .is_none_or(|q| (p.0 - q.0).abs() > 0.4 || (p.1 - q.1).abs() > 0.4);
        if far || k + 1 == r.len() {
            out.push(*p);
        }
    }
    out
}

/// Points every `step` px along each run's segments (and its vertices): what a legend would
/// hide if placed over them.
pub(crate) fn sample_runs(runs: &[Vec<(f64, f64)>], step: f64, out: &mut Vec<(f64, f64)>) {
    for run in runs {
        for w in run.windows(2) {
            let (p, q) = (w[0], w[1]);
            let d = ((q.0 - p.0).powi(2) + (q.1 - p.1).powi(2)).sqrt();
            let n = ((d / step).ceil() as usize).max(1);
            out.extend((0..n).map(|i| {
                let f = i as f64 / n as f64;
                (p.0 + f * (q.0 - p.0), p.1 + f * (q.1 - p.1))
            }));
        }
        out.extend(run.last());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::axis::{Scale, Ticks};

    fn axis(lo: f64, hi: f64, p0: f64, p1: f64) -> Axis {
        Axis::new(Scale::Linear, Ticks::Decimal, lo, hi, p0, p1)
    }

    #[test]
    fn thinning_keeps_each_columns_extremes() {
        // 10 000 samples of a sawtooth over 200 px: the thinned line keeps every peak.
        let x: Vec<f64> = (0..10_000).map(|i| i as f64).collect();
        let y: Vec<f64> = (0..10_000).map(|i| (i % 50) as f64).collect();
        let runs = pixel_runs(&x, &y, &axis(0.0, 9_999.0, 0.0, 200.0), &axis(0.0, 49.0, 100.0, 0.0));
        let pts = &runs[0];
        assert!(pts.len() <= 4 * 201, "{}", pts.len());
        let top = pts.iter().filter(|p| p.1 < 1e-9).count();
        let bottom = pts.iter().filter(|p| (p.1 - 100.0).abs() < 1e-9).count();
        assert!(top >= 190 && bottom >= 190, "{top} {bottom}");
    }

    #[test]
    fn lines_are_clipped_to_the_plot_area() {
        let area = (0.0, 10.0, 0.0, 10.0);
        assert_eq!(clip(((-5.0, 5.0), (5.0, 5.0)), area), Some(((0.0, 5.0), (5.0, 5.0))));
        assert_eq!(clip(((5.0, -5.0), (5.0, 15.0)), area), Some(((5.0, 0.0), (5.0, 10.0))));
        assert_eq!(clip(((-5.0, -5.0), (-1.0, 20.0)), area), None);
        // A line leaving the area and coming back is two runs.
        let runs = pixel_runs(
            &[0.0, 1.0, 2.0, 3.0, 4.0],
            &[0.5, 0.5, 9.0, 0.5, 0.5],
            &axis(0.0, 4.0, 0.0, 4.0),
            &axis(0.0, 1.0, 0.0, 1.0),
        );
        assert_eq!(runs.len(), 2, "{runs:?}");
        assert!(runs.iter().flatten().all(|p| p.1 <= 1.0 && p.1 >= 0.0));
    }

    #[test]
    fn samples_along_a_segment_are_no_further_apart_than_asked() {
        let mut out = Vec::new();
        sample_runs(&[vec![(0.0, 0.0), (10.0, 0.0)]], 2.0, &mut out);
        assert_eq!(out.len(), 6);
        assert!(out.windows(2).all(|w| (w[1].0 - w[0].0) <= 2.0 + 1e-12));
    }
}
