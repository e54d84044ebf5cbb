//! Colours: a palette for unrelated lines and a ramp for lines ordered by iteration.

/// Colours of lines without one: distinguishable, and readable on white.
pub const PALETTE: [&str; 8] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

/// A colour on a perceptually ordered ramp (viridis' anchors, dark violet → yellow-green) for
/// `t` in [0, 1].
pub fn ramp(t: f64) -> String {
    const ANCHORS: [(f64, f64, f64); 6] = [
        (68.0, 1.0, 84.0),
        (65.0, 68.0, 135.0),
        (42.0, 120.0, 142.0),
        (34.0, 168.0, 132.0),
        (122.0, 209.0, 81.0),
        (200.0, 215.0, 40.0),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let s = t * (ANCHORS.len() - 1) as f64;
    let i = (s.floor() as usize).min(ANCHORS.len() - 2);
    let f = s - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let mix = |p: f64, q: f64| (p + f * (q - p)).round() as u8;
    format!("#{:02x}{:02x}{:02x}", mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour of the `rank`-th of `count` iterations drawn, evenly spread on the ramp and
/// reversed: the first light (but not the ramp's yellow, which vanishes on white), the last
/// the darkest, because the last iteration is the result a reader looks for.
pub fn iteration_color(rank: usize, count: usize) -> String {
    let f = if count <= 1 {
        1.0
    } else {
        rank as f64 / (count - 1) as f64
    };
    ramp(0.8 * (1.0 - f))
}

/// The stroke width of the `rank`-th of `count` iterations: the last one widest.
pub fn iteration_width(rank: usize, count: usize) -> f64 {
    if rank + 1 == count { 2.0 } else { 1.2 }
}

/// Relative luminance-like weight of a `#rrggbb` colour (0 black … 255 white).
pub fn luminance(color: &str) -> f64 {
    let v = u32::from_str_radix(color.trim_start_matches('#'), 16).unwrap_or(0);
    0.2126 * ((v >> 16) & 255) as f64 + 0.7152 * ((v >> 8) & 255) as f64 + 0.0722 * (v & 255) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ramp_runs_dark_to_light() {
        let l: Vec<f64> = (0..=10).map(|i| luminance(&ramp(i as f64 / 10.0))).collect();
        assert!(l.windows(2).all(|w| w[1] > w[0]), "{l:?}");
        assert_eq!(ramp(f64::NAN), ramp(0.0));
    }

    #[test]
    fn the_last_iteration_is_the_strongest() {
        for count in [2, 5, 11] {
            let l: Vec<f64> = (0..count).map(|r| luminance(&iteration_color(r, count))).collect();
            assert!(l.windows(2).all(|w| w[1] < w[0]), "{l:?}");
            // The first is still readable on white.
            assert!(l[0] < 200.0, "{l:?}");
            assert!(iteration_width(count - 1, count) > iteration_width(0, count));
        }
        assert_eq!(iteration_color(0, 1), ramp(0.0));
    }
}
