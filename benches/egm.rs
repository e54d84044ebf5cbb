//! The EGM adapter's per-cycle work: decoding a fully populated `EgmRobot` (≈ 1.1 KB on a real
//! controller) and encoding the reply, and one cycle of the simulated controller (the EGM loop
//! around the streamed Gantry-Tau). The 4 ms cycle is the budget.
//!
//! `cargo bench --bench egm`

use criterion::{Criterion, criterion_group, criterion_main};
use gantry_tau::cases::Setup;
use gantry_tau::egm;
use ilc::core::InjectionPoint;
use ilc::egm::proto::egm::*;
use ilc::egm::{LoopLaw, Reference, codec};
use std::hint::black_box;

fn robot() -> EgmRobot {
    let joints = EgmJoints {
        joints: vec![10.0, -20.0, 30.0, 0.0, 45.0, 90.0],
    };
    let pose = EgmPose {
        pos: Some(EgmCartesian {
            x: 1367.0,
            y: -878.0,
            z: 550.0,
        }),
        orient: Some(EgmQuaternion {
            u0: 1.0,
            u1: 0.0,
            u2: 0.0,
            u3: 0.0,
        }),
        euler: Some(EgmEuler { x: 0.0, y: 0.0, z: 0.0 }),
    };
    let fb = EgmFeedBack {
        joints: Some(joints.clone()),
        cartesian: Some(pose),
        external_joints: Some(joints),
        time: Some(EgmClock { sec: 1, usec: 2 }),
        time_stamp: Some(EgmTimestamp { sec: 1, nsec: 2 }),
    };
    EgmRobot {
        header: Some(EgmHeader {
            seqno: Some(1),
            tm: Some(4),
            mtype: Some(egm_header::MessageType::MsgtypeData as i32),
        }),
        planned: Some(EgmPlanned {
            joints: fb.joints.clone(),
            cartesian: fb.cartesian,
            external_joints: fb.external_joints.clone(),
            time: fb.time,
            time_stamp: fb.time_stamp,
        }),
        feed_back: Some(fb),
        motor_state: Some(EgmMotorState { state: 1 }),
        mci_state: Some(EgmMciState { state: 3 }),
        mci_convergence_met: Some(true),
        test_signals: Some(EgmTestSignals { signals: vec![0.0; 12] }),
        rapid_exec_state: Some(EgmRapidCtrlExecState { state: 2 }),
        measured_force: Some(codec::encode(&EgmMeasuredForce {
            fc_active: Some(false),
            force: vec![0.0; 6],
        })),
        utilization_rate: Some(20.0),
        move_index: Some(1),
    }
}

fn bench_codec(c: &mut Criterion) {
    let bytes = codec::encode(&robot());
    let reply = EgmSensor {
        header: Some(EgmHeader {
            seqno: Some(1),
            tm: None,
            mtype: Some(egm_header::MessageType::MsgtypeCorrection as i32),
        }),
        planned: robot().planned,
        speed_ref: Some(EgmSpeedRef {
            joints: None,
            cartesians: Some(EgmCartesianSpeed { value: vec![0.0; 6] }),
            external_joints: None,
        }),
    };
    c.bench_function(&format!("egm decode EgmRobot ({} bytes)", bytes.len()), |b| {
        b.iter(|| codec::decode_robot(black_box(&bytes)).unwrap())
    });
    c.bench_function("egm encode EgmSensor", |b| b.iter(|| codec::encode(black_box(&reply))));
}

fn bench_controller_cycle(c: &mut Criterion) {
    let setup = Setup::default();
    let mut model = egm::controller(&setup, 1, LoopLaw::default()).unwrap();
    let start = egm::start(&setup, InjectionPoint::ToolReference).unwrap();
    let n = setup.path.len();
    c.bench_function("egm simulated controller: one 1500-cycle session (Gantry-Tau)", |b| {
        b.iter(|| {
            model.begin(0, InjectionPoint::ToolReference, &start, n).unwrap();
            for _ in 1..n {
                model.advance(Some(Reference::hold(start.clone()))).unwrap();
            }
            black_box(model.finish().unwrap())
        })
    });
}

criterion_group!(benches, bench_codec, bench_controller_cycle);
criterion_main!(benches);
