//! Test paths: the paper's small closed CCW rectangle, a circle, or a path read from CSV.

use ilc_core::{Channel, SignalError, Signals};
use std::path::Path;
use thiserror::Error;

/// A path that cannot be built or read.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum PathError {
    /// The motion does not fit in the trial.
    #[error("the motion takes {needed_s:.3} s, more than the trial's {duration_s:.3} s")]
    TooLong {
        /// Time the motion needs, s.
        needed_s: f64,
        /// Trial duration, s.
        duration_s: f64,
    },
    /// A parameter is out of range.
    #[error("path parameter `{field}`: {reason}")]
    Parameter {
        /// The parameter.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// A CSV path file is malformed.
    #[error("{file}:{line}: {reason}")]
    Csv {
        /// The file.
        file: String,
        /// 1-based line (header = 1).
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// The result is not a valid signal.
    #[error(transparent)]
    Signal(#[from] SignalError),
}

/// Timing of the motion: trapezoidal speed profile from rest to rest on each segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Profile {
    /// Programmed speed, m/s (paper: 0.1).
    pub speed: f64,
    /// Acceleration, m/s² (2).
    pub accel: f64,
    /// Rest before the motion starts, s.
    pub dwell_start_s: f64,
    /// Whole trial, s (6 s = 1500 samples at 250 Hz); the tool rests at the end until then.
    pub duration_s: f64,
    /// Sample time, s.
    pub sample_time_s: f64,
}

impl Default for Profile {
    fn default() -> Self {
        Self {
            speed: 0.1,
            accel: 2.0,
            dwell_start_s: 0.5,
            duration_s: 6.0,
            sample_time_s: 0.004,
        }
    }
}

/// A piece of geometry traversed from rest to rest.
#[derive(Debug, Clone, Copy)]
enum Piece {
    Line {
        from: [f64; 2],
        to: [f64; 2],
    },
    Arc {
        center: [f64; 2],
        radius: f64,
        start: f64,
        sweep: f64,
    },
}

impl Piece {
    fn length(&self) -> f64 {
        match *self {
            Piece::Line { from, to } => (to[0] - from[0]).hypot(to[1] - from[1]),
            Piece::Arc { radius, sweep, .. } => radius * sweep.abs(),
        }
    }

    fn at(&self, fraction: f64) -> [f64; 2] {
        match *self {
            Piece::Line { from, to } => [
                from[0] + fraction * (to[0] - from[0]),
                from[1] + fraction * (to[1] - from[1]),
            ],
            Piece::Arc {
                center,
                radius,
                start,
                sweep,
            } => {
                let a = start + fraction * sweep;
                [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
            }
        }
    }
}

/// Distance travelled at time `t` of a rest-to-rest trapezoidal move of length `d`; returns
/// `(s, total_time)`.
fn trapezoid(d: f64, v: f64, a: f64, t: f64) -> (f64, f64) {
    let (ta, vp) = if v * v / a > d {
        ((d / a).sqrt(), (d * a).sqrt())
    } else {
        (v / a, v)
    };
    let cruise = (d - vp * ta) / vp;
    let total = 2.0 * ta + cruise;
    let s = if t <= 0.0 {
        0.0
    } else if t < ta {
        0.5 * a * t * t
    } else if t < ta + cruise {
        0.5 * vp * ta + vp * (t - ta)
    } else if t < total {
        let r = total - t;
        d - 0.5 * a * r * r
    } else {
        d
    };
    (s, total)
}

fn sample(pieces: &[Piece], z: f64, p: &Profile) -> Result<Signals, PathError> {
    let pos = |field, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(PathError::Parameter {
                field,
                reason: format!("{v} must be positive and finite"),
            })
        }
    };
    pos("speed", p.speed)?;
    pos("accel", p.accel)?;
    pos("duration_s", p.duration_s)?;
    pos("sample_time_s", p.sample_time_s)?;
    if p.dwell_start_s.is_nan() || p.dwell_start_s < 0.0 {
        return Err(PathError::Parameter {
            field: "dwell_start_s",
            reason: "must be non-negative".into(),
        });
    }
    let times: Vec<f64> = pieces
        .iter()
        .map(|c| trapezoid(c.length(), p.speed, p.accel, 0.0).1)
        .collect();
    let needed_s = p.dwell_start_s + times.iter().sum::<f64>();
    if needed_s > p.duration_s {
        return Err(PathError::TooLong {
            needed_s,
            duration_s: p.duration_s,
        });
    }
    let n = (p.duration_s / p.sample_time_s).round() as usize;
    let (mut x, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let mut t = i as f64 * p.sample_time_s - p.dwell_start_s;
        let mut point = pieces[0].at(0.0);
        for (piece, &dt) in pieces.iter().zip(&times) {
            let (s, _) = trapezoid(piece.length(), p.speed, p.accel, t.min(dt));
            point = piece.at(if piece.length() > 0.0 { s / piece.length() } else { 1.0 });
            if t < dt {
                break;
            }
            t -= dt;
        }
        x.push(point[0]);
        y.push(point[1]);
    }
    Ok(Signals::new(
        p.sample_time_s,
        vec![
            Channel::new("x", "m", x),
            Channel::new("y", "m", y),
            Channel::new("z", "m", vec![z; n]),
        ],
    )?)
}

/// The paper's test path (GANTRY_TAU_MODEL.md): the rectangle (1362, −884) → (1372, −884) →
/// (1372, −872) → (1362, −872) mm, counter-clockwise seen from +Z, at z = 550 mm, stopping at
/// every corner, traversed `loops` times (default 2) after a 0.5 s rest, 6 s in all.
pub fn rectangle(
    corner_min: [f64; 2],
    corner_max: [f64; 2],
    z: f64,
    loops: usize,
    profile: &Profile,
) -> Result<Signals, PathError> {
    if loops == 0 {
        return Err(PathError::Parameter {
            field: "loops",
            reason: "at least one loop".into(),
        });
    }
    let [x0, y0] = corner_min;
    let [x1, y1] = corner_max;
    let c = [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]];
    let one: Vec<Piece> = c.windows(2).map(|w| Piece::Line { from: w[0], to: w[1] }).collect();
    let pieces: Vec<Piece> = one.iter().copied().cycle().take(4 * loops).collect();
    sample(&pieces, z, profile)
}

/// The default test path: [`rectangle`] with the paper's corners, z = 0.55 m, 2 loops, 6 s,
/// sampled at 250 Hz (the paper's controller).
pub fn default_path() -> Signals {
    default_path_at(Profile::default().sample_time_s)
}

/// [`default_path`] sampled every `sample_time_s` s (a robot configured at another rate).
pub fn default_path_at(sample_time_s: f64) -> Signals {
    let profile = Profile {
        sample_time_s,
        ..Profile::default()
    };
    rectangle([1.362, -0.884], [1.372, -0.872], 0.55, 2, &profile).expect("the default path fits")
}

/// A circle of `radius` m about `center`, counter-clockwise from its +X point, `loops` times,
/// each loop one rest-to-rest move along the arc.
pub fn circle(center: [f64; 2], radius: f64, z: f64, loops: usize, profile: &Profile) -> Result<Signals, PathError> {
    if !(radius.is_finite() && radius > 0.0) || loops == 0 {
        return Err(PathError::Parameter {
            field: "radius/loops",
            reason: "radius must be positive and loops at least 1".into(),
        });
    }
    let arc = Piece::Arc {
        center,
        radius,
        start: 0.0,
        sweep: 2.0 * std::f64::consts::PI,
    };
    sample(&vec![arc; loops], z, profile)
}

/// Reads a path from CSV with header `x,y,z` (m), one row per sample at `sample_time_s`
/// (an optional leading `t_s` column must then advance by exactly that step).
pub fn from_csv(file: &Path, sample_time_s: f64) -> Result<Signals, PathError> {
    let name = file.display().to_string();
    let err = |line: usize, reason: String| PathError::Csv {
        file: name.clone(),
        line,
        reason,
    };
    // 256 MiB: ten million samples of three columns; a device or a larger file is refused.
    let bytes = ilc_core::config::read_limited(file, 256 << 20).map_err(|e| err(0, e))?;
    let mut rdr = csv::Reader::from_reader(bytes.as_slice());
    let header = rdr.headers().map_err(|e| err(1, e.to_string()))?.clone();
    let col = |h: &str| header.iter().position(|c| c.trim() == h);
    let (Some(ix), Some(iy), Some(iz)) = (col("x"), col("y"), col("z")) else {
        return Err(err(
            1,
            format!(
                "header must name columns x, y, z (m); found {:?}",
                header.iter().collect::<Vec<_>>()
            ),
        ));
    };
    let it = col("t_s");
    let (mut x, mut y, mut z) = (Vec::new(), Vec::new(), Vec::new());
    for (row, rec) in rdr.records().enumerate() {
        let line = row + 2;
        let rec = rec.map_err(|e| err(line, e.to_string()))?;
        let get = |i: usize, what: &str| -> Result<f64, PathError> {
            let v: f64 = rec
                .get(i)
                .ok_or_else(|| err(line, format!("missing column {what}")))?
                .trim()
                .parse()
                .map_err(|e| err(line, format!("column {what}: {e}")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(line, format!("column {what} is not finite")))
            }
        };
        if let Some(i) = it {
            let t = get(i, "t_s")?;
            let expect = row as f64 * sample_time_s;
            if (t - expect).abs() > 1e-6 * sample_time_s.max(1.0) {
                return Err(err(
                    line,
                    format!("t_s = {t} s, expected {expect} s (sample time {sample_time_s} s)"),
                ));
            }
        }
        x.push(get(ix, "x")?);
        y.push(get(iy, "y")?);
        z.push(get(iz, "z")?);
    }
    if x.is_empty() {
        return Err(err(2, "no samples".into()));
    }
    Ok(Signals::new(
        sample_time_s,
        vec![
            Channel::new("x", "m", x),
            Channel::new("y", "m", y),
            Channel::new("z", "m", z),
        ],
    )?)
}
