//! The rigid chain's kinematics: with every flex joint straight, the tip is at `L (cos θ, sin θ)`.

use ilc_core::{Kinematics, KinematicsError};
use nalgebra::{DMatrix, DVector, Vector3};

/// Kinematics of the flexible link as a rigid arm of length `length` turning about z: one joint,
/// the hub angle (rad); the tool is the tip (m), in the plane z = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkKinematics {
    /// Hub axis to tip, m.
    pub length: f64,
}

impl Kinematics for LinkKinematics {
    fn joint_count(&self) -> usize {
        1
    }

    /// The hub angle that points the arm at `tool` (its distance from the axis is not checked:
    /// a flexible arm's tip is near, not on, the rigid circle).
    fn inverse(&self, tool: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError> {
        if !tool.iter().all(|v| v.is_finite()) {
            return Err(KinematicsError::NonFinite);
        }
        let r = tool.x.hypot(tool.y);
        if r < 1e-9 * self.length {
            return Err(KinematicsError::Singular {
                which: "hub axis",
                measure: r,
            });
        }
        Ok(DVector::from_element(1, tool.y.atan2(tool.x)))
    }

    fn forward(&self, joints: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError> {
        if joints.len() != 1 {
            return Err(KinematicsError::Dimension {
                expected: 1,
                got: joints.len(),
            });
        }
        let q = joints[0];
        if !q.is_finite() {
            return Err(KinematicsError::NonFinite);
        }
        Ok(Vector3::new(self.length * q.cos(), self.length * q.sin(), 0.0))
    }

    fn jacobian(&self, joints: &DVector<f64>) -> Result<DMatrix<f64>, KinematicsError> {
        let p = self.forward(joints)?;
        Ok(DMatrix::from_column_slice(3, 1, &[-p.y, p.x, 0.0]))
    }
}
