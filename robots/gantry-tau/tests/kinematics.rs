//! Gantry-Tau kinematics: FK(IK(p)) = p over the workspace, the Jacobian equals finite
//! differences, cart accelerations match differentiated IK, unreachable points are errors naming
//! the cluster, and the check values of GANTRY_TAU_MODEL.md are reproduced.

use gantry_tau::{GantryTauConfig, GantryTauKinematics};
use ilc_core::{Kinematics, KinematicsError};
use nalgebra::{DVector, Vector3};
use proptest::prelude::*;

fn kin() -> GantryTauKinematics {
    GantryTauConfig::default_config().nominal_kinematics().unwrap()
}

#[test]
fn check_values_at_p0() {
    let k = kin();
    let p0 = Vector3::new(1.367, -0.878, 0.55);
    let q = k.inverse3(&p0).unwrap();
    for (got, want) in q.iter().zip([1.1703, 0.8613, 1.6224]) {
        assert!((got - want).abs() < 1e-4, "q = {q:?}");
    }
    let ji = k.inverse_jacobian(&q).unwrap();
    let want = [[1.0, -0.527, 1.2765], [1.0, -0.4112, -0.9248], [1.0, -2.2929, 1.2411]];
    for (i, row) in want.iter().enumerate() {
        for (j, w) in row.iter().enumerate() {
            assert!((ji[(i, j)] - w).abs() < 1e-4, "J^-1[{i},{j}] = {}", ji[(i, j)]);
        }
    }
    let sv = ji.singular_values();
    let cond = sv.max() / sv.min();
    assert!((cond - 3.66).abs() < 5e-3, "condition number {cond}");
    // Link-to-track angles 54.1°, 45.3°, 69.0°.
    for (i, want) in [54.1, 45.3, 69.0].iter().enumerate() {
        let c = k.clusters()[i];
        let d = p0 - Vector3::from(c.offset) - Vector3::x() * q[i];
        let angle = (d.x / c.length).acos().to_degrees();
        assert!((angle - want).abs() < 0.05, "cluster {}: {angle}°", i + 1);
    }
}

fn workspace_point() -> impl Strategy<Value = Vector3<f64>> {
    // A box around the paper's path, larger than the gauge range: ±0.1 m in X/Y, ±0.05 m in Z.
    (1.267..1.467f64, -0.978..-0.778f64, 0.50..0.60f64).prop_map(|(x, y, z)| Vector3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]

    #[test]
    fn forward_of_inverse_is_identity(p in workspace_point()) {
        let k = kin();
        let q = k.inverse3(&p).unwrap();
        let back = k.forward3(&q).unwrap();
        prop_assert!((back - p).norm() < 1e-12, "‖FK(IK(p)) − p‖ = {:e}", (back - p).norm());
    }

    #[test]
    fn jacobian_equals_finite_differences(p in workspace_point()) {
        let k = kin();
        let q = k.inverse3(&p).unwrap();
        let j = k.jacobian(&DVector::from_column_slice(q.as_slice())).unwrap();
        let h = 1e-6;
        for col in 0..3 {
            let mut qp = q; qp[col] += h;
            let mut qm = q; qm[col] -= h;
            let fd = (k.forward3(&qp).unwrap() - k.forward3(&qm).unwrap()) / (2.0 * h);
            for row in 0..3 {
                prop_assert!((j[(row, col)] - fd[row]).abs() < 1e-7, "J[{},{}] = {} vs {}", row, col, j[(row, col)], fd[row]);
            }
        }
    }

    #[test]
    fn cart_accelerations_match_differentiated_inverse_kinematics(
        p in workspace_point(),
        v in prop::array::uniform3(-0.2..0.2f64),
        a in prop::array::uniform3(-3.0..3.0f64),
    ) {
        // Along p(t) = p + v t + a t²/2, q(t) = IK(p(t)): compare with central differences at t = 0.
        let k = kin();
        let (v, a) = (Vector3::from(v), Vector3::from(a));
        let (qd, qdd) = k.cart_rates(&p, &v, &a).unwrap();
        let at = |t: f64| k.inverse3(&(p + v * t + a * (t * t / 2.0))).unwrap();
        let (hv, ha) = (1e-5, 1e-4);
        let fd_v = (at(hv) - at(-hv)) / (2.0 * hv);
        let fd_a = (at(ha) - 2.0 * at(0.0) + at(-ha)) / (ha * ha);
        prop_assert!((qd - fd_v).norm() < 1e-8, "q̇ {:?} vs {:?}", qd, fd_v);
        prop_assert!((qdd - fd_a).norm() < 1e-4, "q̈ {:?} vs {:?}", qdd, fd_a);
    }
}

#[test]
fn an_unreachable_point_names_the_cluster() {
    let k = kin();
    // Far above the robot: every link is too short; cluster 1 is reported first.
    let err = k.inverse3(&Vector3::new(1.367, -0.878, 3.0)).unwrap_err();
    match &err {
        KinematicsError::Unreachable { chain, reason, .. } => {
            assert_eq!(*chain, 1);
            assert!(reason.contains("too short"), "{reason}");
        }
        other => panic!("{other}"),
    }
    assert!(k.inverse3(&Vector3::new(f64::NAN, 0.0, 0.0)).is_err());
    // Carts pulled apart so far that the link spheres cannot meet: an error, never NaN.
    let err = k.forward3(&Vector3::new(-5.0, 0.86, 5.0)).unwrap_err();
    assert!(matches!(err, KinematicsError::NoAssembly { .. }), "{err}");
    let err = k.forward(&DVector::from_vec(vec![1.0, 2.0])).unwrap_err();
    assert_eq!(err, KinematicsError::Dimension { expected: 3, got: 2 });
}

#[test]
fn singularity_margins_are_positive_in_the_workspace_and_vanish_at_a_serial_singularity() {
    let k = kin();
    let m = k.singularity_margins(&Vector3::new(1.367, -0.878, 0.55)).unwrap();
    assert!(m.serial > 0.3 && m.parallel > 0.05, "{m:?}");
    // Cluster 3's link is perpendicular to its track when d_y² + d_z² = L² (IK radicand zero).
    let c = k.clusters()[2];
    let r = Vector3::from(c.offset);
    // Keep z = 0.55 and move y until d_y² + d_z² = L₃² (clusters 1 and 2 still reach it).
    let dz: f64 = 0.55 - r.z;
    let p = Vector3::new(1.367, r.y - (c.length * c.length - dz * dz).sqrt() + 1e-12, 0.55);
    let m = k.singularity_margins(&p).unwrap();
    assert!(m.serial < 1e-5, "{m:?}");
}
