//! The `Kinematics` trait: joint space ↔ task space.

use nalgebra::{DMatrix, DVector, Vector3};
use thiserror::Error;

/// Why a kinematic map could not be evaluated.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum KinematicsError {
    /// The tool point cannot be reached by one of the chains (clusters, links).
    #[error("tool point ({x:.6}, {y:.6}, {z:.6}) m is unreachable by chain {chain}: {reason}")]
    Unreachable {
        /// Tool x, m.
        x: f64,
        /// Tool y, m.
        y: f64,
        /// Tool z, m.
        z: f64,
        /// 1-based index of the chain that fails.
        chain: usize,
        /// Why (e.g. the link is too short by so many mm).
        reason: String,
    },
    /// The joint values admit no assembly (forward kinematics has no solution).
    #[error("joint values admit no assembly: {reason}")]
    NoAssembly {
        /// Why.
        reason: String,
    },
    /// A joint vector of the wrong length.
    #[error("expected {expected} joint values, got {got}")]
    Dimension {
        /// Joints the robot has.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// The configuration is singular (the Jacobian cannot be inverted).
    #[error("singular configuration ({which}, measure {measure:e})")]
    Singular {
        /// Which singularity (`serial`, `parallel`).
        which: &'static str,
        /// How close: a determinant or denominator.
        measure: f64,
    },
    /// A value was NaN or infinite.
    #[error("non-finite input to kinematics")]
    NonFinite,
}

/// Joint space ↔ task space (tool position) of a robot, serial or parallel. Units: m and rad
/// (linear joints in m).
///
/// # Implementation
/// Return errors, never NaN, for unreachable points and singular configurations. `jacobian`
/// is `∂p/∂q` (3 × joints) at the given joints.
pub trait Kinematics {
    /// Number of joints (actuated coordinates).
    fn joint_count(&self) -> usize;
    /// Joints that put the tool at `tool` (m).
    fn inverse(&self, tool: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError>;
    /// Tool position (m) for the given joints.
    fn forward(&self, joints: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError>;
    /// `∂p/∂q`, 3 × [`Kinematics::joint_count`].
    fn jacobian(&self, joints: &DVector<f64>) -> Result<DMatrix<f64>, KinematicsError>;
}

impl<K: Kinematics + ?Sized> Kinematics for Box<K> {
    /// A boxed robot's kinematics (what a robot plugin hands out) are its kinematics.
    fn joint_count(&self) -> usize {
        (**self).joint_count()
    }
    fn inverse(&self, tool: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError> {
        (**self).inverse(tool)
    }
    fn forward(&self, joints: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError> {
        (**self).forward(joints)
    }
    fn jacobian(&self, joints: &DVector<f64>) -> Result<DMatrix<f64>, KinematicsError> {
        (**self).jacobian(joints)
    }
}
