//! The default motion: the tip swings out and back twice, rest to rest.

use ilc_core::{Channel, SignalError, Signals};

/// Tip reference `x, y` (m) for an arm of `length` m: the hub angle goes 0 → +`amplitude` → 0 →
/// −`amplitude` → 0 with cosine (smooth-acceleration) profiles of `move_s` s each, after a
/// 0.5 s rest, then rests until `duration_s`.
pub fn swing(length: f64, amplitude: f64, move_s: f64, duration_s: f64, ts: f64) -> Result<Signals, SignalError> {
    let n = (duration_s / ts).round() as usize;
    let angle = |t: f64| {
        let t = t - 0.5;
        if t <= 0.0 || t >= 4.0 * move_s {
            return 0.0;
        }
        let seg = (t / move_s).floor();
        let frac = t / move_s - seg;
        let s = 0.5 - 0.5 * (std::f64::consts::PI * frac).cos();
        let (from, to) = match seg as usize {
            0 => (0.0, amplitude),
            1 => (amplitude, 0.0),
            2 => (0.0, -amplitude),
            _ => (-amplitude, 0.0),
        };
        from + (to - from) * s
    };
    let th: Vec<f64> = (0..n).map(|i| angle(i as f64 * ts)).collect();
    Signals::new(
        ts,
        vec![
            Channel::new("x", "m", th.iter().map(|a| length * a.cos()).collect()),
            Channel::new("y", "m", th.iter().map(|a| length * a.sin()).collect()),
        ],
    )
}

/// The default: ±0.3 rad swings of 0.6 s each, 6 s at the robot's sample time.
pub fn default_path(length: f64, ts: f64) -> Signals {
    swing(length, 0.3, 0.6, 6.0, ts).expect("the default path is valid")
}
