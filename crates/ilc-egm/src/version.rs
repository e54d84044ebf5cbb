//! RobotWare versions: which EGM message set a controller speaks, chosen by configuration or
//! detected from the first message of a session, and fixed for the rest of it.
//!
//! What tells them apart on the wire (ABB's EGM manual, sensor interface V1.1 and later):
//! - RobotWare 7 (OmniCore) sends a PTP time stamp (`feedBack.timeStamp`), a `moveIndex`,
//!   collision info / RAPID data / torque references (fields 12–14), and lays out the measured
//!   force as `{fcActive = 1, force = 2}`.
//! - RobotWare 6 (6.07.01 and later, IRC5) lays it out as `{force = 1}` and has none of the
//!   RobotWare 7 fields; `utilizationRate` appears in both.
//!
//! RobotWare older than 6.07.01 used other units and fields; it shows as joint or position
//! feedback that matches the robot's rest position only when read in SI units instead of
//! degrees and millimetres, which the adapter checks at session start.

use crate::wire::{Axes, ForceField, RobotView};
use serde::{Deserialize, Serialize};
use std::fmt;

/// A controller generation whose EGM message set the adapter speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum RobotWare {
    /// RobotWare 6.07.01 or later (IRC5).
    #[serde(rename = "6")]
    Rw6,
    /// RobotWare 7 (OmniCore).
    #[serde(rename = "7")]
    Rw7,
}

impl RobotWare {
    /// 6 or 7 (what `report.json` records as `egm_robotware`).
    pub fn major(self) -> u8 {
        match self {
            Self::Rw6 => 6,
            Self::Rw7 => 7,
        }
    }
}

impl fmt::Display for RobotWare {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "RobotWare {}", self.major())
    }
}

/// How the adapter chooses the message set: `"auto"`, `"6"` or `"7"` in the EGM config.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum VersionSetting {
    /// Detect it from the session's first message; refuse when the message cannot tell.
    #[default]
    #[serde(rename = "auto")]
    Auto,
    /// RobotWare 6.07.01 or later.
    #[serde(rename = "6")]
    Rw6,
    /// RobotWare 7.
    #[serde(rename = "7")]
    Rw7,
}

/// Fields of a message that only one version sends.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Markers {
    /// RobotWare 7 fields present, by name.
    pub rw7: Vec<&'static str>,
    /// RobotWare 6 fields present, by name.
    pub rw6: Vec<&'static str>,
}

/// Each version-specific field: its name, the version that alone sends it, and whether `view`
/// has it (no allocation: the cycle checks these).
fn fields(view: &RobotView) -> [(&'static str, RobotWare, bool); 5] {
    let f = view.force.as_ref();
    [
        ("feedBack.timeStamp (PTP)", RobotWare::Rw7, view.timestamp.is_some()),
        ("moveIndex", RobotWare::Rw7, view.move_index.is_some()),
        (
            "fields 12-14 (collision info, RAPID data, torque references)",
            RobotWare::Rw7,
            view.rw7_extras,
        ),
        (
            "measuredForce {fcActive = 1, force = 2}",
            RobotWare::Rw7,
            f.is_some_and(|f| f.fc_active.is_some() || f.field2_doubles.is_some()),
        ),
        (
            "measuredForce {force = 1}",
            RobotWare::Rw6,
            f.is_some_and(|f| f.field1_doubles.is_some()),
        ),
    ]
}

/// The version-specific fields of `view`.
pub fn markers(view: &RobotView) -> Markers {
    let mut m = Markers::default();
    for (name, version, present) in fields(view) {
        if present {
            match version {
                RobotWare::Rw6 => m.rw6.push(name),
                RobotWare::Rw7 => m.rw7.push(name),
            }
        }
    }
    m
}

/// The version of a session from its first message, under `setting`; the error says why the
/// session is refused and what to change.
pub fn decide(setting: VersionSetting, first: &RobotView) -> Result<RobotWare, String> {
    let m = markers(first);
    let list = |v: &[&str]| v.join(", ");
    match setting {
        VersionSetting::Auto => match (m.rw6.is_empty(), m.rw7.is_empty()) {
            (true, false) => Ok(RobotWare::Rw7),
            (false, true) => Ok(RobotWare::Rw6),
            (false, false) => Err(format!(
                "the controller's first message has fields of RobotWare 6 ({}) and of RobotWare 7 ({}): \
                 set `robotware` to \"6\" or \"7\" in the EGM config",
                list(&m.rw6),
                list(&m.rw7)
            )),
            (true, true) => Err(
                "the controller's first message carries no field that tells RobotWare 6 from 7 \
                 (no PTP time stamp, move index or measured force): set `robotware` to \"6\" or \"7\" in the EGM config"
                    .into(),
            ),
        },
        VersionSetting::Rw6 if !m.rw7.is_empty() => Err(format!(
            "configured robotware = \"6\", but the controller sends {}, which only RobotWare 7 sends: \
             set `robotware` to \"7\" (or \"auto\")",
            list(&m.rw7)
        )),
        VersionSetting::Rw7 if !m.rw6.is_empty() => Err(format!(
            "configured robotware = \"7\", but the controller sends {}, the RobotWare 6 layout: \
             set `robotware` to \"6\" (or \"auto\")",
            list(&m.rw6)
        )),
        VersionSetting::Rw6 => Ok(RobotWare::Rw6),
        VersionSetting::Rw7 => Ok(RobotWare::Rw7),
    }
}

/// The measured force of a message in `version`'s layout (N, then N·m): `None` when the
/// message has none, an error when its layout is the other version's.
pub fn force(version: RobotWare, field: &Option<ForceField>) -> Result<Option<Axes>, &'static str> {
    let Some(f) = field else { return Ok(None) };
    if f.unreadable {
        return Err("an unreadable measuredForce");
    }
    match version {
        RobotWare::Rw6 if f.fc_active.is_some() || f.field2_doubles.is_some() => {
            Err("a RobotWare 7 measuredForce in a RobotWare 6 session")
        }
        RobotWare::Rw7 if f.field1_doubles.is_some() => Err("a RobotWare 6 measuredForce in a RobotWare 7 session"),
        RobotWare::Rw6 => Ok(Some(f.field1_doubles.unwrap_or_default())),
        RobotWare::Rw7 => Ok(Some(f.field2_doubles.unwrap_or_default())),
    }
}

/// `view` carries a field of the version other than `version` (checked per cycle, without
/// allocating: the version never changes mid-session).
pub fn conflicts(version: RobotWare, view: &RobotView) -> bool {
    fields(view).iter().any(|(_, v, present)| *present && *v != version)
}
