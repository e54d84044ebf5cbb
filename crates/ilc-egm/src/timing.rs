//! Cycle timing statistics: what the report says about keeping the 4 ms pace.

use std::time::Duration;

/// The longest wait any setting may ask for: one hour. A controller that has not started, a
/// pause between sessions or a listen longer than that is a typo, and a value such as 1e300
/// would not even be a `Duration` (the conversion panics).
pub const MAX_WAIT_S: f64 = 3600.0;

/// `s` seconds as a `Duration`, never panicking: NaN and negatives are zero, and anything past
/// a day is a day (settings are refused past [`MAX_WAIT_S`] before they get here; this is the
/// backstop for values from recordings and arithmetic).
pub fn secs(s: f64) -> Duration {
    Duration::try_from_secs_f64(s.clamp(0.0, 86_400.0)).unwrap_or(Duration::ZERO)
}

/// The `q`-quantile (0–1) of `values` by nearest rank; NaN when empty.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v: Vec<f64> = values.to_vec();
    // In place (a stable sort takes scratch memory beyond a few hundred values): with a total
    // order, equal values are the same bits, so the result is the stable sort's.
    v.sort_unstable_by(f64::total_cmp);
    let rank = ((q.clamp(0.0, 1.0) * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

/// Timing of one trial's link, ms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleStats {
    /// Median time between consecutive messages.
    pub period_p50_ms: f64,
    /// 99th percentile of the same.
    pub period_p99_ms: f64,
    /// 99th percentile of |period − nominal|.
    pub jitter_p99_ms: f64,
    /// Median time from receiving a message to its reply leaving.
    pub reply_p50_ms: f64,
    /// 99th percentile of the same.
    pub reply_p99_ms: f64,
    /// 99.9th percentile of the same.
    pub reply_p999_ms: f64,
}

impl CycleStats {
    /// From the periods between consecutive messages and the reply latencies (s), against the
    /// nominal cycle (s).
    pub fn new(periods_s: &[f64], replies_s: &[f64], nominal_s: f64) -> Self {
        let ms = |v: f64| v * 1e3;
        let jitter: Vec<f64> = periods_s.iter().map(|p| (p - nominal_s).abs()).collect();
        Self {
            period_p50_ms: ms(quantile(periods_s, 0.5)),
            period_p99_ms: ms(quantile(periods_s, 0.99)),
            jitter_p99_ms: ms(quantile(&jitter, 0.99)),
            reply_p50_ms: ms(quantile(replies_s, 0.5)),
            reply_p99_ms: ms(quantile(replies_s, 0.99)),
            reply_p999_ms: ms(quantile(replies_s, 0.999)),
        }
    }
}
