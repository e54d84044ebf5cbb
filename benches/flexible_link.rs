//! One 6 s trial (1500 samples, 6000 rapier substeps at 1 kHz) of the 10-segment flexible link
//! on its default swing, and beside it the floor rapier itself sets: its forward kinematics and
//! mass-matrix assembly for the same chain, 6000 times (once per substep, as its solver does).
//! Then the same bar cut into 5 and 20 segments, for how the trial grows with the chain.
//! Run: `cargo bench --bench flexible_link`.

use criterion::{Criterion, criterion_group, criterion_main};
use flexible_link::{Body, Chain, FlexibleLinkSim, path};
use ilc::core::{InjectionPoint, Plant, TrialCommand};
use rapier3d_f64::prelude::*;
use std::hint::black_box;

/// The chain as a rapier multibody on a fixed base, the way `FlexibleLinkSim` builds it.
fn multibody(chain: &Chain) -> (RigidBodySet, MultibodyJointSet, MultibodyJointHandle) {
    let mut bodies = RigidBodySet::new();
    let mut joints = MultibodyJointSet::new();
    let mut parent = bodies.insert(RigidBodyBuilder::fixed());
    let (mut along, mut parent_length, mut last) = (0.0, 0.0, None);
    for b in &chain.bodies {
        let inertia = Vector::new(b.izz, b.izz, b.izz);
        let h = bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(along, 0.0, 0.0))
                .additional_mass_properties(MassProperties::new(Vector::new(b.com_x, 0.0, 0.0), b.mass, inertia)),
        );
        let joint = RevoluteJointBuilder::new(Vector::Z)
            .local_anchor1(Vector::new(parent_length, 0.0, 0.0))
            .local_anchor2(Vector::ZERO);
        last = Some(joints.insert(parent, h, joint, true).expect("a chain"));
        (parent, parent_length) = (h, b.length);
        along += b.length;
    }
    // One step settles the mass properties and the fixed root, as in a trial.
    let params = IntegrationParameters::default();
    PhysicsPipeline::new().step(
        Vector::ZERO,
        &params,
        &mut IslandManager::new(),
        &mut DefaultBroadPhase::default(),
        &mut NarrowPhase::new(),
        &mut bodies,
        &mut ColliderSet::new(),
        &mut ImpulseJointSet::new(),
        &mut joints,
        &mut SoftBodySet::new(),
        &mut CCDSolver::new(),
        &(),
        &(),
    );
    (bodies, joints, last.expect("a segment"))
}

/// The shipped 1 m bar cut into `n` pieces with a hinge at the middle of each, laid out as the
/// shipped URDF is (the root half piece on the hub, whose inertial is kept, then `n − 1` full
/// segments and a half one); each piece keeps the bar's mass per length and section, and each
/// hinge the bar's bending stiffness, `EI / l`.
fn cut(n: usize) -> Chain {
    let mut chain = Chain::default_chain();
    let full = chain.segments()[0].clone();
    let ei = chain.settings.flex.stiffness_nm_per_rad * full.length;
    // The section's own term of the segment inertia, izz − m l²/12, per mass.
    let section = (full.izz - full.mass * full.length.powi(2) / 12.0) / full.mass;
    let (mu, h) = (full.mass / full.length, chain.length() / n as f64);
    chain.bodies.truncate(1);
    chain.bodies[0].length = h / 2.0;
    chain.bodies.extend((0..n).map(|i| {
        let l = if i + 1 < n { h } else { h / 2.0 };
        Body {
            name: format!("seg{}", i + 1),
            mass: mu * l,
            com_x: l / 2.0,
            izz: mu * l * (l * l / 12.0 + section),
            length: l,
            ..full.clone()
        }
    }));
    chain.settings.flex.stiffness_nm_per_rad = ei / h;
    chain
}

fn trial(sim: &FlexibleLinkSim) -> TrialCommand {
    let r = path::default_path(sim.chain().length(), sim.chain().settings.sample_time_s);
    TrialCommand {
        iteration: 0,
        input: r.select(&["y"]).unwrap().zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    }
}

fn bench(c: &mut Criterion) {
    let mut sim = FlexibleLinkSim::default_robot(1);
    let cmd = trial(&sim);
    let mut g = c.benchmark_group("flexible_link");
    g.sample_size(10);
    g.bench_function("trial_6s_10_segments", |b| {
        b.iter(|| black_box(sim.run_trial(&cmd).unwrap()))
    });
    // `dof_inverse_inertia` is rapier's public door to the same forward kinematics and
    // mass-matrix assembly its solver runs each substep (plus 11 small LU solves).
    let (bodies, mut joints, handle) = multibody(sim.chain());
    let substeps = 1500 * sim.chain().settings.internal_steps;
    g.bench_function("rapier_mass_matrix_x6000", |b| {
        b.iter(|| {
            let (mb, _) = joints.get_mut(handle).unwrap();
            for _ in 0..substeps {
                black_box(mb.dof_inverse_inertia(&bodies));
            }
        })
    });
    for n in [5, 20] {
        let mut sim = FlexibleLinkSim::new(cut(n), 1);
        let cmd = trial(&sim);
        g.bench_function(format!("trial_6s_{n}_segments"), |b| {
            b.iter(|| black_box(sim.run_trial(&cmd).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
