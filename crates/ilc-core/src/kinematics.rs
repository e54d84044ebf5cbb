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

impl KinematicsError {
    /// Tool point `p` (m) is out of reach of chain `chain` (1-based), because `reason`.
    pub fn unreachable(p: &Vector3<f64>, chain: usize, reason: impl Into<String>) -> Self {
        Self::Unreachable {
            x: p.x,
            y: p.y,
            z: p.z,
            chain,
            reason: reason.into(),
        }
    }
}

/// Joint space ↔ task space (tool position) of a robot, serial or parallel. Units: m and rad
/// (linear joints in m).
///
/// # Implementation
/// Return errors, never NaN, for unreachable points and singular configurations. `jacobian`
/// is `∂p/∂q` (3 × joints) at the given joints; the default differentiates `forward`
/// numerically ([`finite_difference_jacobian`]): give the analytic one where you have it.
pub trait Kinematics {
    /// Number of joints (actuated coordinates).
    fn joint_count(&self) -> usize;
    /// Joints that put the tool at `tool` (m).
    fn inverse(&self, tool: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError>;
    /// Tool position (m) for the given joints.
    fn forward(&self, joints: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError>;
    /// `∂p/∂q`, 3 × [`Kinematics::joint_count`] (default: [`finite_difference_jacobian`]).
    fn jacobian(&self, joints: &DVector<f64>) -> Result<DMatrix<f64>, KinematicsError> {
        finite_difference_jacobian(self, joints)
    }
}

/// `∂p/∂q` of `kin.forward` at `joints` by central differences, 3 × joints.
///
/// The step `h = ε^{1/3} · max(1, |q_j|)` balances the O(h²) truncation against the O(ε/h)
/// rounding: about 1e-10 relative on smooth maps of joints of order one.
pub fn finite_difference_jacobian<K: Kinematics + ?Sized>(
    kin: &K,
    joints: &DVector<f64>,
) -> Result<DMatrix<f64>, KinematicsError> {
    if joints.len() != kin.joint_count() {
        return Err(KinematicsError::Dimension {
            expected: kin.joint_count(),
            got: joints.len(),
        });
    }
    let mut jac = DMatrix::zeros(3, joints.len());
    for j in 0..joints.len() {
        let h = f64::EPSILON.cbrt() * joints[j].abs().max(1.0);
        let (mut up, mut down) = (joints.clone(), joints.clone());
        up[j] += h;
        down[j] -= h;
        // The step actually taken, after rounding of q ± h.
        let step = up[j] - down[j];
        let d = (kin.forward(&up)? - kin.forward(&down)?) / step;
        jac.set_column(j, &d);
    }
    Ok(jac)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// p = (q0² q1, sin q0, e^{q1}): a map with a known Jacobian.
    struct Curved;
    impl Kinematics for Curved {
        fn joint_count(&self) -> usize {
            2
        }
        fn inverse(&self, _: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError> {
            Err(KinematicsError::NonFinite)
        }
        fn forward(&self, q: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError> {
            Ok(Vector3::new(q[0] * q[0] * q[1], q[0].sin(), q[1].exp()))
        }
    }

    #[test]
    fn the_default_jacobian_matches_the_analytic_one() {
        for q in [[0.3, -1.2], [2.5, 0.7], [-40.0, 3.0]] {
            let jac = Curved.jacobian(&DVector::from_vec(q.to_vec())).unwrap();
            let exact = [[2.0 * q[0] * q[1], q[0] * q[0]], [q[0].cos(), 0.0], [0.0, q[1].exp()]];
            for r in 0..3 {
                for c in 0..2 {
                    let tol = 1e-8 * exact[r][c].abs().max(1.0);
                    assert!(
                        (jac[(r, c)] - exact[r][c]).abs() < tol,
                        "{q:?} ({r},{c}): {}",
                        jac[(r, c)]
                    );
                }
            }
        }
        let wrong = Curved.jacobian(&DVector::from_vec(vec![1.0]));
        assert!(matches!(wrong, Err(KinematicsError::Dimension { expected: 2, got: 1 })));
    }
}
