//! Conversions at the wire: EGM speaks degrees and millimetres, the framework SI.

use serde::{Deserialize, Serialize};

/// What kind of axis a joint is, which fixes its unit on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AxisKind {
    /// Rotary: rad inside, degrees on the wire.
    Rotary,
    /// Linear: m inside, mm on the wire.
    Linear,
}

impl AxisKind {
    /// Wire units per SI unit.
    pub fn wire_per_si(self) -> f64 {
        match self {
            AxisKind::Rotary => 180.0 / std::f64::consts::PI,
            AxisKind::Linear => 1000.0,
        }
    }
}

/// Millimetres per metre (EGM Cartesian positions).
pub const MM_PER_M: f64 = 1000.0;
