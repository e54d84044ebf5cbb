//! The flexible link's description: a URDF chain (hub + N segments) and the TOML beside it.

use ilc_core::config::{ConfigError, parse_toml};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Parameters the URDF cannot hold (`flexible_link.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// The URDF, relative to this file.
    pub urdf: PathBuf,
    /// Controller / sensor sample time, s.
    pub sample_time_s: f64,
    /// Physics substeps per sample (≥ 4 for ≥ 1 kHz at 250 Hz).
    pub internal_steps: usize,
    /// Gravity, m/s² (world frame; the joints turn about Z).
    pub gravity: [f64; 3],
    /// Flex joints.
    pub flex: Flex,
    /// Hub motor loop and encoder.
    pub motor: Motor,
    /// Tip accelerometer.
    pub accelerometer: Accelerometer,
    /// Tip camera.
    pub camera: Camera,
}

/// Flex-joint stiffness.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flex {
    /// Rotational stiffness of every flex joint, N·m/rad.
    pub stiffness_nm_per_rad: f64,
}

/// The hub's PD position loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Proportional gain, N·m/rad.
    pub kp_nm_per_rad: f64,
    /// Derivative gain, N·m·s/rad.
    pub kd_nms_per_rad: f64,
    /// Encoder resolution, counts per revolution.
    pub encoder_counts_per_rev: u32,
}

/// Tip accelerometer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Accelerometer {
    /// White noise, m/s².
    pub noise_std: f64,
}

/// Tip camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// White noise on each coordinate, m.
    pub noise_std_m: f64,
}

/// One rigid body of the chain.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Body {
    /// URDF link name.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass along the body's x axis from its joint, m.
    pub com_x: f64,
    /// Inertia about the z axis through the centre of mass, kg m².
    pub izz: f64,
    /// Distance from this body's joint to the next joint (or the tip), m.
    pub length: f64,
    /// Joint damping from `<dynamics damping>`, N·m·s/rad (on the hub, added to the loop's `kd`).
    pub damping: f64,
    /// Joint range `(lower, upper)` from `<limit>`, rad; unbounded for a continuous joint. The
    /// hub's bounds its commands, a flex joint's how far a segment may bend.
    pub limits_rad: (f64, f64),
}

/// The validated chain: hub, then the flexible segments, all turning about z, straight along x.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Chain {
    /// Hub first, then the segments from hub to tip.
    pub bodies: Vec<Body>,
    /// The settings file's parameters.
    pub settings: Settings,
}

/// The shipped settings.
pub const DEFAULT_TOML: &str = include_str!("../flexible_link.toml");
/// The shipped URDF.
pub const DEFAULT_URDF: &str = include_str!("../flexible_link.urdf");

impl Chain {
    /// The shipped robot: 1 m arm, 10 segments.
    pub fn default_chain() -> Self {
        let s: Settings = parse_toml(DEFAULT_TOML, Path::new("flexible_link.toml")).expect("shipped settings parse");
        Self::from_parts(
            DEFAULT_URDF,
            Path::new("flexible_link.urdf"),
            s,
            Path::new("flexible_link.toml"),
        )
        .expect("shipped robot is valid")
    }

    /// Reads the settings file and the URDF it names.
    pub fn from_file(settings: &Path) -> Result<Self, ConfigError> {
        let text =
            std::fs::read_to_string(settings).map_err(|e| ConfigError::new(settings, "(file)", e.to_string()))?;
        let s: Settings = parse_toml(&text, settings)?;
        let urdf_path = settings.parent().unwrap_or(Path::new(".")).join(&s.urdf);
        let urdf = std::fs::read_to_string(&urdf_path)
            .map_err(|e| ConfigError::new(settings, "urdf", format!("{}: {e}", urdf_path.display())))?;
        Self::from_parts(&urdf, &urdf_path, s, settings)
    }

    /// Builds and validates the chain from URDF text and settings.
    pub fn from_parts(urdf: &str, urdf_file: &Path, s: Settings, settings_file: &Path) -> Result<Self, ConfigError> {
        check_settings(&s, settings_file)?;
        let bad = |field: String, reason: String| ConfigError::new(urdf_file, field, reason);
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| bad("(syntax)".into(), e.to_string()))?;
        let link = |name: &str| robot.links.iter().find(|l| l.name == name);
        // Every joint's parent and child exist; a link is the child of at most one joint.
        for j in &robot.joints {
            for (role, name) in [("parent", &j.parent.link), ("child", &j.child.link)] {
                if link(name).is_none() {
                    return Err(bad(
                        format!("joint {}.{role}", j.name),
                        format!("link `{name}` does not exist"),
                    ));
                }
            }
            if robot.joints.iter().filter(|o| o.child.link == j.child.link).count() > 1 {
                return Err(bad(
                    format!("joint {}", j.name),
                    format!("link `{}` is the child of two joints (a loop or a tree)", j.child.link),
                ));
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .filter(|l| !robot.joints.iter().any(|j| j.child.link == l.name))
            .map(|l| l.name.as_str())
            .collect();
        let [root] = roots.as_slice() else {
            return Err(bad(
                "robot".into(),
                format!("the chain needs exactly one root link, found {roots:?} (a loop has none)"),
            ));
        };
        // Walk the chain from the root; it must not branch.
        let mut joints = Vec::new();
        let mut at = root.to_string();
        loop {
            let next: Vec<_> = robot.joints.iter().filter(|j| j.parent.link == at).collect();
            match next.as_slice() {
                [] => break,
                [j] => {
                    if joints.len() > robot.joints.len() {
                        return Err(bad(format!("joint {}", j.name), "the chain loops".into()));
                    }
                    joints.push(*j);
                    at = j.child.link.clone();
                }
                many => {
                    return Err(bad(
                        format!("link {at}"),
                        format!("branches into {} joints: a serial chain is needed", many.len()),
                    ));
                }
            }
        }
        let revolute: Vec<_> = joints
            .iter()
            .take_while(|j| {
                matches!(
                    j.joint_type,
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
                )
            })
            .collect();
        if revolute.len() < 2 {
            return Err(bad(
                "robot".into(),
                "needs the motor joint and at least one flex joint".into(),
            ));
        }
        for j in &revolute {
            let a = j.axis.xyz.0;
            if (a[0].abs() + a[1].abs()) > 1e-9 || a[2].abs() < 1e-9 {
                return Err(bad(
                    format!("joint {}.axis", j.name),
                    format!("{a:?}: every joint must turn about z"),
                ));
            }
            let o = j.origin.xyz.0;
            if o[1].abs() > 1e-12 || o[2].abs() > 1e-12 || j.origin.rpy.0.iter().any(|v| v.abs() > 1e-12) {
                return Err(bad(
                    format!("joint {}.origin", j.name),
                    "the chain must be straight along x (xyz = \"L 0 0\", no rpy)".into(),
                ));
            }
        }
        // The distance from joint i to joint i+1 (or the tip frame after the last revolute joint).
        let offset = |i: usize| joints.get(i).map_or(0.0, |j| j.origin.xyz.0[0]);
        let mut bodies = Vec::new();
        for (i, j) in revolute.iter().enumerate() {
            let l = link(&j.child.link).expect("checked");
            let inertial = &l.inertial;
            let mass = inertial.mass.value;
            let izz = inertial.inertia.izz;
            if !(mass.is_finite() && mass > 0.0) {
                return Err(bad(
                    format!("link {}.inertial.mass", l.name),
                    format!("{mass} must be positive"),
                ));
            }
            if !(izz.is_finite() && izz > 0.0) {
                return Err(bad(
                    format!("link {}.inertial.inertia.izz", l.name),
                    format!("{izz} must be positive"),
                ));
            }
            let length = offset(i + 1);
            if i > 0 && !(length.is_finite() && length > 0.0) {
                return Err(bad(
                    format!("link {}", l.name),
                    format!("segment length {length} m (the next joint's origin x) must be positive"),
                ));
            }
            let limits_rad = match j.joint_type {
                urdf_rs::JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                _ => (j.limit.lower, j.limit.upper),
            };
            if limits_rad.0.is_nan() || limits_rad.1.is_nan() || limits_rad.0 >= limits_rad.1 {
                return Err(bad(
                    format!("joint {}.limit", j.name),
                    format!("lower {} must be below upper {} (rad)", limits_rad.0, limits_rad.1),
                ));
            }
            bodies.push(Body {
                name: l.name.clone(),
                mass,
                com_x: inertial.origin.xyz.0[0],
                izz,
                length,
                damping: j.dynamics.as_ref().map_or(0.0, |d| d.damping),
                limits_rad,
            });
        }
        Ok(Self { bodies, settings: s })
    }

    /// Segments (without the hub).
    pub fn segments(&self) -> &[Body] {
        &self.bodies[1..]
    }

    /// Length from the hub axis to the tip, m.
    pub fn length(&self) -> f64 {
        self.segments().iter().map(|b| b.length).sum::<f64>() + self.bodies[0].length
    }
}

fn check_settings(s: &Settings, file: &Path) -> Result<(), ConfigError> {
    let pos = |field: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(ConfigError::new(file, field, format!("{v} must be positive")))
        }
    };
    pos("sample_time_s", s.sample_time_s)?;
    pos("flex.stiffness_nm_per_rad", s.flex.stiffness_nm_per_rad)?;
    pos("motor.kp_nm_per_rad", s.motor.kp_nm_per_rad)?;
    if !(s.motor.kd_nms_per_rad.is_finite() && s.motor.kd_nms_per_rad >= 0.0) {
        return Err(ConfigError::new(file, "motor.kd_nms_per_rad", "must be non-negative"));
    }
    if s.internal_steps == 0 || s.motor.encoder_counts_per_rev == 0 {
        return Err(ConfigError::new(
            file,
            "internal_steps / encoder_counts_per_rev",
            "must be at least 1",
        ));
    }
    if !(s.accelerometer.noise_std >= 0.0 && s.camera.noise_std_m >= 0.0) {
        return Err(ConfigError::new(
            file,
            "accelerometer / camera",
            "noise must be non-negative",
        ));
    }
    if s.gravity.iter().any(|g| !g.is_finite()) {
        return Err(ConfigError::new(file, "gravity", "must be finite"));
    }
    Ok(())
}
