//! The robot's parameters, read from TOML (`gantry_tau.toml` beside this crate is the default).

use crate::kinematics::{Cluster, GantryTauKinematics};
use serde::{Deserialize, Serialize};
use std::path::Path;

pub use ilc_core::config::ConfigError;

/// Every parameter of the simulated Gantry-Tau. SI units throughout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GantryTauConfig {
    /// Controller sample time, s (paper: 4 ms).
    pub sample_time_s: f64,
    /// Cart travel per motor radian η, m/rad.
    pub gear_ratio_m_per_rad: f64,
    /// The controller's kinematic model (the calibrated nominal geometry).
    pub nominal: Geometry,
    /// How the real robot differs from the nominal model (calibration error).
    pub true_deviation: Deviation,
    /// Cart servo loops.
    pub servo: Servo,
    /// Structural modes of the tool plate (base-excited by the rigid-body motion).
    pub modes: Vec<Mode>,
    /// Tool-plate accelerometer.
    pub accelerometer: Accelerometer,
    /// Length gauges measuring the tool in X and Y (evaluation, paper case 3).
    pub gauges: Gauges,
    /// Hammer tests.
    pub hammer: Hammer,
    /// Safety limits.
    pub limits: Limits,
    /// Link and frame geometry for the collision check before every trial.
    pub collision: Collision,
}

/// Geometry for collision checking: links as capsules, the frame as boxes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Collision {
    /// Radius of every link capsule, m.
    pub link_radius_m: f64,
    /// Smallest allowed surface distance between links of different clusters, m.
    pub min_link_distance_m: f64,
    /// Smallest allowed surface distance between a link and a frame box it is not mounted on, m.
    pub min_frame_clearance_m: f64,
    /// Per cluster, where its first link meets the tool plate, relative to the TCP, m.
    pub plate_attachments: Vec<[f64; 3]>,
    /// Per cluster, the offset of each further link from the first, m.
    pub link_offsets: Vec<Vec<[f64; 3]>>,
    /// Frame boxes.
    pub frame: Vec<FrameBox>,
}

/// One axis-aligned box of the robot's frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameBox {
    /// Name used in refusals, e.g. `track 2`.
    pub name: String,
    /// Centre, m.
    pub center: [f64; 3],
    /// Half extents along X, Y, Z, m.
    pub half_extents: [f64; 3],
    /// The cluster (1–3) whose cart runs on this box, exempt from the clearance check; 0 for none.
    #[serde(default)]
    pub mounted_cluster: usize,
}

/// Kinematic geometry: three equivalent-link clusters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Clusters 1–3 (3, 2 and 1 links).
    pub clusters: Vec<Cluster>,
}

/// Calibration error of the simulated robot relative to the nominal geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deviation {
    /// Added to each cluster's offset `r_i`, m.
    pub offsets: Vec<[f64; 3]>,
    /// Added to each equivalent link length, m.
    pub lengths: Vec<f64>,
}

/// Cart position loops: motor reference → motor angle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Servo {
    /// Pure delay of every loop, samples (paper: 5).
    pub delay_samples: usize,
    /// Pole of the paper's identified design model `Gm = q^-d (1 − p)/(1 − p q^-1)` (0.97).
    pub design_pole: f64,
    /// Poles of the true loops, one per cart.
    pub true_poles: Vec<f64>,
    /// Pole of the controller's own model of its loops, which its feedforward inverts when it
    /// plays its planned path (None: no feedforward, the planned path through the bare loop,
    /// as configurations before it had). The ILC input never gets it: it comes in through the
    /// external interface after the planner.
    #[serde(default)]
    pub feedforward_pole: Option<f64>,
    /// Non-repeatable disturbance on each motor angle: standard deviation, rad.
    pub disturbance_std_rad: f64,
    /// Bandwidth of that disturbance (first-order low-pass of white noise), Hz.
    pub disturbance_cutoff_hz: f64,
    /// Encoder resolution, counts per motor revolution.
    pub encoder_counts_per_rev: u64,
}

/// One lightly damped structural mode: `η̈ + 2ζω η̇ + ω² η = −g φᵀ p̈_rigid`, tool `+= φ η`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mode {
    /// Natural frequency, Hz.
    pub frequency_hz: f64,
    /// Damping ratio ζ.
    pub damping: f64,
    /// Mode shape φ (normalised on load).
    pub shape: [f64; 3],
    /// Participation gain g.
    pub gain: f64,
}

/// Tool-plate accelerometer: `a = R (z̈ + g e_z) + bias + noise`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Accelerometer {
    /// White noise per axis, m/s² (paper: 0.07).
    pub noise_std: f64,
    /// Constant bias per axis, m/s².
    pub bias: [f64; 3],
    /// Misalignment as a rotation vector, degrees.
    pub misalignment_deg: [f64; 3],
    /// Gravity, m/s² (appears on the Z axis).
    pub gravity: f64,
}

/// Length gauges in X and Y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gauges {
    /// White noise, m (≈ 0.5 µm).
    pub noise_std_m: f64,
    /// Measuring range, m (30 mm): a reading farther than half of it from the centre is invalid.
    pub range_m: f64,
    /// Centre of the range in X and Y, m.
    pub center: [f64; 2],
}

/// Limits checked before a trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Stroke of each cart `[min, max]`, m.
    pub cart_stroke: Vec<[f64; 2]>,
    /// A tool point both the nominal and the true geometry must reach (a link too short to
    /// reach it is a config error), m.
    pub home: [f64; 3],
}

/// Parameters of simulated hammer (force-impulse) tests.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hammer {
    /// Modal mass the impulse acts on, kg.
    pub modal_mass_kg: f64,
}

impl GantryTauConfig {
    /// The default configuration shipped with the crate (`gantry_tau.toml`).
    pub fn default_config() -> Self {
        Self::from_toml_str(DEFAULT_TOML, Path::new("gantry_tau.toml")).expect("the shipped config is valid")
    }

    /// Reads and validates a TOML file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::new(path, "(file)", e.to_string()))?;
        Self::from_toml_str(&text, path)
    }

    /// Parses and validates TOML text; `file` names it in errors.
    pub fn from_toml_str(text: &str, file: &Path) -> Result<Self, ConfigError> {
        let cfg: Self = ilc_core::config::parse_toml(text, file)?;
        cfg.validate(file)?;
        Ok(cfg)
    }

    /// Checks every value (ranges, counts, reachability of `limits.home`); `file` names the
    /// source in the error.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        self.check()
            .map_err(|(field, reason)| ConfigError::new(file, field, reason))
    }

    fn check(&self) -> Result<(), (String, String)> {
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((field.to_owned(), format!("{v} must be positive and finite")))
            }
        };
        let nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err((field.to_owned(), format!("{v} must be non-negative and finite")))
            }
        };
        let three = |field: &str, n: usize| {
            if n == 3 {
                Ok(())
            } else {
                Err((
                    field.to_owned(),
                    format!("needs exactly 3 entries (one per cluster/cart), got {n}"),
                ))
            }
        };
        pos("sample_time_s", self.sample_time_s)?;
        pos("gear_ratio_m_per_rad", self.gear_ratio_m_per_rad)?;
        three("nominal.clusters", self.nominal.clusters.len())?;
        for (i, c) in self.nominal.clusters.iter().enumerate() {
            pos(&format!("nominal.clusters[{i}].length"), c.length)?;
        }
        three("true_deviation.offsets", self.true_deviation.offsets.len())?;
        three("true_deviation.lengths", self.true_deviation.lengths.len())?;
        three("servo.true_poles", self.servo.true_poles.len())?;
        for (i, p) in self
            .servo
            .true_poles
            .iter()
            .chain([&self.servo.design_pole])
            .chain(&self.servo.feedforward_pole)
            .enumerate()
        {
            if !(0.0..1.0).contains(p) {
                let field = match i {
                    0..3 => format!("servo.true_poles[{i}]"),
                    3 => "servo.design_pole".into(),
                    _ => "servo.feedforward_pole".into(),
                };
                return Err((
                    field,
                    format!("{p} must lie in [0, 1) for a stable, non-oscillating loop"),
                ));
            }
        }
        nonneg("servo.disturbance_std_rad", self.servo.disturbance_std_rad)?;
        pos("servo.disturbance_cutoff_hz", self.servo.disturbance_cutoff_hz)?;
        if self.servo.disturbance_cutoff_hz >= 0.5 / self.sample_time_s {
            return Err((
                "servo.disturbance_cutoff_hz".into(),
                "must be below the Nyquist frequency".into(),
            ));
        }
        if self.servo.encoder_counts_per_rev == 0 {
            return Err(("servo.encoder_counts_per_rev".into(), "must be at least 1".into()));
        }
        for (i, m) in self.modes.iter().enumerate() {
            pos(&format!("modes[{i}].frequency_hz"), m.frequency_hz)?;
            if m.frequency_hz >= 0.5 / self.sample_time_s {
                return Err((
                    format!("modes[{i}].frequency_hz"),
                    "must be below the Nyquist frequency".into(),
                ));
            }
            nonneg(&format!("modes[{i}].damping"), m.damping)?;
            let n = m.shape.iter().map(|v| v * v).sum::<f64>().sqrt();
            pos(&format!("modes[{i}].shape (norm)"), n)?;
            if !m.gain.is_finite() {
                return Err((format!("modes[{i}].gain"), "must be finite".into()));
            }
        }
        nonneg("accelerometer.noise_std", self.accelerometer.noise_std)?;
        nonneg("gauges.noise_std_m", self.gauges.noise_std_m)?;
        pos("gauges.range_m", self.gauges.range_m)?;
        three("limits.cart_stroke", self.limits.cart_stroke.len())?;
        for (i, [lo, hi]) in self.limits.cart_stroke.iter().enumerate() {
            if lo >= hi || !lo.is_finite() || !hi.is_finite() {
                return Err((
                    format!("limits.cart_stroke[{i}]"),
                    format!("min {lo} must be below max {hi}"),
                ));
            }
        }
        let col = &self.collision;
        pos("collision.link_radius_m", col.link_radius_m)?;
        nonneg("collision.min_link_distance_m", col.min_link_distance_m)?;
        nonneg("collision.min_frame_clearance_m", col.min_frame_clearance_m)?;
        three("collision.link_offsets", col.link_offsets.len())?;
        three("collision.plate_attachments", col.plate_attachments.len())?;
        for (i, links) in col.link_offsets.iter().enumerate() {
            if links.is_empty() {
                return Err((
                    format!("collision.link_offsets[{i}]"),
                    "a cluster needs at least one link".into(),
                ));
            }
        }
        for (i, b) in col.frame.iter().enumerate() {
            for (k, h) in b.half_extents.iter().enumerate() {
                pos(&format!("collision.frame[{i}].half_extents[{k}]"), *h)?;
            }
            if b.mounted_cluster > 3 {
                return Err((
                    format!("collision.frame[{i}].mounted_cluster"),
                    "must be 0 (none) or 1-3".into(),
                ));
            }
        }
        pos("hammer.modal_mass_kg", self.hammer.modal_mass_kg)?;
        let nominal = self
            .nominal_kinematics()
            .map_err(|e| ("nominal.clusters".to_owned(), e.to_string()))?;
        let actual = self
            .true_kinematics()
            .map_err(|e| ("true_deviation".to_owned(), e.to_string()))?;
        let home = nalgebra::Vector3::from(self.limits.home);
        for (field, k) in [("nominal.clusters", &nominal), ("true_deviation", &actual)] {
            if let Err(e) = k.inverse3(&home) {
                let field = match &e {
                    ilc_core::KinematicsError::Unreachable { chain, .. } if field == "nominal.clusters" => {
                        format!("nominal.clusters[{}].length", chain - 1)
                    }
                    _ => field.to_owned(),
                };
                return Err((field, format!("cannot reach limits.home: {e}")));
            }
        }
        Ok(())
    }

    fn clusters(&self) -> [Cluster; 3] {
        std::array::from_fn(|i| self.nominal.clusters[i])
    }

    /// The controller's model.
    pub fn nominal_kinematics(&self) -> Result<GantryTauKinematics, ilc_core::KinematicsError> {
        GantryTauKinematics::new(self.clusters())
    }

    /// The simulated robot's actual geometry: nominal plus the calibration deviation.
    pub fn true_kinematics(&self) -> Result<GantryTauKinematics, ilc_core::KinematicsError> {
        let mut c = self.clusters();
        for (i, ci) in c.iter_mut().enumerate() {
            for (o, d) in ci.offset.iter_mut().zip(self.true_deviation.offsets[i]) {
                *o += d;
            }
            ci.length += self.true_deviation.lengths[i];
        }
        GantryTauKinematics::new(c)
    }
}

/// The shipped configuration.
pub const DEFAULT_TOML: &str = include_str!("../gantry_tau.toml");

/// The parameters shipped before the controller's feedforward was modelled
/// (`gantry_tau_lag.toml`: the planned path through the bare loop), for studies run on them.
pub const LAG_TOML: &str = include_str!("../gantry_tau_lag.toml");
