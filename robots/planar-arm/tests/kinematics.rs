//! The arm's closed-form kinematics: FK(IK(p)) = p over the reachable annulus, and the trait's
//! default (finite-difference) Jacobian against the analytic one.

use ilc::core::{Kinematics, KinematicsError};
use nalgebra::{DVector, Vector3};
use planar_arm::ArmKinematics;
use proptest::prelude::*;

const ARM: ArmKinematics = ArmKinematics { l: [0.6, 0.4] };

proptest! {
    #[test]
    fn forward_inverts_inverse(r in 0.21f64..0.99, phi in -3.1f64..3.1) {
        let p = Vector3::new(r * phi.cos(), r * phi.sin(), 0.0);
        let q = ARM.inverse(&p).unwrap();
        let back = ARM.forward(&q).unwrap();
        prop_assert!((back - p).norm() < 1e-12, "{p} -> {q} -> {back}");
    }

    #[test]
    fn default_jacobian_equals_the_analytic_one(q1 in -3.0f64..3.0, q2 in 0.1f64..3.0) {
        let jac = ARM.jacobian(&DVector::from_vec(vec![q1, q2])).unwrap();
        let ([l1, l2], b) = (ARM.l, q1 + q2);
        let exact = [
            [-l1 * q1.sin() - l2 * b.sin(), -l2 * b.sin()],
            [l1 * q1.cos() + l2 * b.cos(), l2 * b.cos()],
            [0.0, 0.0],
        ];
        for (r, row) in exact.iter().enumerate() {
            for (c, want) in row.iter().enumerate() {
                prop_assert!((jac[(r, c)] - want).abs() < 1e-9, "({r},{c}): {} vs {want}", jac[(r, c)]);
            }
        }
    }
}

#[test]
fn points_out_of_reach_are_refused_naming_the_point() {
    for p in [Vector3::new(1.2, 0.0, 0.0), Vector3::new(0.1, 0.05, 0.0)] {
        let err = ARM.inverse(&p).unwrap_err();
        assert!(matches!(err, KinematicsError::Unreachable { chain: 1, .. }), "{err}");
        assert!(err.to_string().contains(&format!("{:.6}", p.x)), "{err}");
    }
}
