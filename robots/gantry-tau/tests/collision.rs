//! The collision check before a trial: on the default path it passes with the true closest
//! approaches (the pruned scan equals an independent brute-force one), a command that brings
//! links too close or a link into a frame box is refused with the sample and the pair, and a
//! path outside the workspace or the gauge range is refused before any trial runs.

use gantry_tau::{FrameBox, GantryTauConfig, GantryTauSim, path};
use ilc_core::{InjectionPoint, PlantError, Signals, TrialCommand};
use nalgebra::Vector3;

/// One link at one sample: cluster, `cluster.link` label, cart end, plate end.
type LinkSegment = (usize, String, Vector3<f64>, Vector3<f64>);

/// Every physical link's segment at every sample, rebuilt from the config alone.
fn segments(cfg: &GantryTauConfig, path: &Signals) -> Vec<Vec<LinkSegment>> {
    let k = cfg.nominal_kinematics().unwrap();
    let (x, y, z) = (path.get("x").unwrap(), path.get("y").unwrap(), path.get("z").unwrap());
    (0..path.len())
        .map(|s| {
            let p = Vector3::new(x[s], y[s], z[s]);
            let q = k.inverse3(&p).unwrap();
            let mut out = Vec::new();
            for (i, offs) in cfg.collision.link_offsets.iter().enumerate() {
                let plate = Vector3::from(cfg.collision.plate_attachments[i]);
                for (j, o) in offs.iter().enumerate() {
                    let off = plate + Vector3::from(*o);
                    let a = Vector3::from(k.clusters()[i].offset) + Vector3::x() * q[i] + off;
                    out.push((i + 1, format!("{}.{}", i + 1, j + 1), a, p + off));
                }
            }
            out
        })
        .collect()
}

/// Segment–segment distance by nested ternary search (the distance is convex in both
/// parameters): an independent reference for parry, to ≈ 1e-7 m after 40 steps per level.
fn segment_distance(a0: Vector3<f64>, a1: Vector3<f64>, b0: Vector3<f64>, b1: Vector3<f64>) -> f64 {
    let ternary = |f: &dyn Fn(f64) -> f64| {
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..40 {
            let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
            if f(m1) < f(m2) { hi = m2 } else { lo = m1 }
        }
        f((lo + hi) / 2.0)
    };
    ternary(&|s| {
        let pa = a0 + (a1 - a0) * s;
        ternary(&|t| (pa - (b0 + (b1 - b0) * t)).norm())
    })
}

/// The smallest inter-cluster link distance of each sample and the pair, brute force.
fn link_distances(cfg: &GantryTauConfig, path: &Signals) -> Vec<(f64, String, String)> {
    let r = cfg.collision.link_radius_m;
    segments(cfg, path)
        .iter()
        .map(|links| {
            let mut best = (f64::INFINITY, String::new(), String::new());
            for (i, a) in links.iter().enumerate() {
                for b in &links[i + 1..] {
                    if a.0 != b.0 {
                        let d = segment_distance(a.2, a.3, b.2, b.3) - 2.0 * r;
                        if d < best.0 {
                            best = (d, a.1.clone(), b.1.clone());
                        }
                    }
                }
            }
            best
        })
        .collect()
}

fn path_every(path: &Signals, step: usize) -> Signals {
    let idx: Vec<usize> = (0..path.len()).step_by(step).collect();
    let ch = path
        .channels()
        .iter()
        .map(|c| {
            ilc_core::Channel::new(
                c.name.clone(),
                c.unit.clone(),
                idx.iter().map(|i| c.values[*i]).collect(),
            )
        })
        .collect();
    Signals::new(path.sample_time_s(), ch).unwrap()
}

#[test]
fn the_default_path_passes_with_the_true_closest_approach() {
    let sim = GantryTauSim::default_robot(1);
    // Every 10th sample keeps the brute-force reference fast; the check sees the same samples.
    let p = path_every(&path::default_path(), 10);
    let check = sim.validate_path(&p, true).unwrap();
    let brute = link_distances(sim.config(), &p);
    let (d, a, b) = brute.iter().min_by(|x, y| x.0.total_cmp(&y.0)).cloned().unwrap();
    assert!(
        (check.min_link_distance_m - d).abs() < 1e-6,
        "{} vs {d}",
        check.min_link_distance_m
    );
    // The closest approach can be a tie over many samples (plate ends of two links are a
    // rigid distance apart): compare the pair and the distance at the reported sample.
    let (at, ca, cb) = &check.min_link_pair;
    assert_eq!((ca, cb), (&a, &b));
    assert!((brute[*at].0 - d).abs() < 1e-6);
    assert!(check.min_link_distance_m > sim.config().collision.min_link_distance_m);
    assert!(check.min_frame_clearance_m > sim.config().collision.min_frame_clearance_m);
    assert!(check.min_frame_clearance_m.is_finite());
}

#[test]
fn links_brought_too_close_are_refused_with_sample_and_pair() {
    let p = path_every(&path::default_path(), 10);
    let brute = link_distances(&GantryTauConfig::default_config(), &p);
    let overall = brute.iter().map(|b| b.0).fold(f64::INFINITY, f64::min);
    // Demand 0.1 mm more than the path's closest approach: the first sample closer than that
    // must be refused, naming its pair.
    let mut cfg = GantryTauConfig::default_config();
    cfg.collision.min_link_distance_m = overall + 1e-4;
    let sim = GantryTauSim::new(cfg.clone(), 1).unwrap();
    let first = brute
        .iter()
        .position(|b| b.0 < cfg.collision.min_link_distance_m)
        .unwrap();
    let err = sim.validate_path(&p, false).unwrap_err();
    match &err {
        PlantError::Refused { sample, reason } => {
            assert_eq!(*sample, first);
            let (_, a, b) = &brute[first];
            assert!(reason.contains(&format!("links {a} and {b}")), "{reason}");
        }
        other => panic!("{other}"),
    }
}

#[test]
fn a_link_driven_into_the_frame_is_refused() {
    // An obstacle box just beside the plate end of link 3.1 at the start of the path.
    let mut cfg = GantryTauConfig::default_config();
    let p = path::default_path();
    let seg = &segments(&cfg, &p)[0];
    let end = seg.iter().find(|l| l.1 == "3.1").unwrap().3;
    cfg.collision.frame.push(FrameBox {
        name: "fixture".into(),
        center: [end.x, end.y + 0.05, end.z],
        half_extents: [0.02, 0.02, 0.02],
        mounted_cluster: 0,
    });
    let sim = GantryTauSim::new(cfg, 1).unwrap();
    let cmd = TrialCommand {
        iteration: 0,
        input: p.zeros_like(),
        reference: p,
        injection: InjectionPoint::ToolReference,
    };
    let err = sim.check_command(&cmd).unwrap_err();
    assert!(matches!(err, PlantError::Refused { sample: 0, .. }), "{err}");
    assert!(
        err.to_string().contains("link 3.1") && err.to_string().contains("fixture"),
        "{err}"
    );
    // run_trial runs the same check before anything moves.
    let mut sim = sim;
    assert!(ilc_core::Plant::run_trial(&mut sim, &cmd).is_err());
}

#[test]
fn paths_outside_the_workspace_or_the_gauge_range_are_refused_before_a_trial() {
    let sim = GantryTauSim::default_robot(1);
    let mut p = path::default_path();
    p.get_mut("y").unwrap()[321] = -0.878 + 0.016; // 16 mm from the gauge centre
    let err = sim.validate_path(&p, true).unwrap_err();
    assert!(matches!(err, PlantError::Refused { sample: 321, .. }), "{err}");
    assert!(err.to_string().contains("gauge"), "{err}");
    assert!(sim.validate_path(&p, false).is_ok(), "without gauges the path is fine");
    let mut p = path::default_path();
    p.get_mut("z").unwrap()[1000] = 2.5;
    let err = sim.validate_path(&p, false).unwrap_err();
    assert!(matches!(err, PlantError::Refused { sample: 1000, .. }), "{err}");
}
