//! The adapter on real UDP (127.0.0.1): against the simulated controller around a toy plant,
//! and against a scripted fake controller for every way a trial must stop.

mod common;

use common::*;
use ilc_core::*;
use ilc_egm::proto::egm::*;
use ilc_egm::*;
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

#[test]
fn a_trial_over_udp_equals_the_in_process_controller() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut plant = EgmPlant::new(config()).unwrap();
    let cmd = command(400, 0.01);
    let srv = server(&plant, 400, Faults::default());
    let data = plant.run_trial(&cmd).unwrap();
    let truth = srv.stop().unwrap();
    let session = truth.iter().find(|t| t.completed).unwrap();
    let mut local = ControllerModel::new(Toy::default(), LoopLaw::default(), map()).unwrap();
    let expected = local.run_trial(&cmd).unwrap();
    // The feedback crosses the wire in millimetres.
    let wire: Vec<f64> = expected
        .measured
        .get("px")
        .unwrap()
        .iter()
        .map(|v| (v * 1000.0) / 1000.0)
        .collect();
    let d = max_diff(data.measured.get("px").unwrap(), &wire);
    println!(
        "missed replies {}, max |Δpx| {d:e}, {:?}",
        session.missed_replies, data.diagnostics
    );
    if session.missed_replies == 0 {
        // Nothing lost: the same bits, through degrees and millimetres and back.
        assert_eq!(d, 0.0);
        let acc = max_diff(data.measured.get("acc").unwrap(), expected.measured.get("acc").unwrap());
        assert_eq!(
            acc, 0.0,
            "the sensor stream aligned by time stamps is exactly the controller's"
        );
    } else {
        assert!(
            d < 1e-3,
            "a few held cycles (this machine was descheduled) move the robot little: {d}"
        );
    }
    assert_eq!(data.measured.len(), 400);
    assert_eq!(data.diagnostics["egm_lost"], 0.0);
    assert!((data.diagnostics["egm_period_p50_ms"] - 4.0).abs() < 0.2);
    assert!(data.diagnostics["egm_jitter_p99_ms"].is_finite());
    assert_eq!(data.diagnostics["sensor_missing_samples"], 0.0);
    assert!(data.truth.is_none(), "hardware has no truth");
}

#[test]
fn lossy_duplicating_reordering_and_garbled_links_still_complete_and_say_so() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut plant = EgmPlant::new(config()).unwrap();
    let faults = Faults {
        loss: 0.02,
        delay_ms: 1.0,
        duplicate: 0.03,
        reorder: 0.03,
        malformed: 0.03,
        ..Faults::default()
    };
    let srv = server(&plant, 500, faults);
    let data = plant.run_trial(&command(500, 0.01)).unwrap();
    let truth = srv.stop().unwrap();
    let d = &data.diagnostics;
    println!("{d:?}");
    assert!(
        d["egm_lost"] > 0.0 && d["egm_late_or_duplicate"] > 0.0 && d["egm_rejected_datagrams"] > 0.0,
        "{d:?}"
    );
    for c in data.measured.channels() {
        let bad: Vec<usize> = c
            .values
            .iter()
            .enumerate()
            .filter(|(_, v)| !v.is_finite())
            .map(|(i, _)| i)
            .collect();
        assert!(
            bad.is_empty(),
            "{}: non-finite at {bad:?} (lost samples are interpolated)",
            c.name
        );
    }
    assert!(
        truth.iter().any(|t| t.completed && t.missed_replies > 0),
        "the controller lost replies too"
    );
}

#[test]
fn unsafe_or_malformed_commands_are_refused_before_anything_moves() {
    let mut plant = EgmPlant::new(config()).unwrap();
    let mut far = command(100, 0.01);
    far.input.values_mut(0)[50] = 2.0;
    match plant.run_trial(&far) {
        Err(PlantError::Refused { sample: 50, reason }) => assert!(reason.contains("outside"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let mut fast = command(100, 0.01);
    fast.input.values_mut(1)[30] = 0.01;
    match plant.run_trial(&fast) {
        Err(PlantError::Refused { sample: 30, reason }) => assert!(reason.contains("speed"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let mut jump = command(100, 0.01);
    for (i, u) in jump.input.values_mut(0).iter_mut().enumerate() {
        *u = 0.006 * (1.0 - i as f64 / 50.0).max(0.0);
    }
    match plant.run_trial(&jump) {
        Err(PlantError::Refused { sample: 0, reason }) => assert!(reason.contains("rest position"), "{reason}"),
        other => panic!("{other:?}"),
    }
    let mut nan = command(100, 0.01);
    nan.input.values_mut(0)[3] = f64::NAN;
    assert!(plant.run_trial(&nan).is_err());
    let mut joint = command(100, 0.01);
    joint.injection = InjectionPoint::MotorReference;
    assert!(plant.run_trial(&joint).is_err(), "no motor references, no joint limits");
    let mut cfg = config();
    cfg.start_timeout_s = 0.2;
    let mut idle = EgmPlant::new(cfg).unwrap();
    match idle.run_trial(&command(100, 0.01)) {
        Err(PlantError::Failed(r)) => assert!(r.contains("no session started"), "{r}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_simulated_controller_binds_loopback_unless_told_otherwise() {
    let model = ControllerModel::new(Toy::default(), LoopLaw::default(), map()).unwrap();
    let mut cfg = ServerConfig::new(
        SocketAddr::from(([127, 0, 0, 1], 6510)),
        InjectionPoint::ToolReference,
        START.to_vec(),
        10,
    );
    cfg.bind = SocketAddr::from(([0, 0, 0, 0], 0));
    let err = SimController::new(model, cfg).err().expect("refused");
    assert!(err.to_string().contains("loopback"), "{err}");
    assert!(
        ServerConfig::new(
            SocketAddr::from(([127, 0, 0, 1], 1)),
            InjectionPoint::ToolReference,
            vec![],
            10
        )
        .bind
        .ip()
        .is_loopback()
    );
}

/// A scripted controller: message `i` is `script(i)` (None: nothing that cycle), every 4 ms,
/// to `to`; returns the replies it got.
fn fake(
    to: SocketAddr,
    cycles: usize,
    script: impl Fn(u32) -> Option<Vec<u8>> + Send + 'static,
) -> std::thread::JoinHandle<Vec<EgmSensor>> {
    fake_on(UdpSocket::bind("127.0.0.1:0").unwrap(), to, cycles, script)
}

/// [`fake`] sending from `sock`.
fn fake_on(
    sock: UdpSocket,
    to: SocketAddr,
    cycles: usize,
    script: impl Fn(u32) -> Option<Vec<u8>> + Send + 'static,
) -> std::thread::JoinHandle<Vec<EgmSensor>> {
    std::thread::spawn(move || {
        sock.set_nonblocking(true).unwrap();
        let mut replies = Vec::new();
        let mut buf = [0u8; 4096];
        // Let the adapter start listening (it drains what came before the trial).
        std::thread::sleep(Duration::from_millis(150));
        for i in 0..cycles as u32 {
            if let Some(bytes) = script(i) {
                sock.send_to(&bytes, to).unwrap();
            }
            std::thread::sleep(Duration::from_millis(4));
            while let Ok((n, _)) = sock.recv_from(&mut buf) {
                replies.push(ilc_egm::codec::decode_sensor(&buf[..n]).unwrap());
            }
        }
        // Replies still on their way: a loaded machine delays the adapter's last answers past
        // the last send (CI counted too few once). Quiet for 300 ms means the adapter is done.
        sock.set_nonblocking(false).unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(300))).unwrap();
        while let Ok((n, _)) = sock.recv_from(&mut buf) {
            replies.push(ilc_egm::codec::decode_sensor(&buf[..n]).unwrap());
        }
        replies
    })
}

fn message(i: u32, pos: [f64; 3], motors_on: bool) -> Vec<u8> {
    let mm = |v: f64| v * 1000.0;
    let deg = |v: f64| v.to_degrees();
    ilc_egm::codec::encode(&EgmRobot {
        header: Some(EgmHeader {
            seqno: Some(i),
            tm: Some(4 * i),
            mtype: Some(egm_header::MessageType::MsgtypeData as i32),
        }),
        feed_back: Some(EgmFeedBack {
            joints: Some(EgmJoints {
                joints: pos.iter().map(|v| deg(*v)).collect(),
            }),
            cartesian: Some(EgmPose {
                pos: Some(EgmCartesian {
                    x: mm(pos[0]),
                    y: mm(pos[1]),
                    z: mm(pos[2]),
                }),
                ..Default::default()
            }),
            time: Some(EgmClock {
                sec: 100,
                usec: 4000 * i as u64,
            }),
            ..Default::default()
        }),
        motor_state: Some(EgmMotorState {
            state: if motors_on { 1 } else { 2 },
        }),
        rapid_exec_state: Some(EgmRapidCtrlExecState { state: 2 }),
        ..Default::default()
    })
}

fn scripted(
    script: impl Fn(u32) -> Option<Vec<u8>> + Send + 'static,
    cycles: usize,
) -> (Result<TrialData, PlantError>, Vec<EgmSensor>) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let mut cfg = config();
    cfg.sensor = None;
    let mut plant = EgmPlant::new(cfg).unwrap();
    let robot = fake(plant.local_addr().unwrap(), cycles, script);
    let out = plant.run_trial(&command(60, 0.001));
    (out, robot.join().unwrap())
}

fn assert_aborted(out: Result<TrialData, PlantError>, at: usize, words: &str) {
    match out {
        Err(PlantError::Aborted { sample, reason }) => {
            assert_eq!(sample, at, "{reason}");
            assert!(reason.contains(words), "{reason}");
        }
        other => panic!("expected an abort at {at}, got {other:?}"),
    }
}

/// After an abort the last reply holds: zero speed.
fn assert_held(replies: &[EgmSensor]) {
    let last = replies.last().expect("replies");
    let v = &last.speed_ref.as_ref().unwrap().cartesians.as_ref().unwrap().value;
    assert!(v.iter().all(|x| *x == 0.0), "{v:?}");
}

#[test]
fn motors_off_mid_trial_aborts_and_holds() {
    let (out, replies) = scripted(|i| Some(message(i, START, i < 20)), 40);
    assert_aborted(out, 20, "motors are off");
    assert_held(&replies);
    assert_eq!(replies.len(), 21, "20 answers and one hold, then silence");
}

#[test]
fn nan_feedback_aborts() {
    let (out, replies) = scripted(
        |i| Some(message(i, if i == 7 { [f64::NAN, 0.0, 0.0] } else { START }, true)),
        30,
    );
    assert_aborted(out, 7, "non-finite");
    assert_held(&replies);
}

#[test]
fn too_many_lost_in_a_row_aborts() {
    let (out, _) = scripted(|i| (!(6..12).contains(&i)).then(|| message(i, START, true)), 30);
    assert_aborted(out, 12, "6 messages in a row");
}

#[test]
fn a_silent_controller_aborts_the_trial_as_a_lost_link() {
    let (out, replies) = scripted(|i| (i < 25).then(|| message(i, START, true)), 120);
    assert_aborted(out, 25, "link lost");
    assert_held(&replies);
}

#[test]
fn a_robot_away_from_the_start_is_refused_and_never_answered() {
    let (out, replies) = scripted(|i| Some(message(i, [START[0] + 0.01, START[1], START[2]], true)), 10);
    match out {
        Err(PlantError::Refused { sample: 0, reason }) => assert!(reason.contains("jump"), "{reason}"),
        other => panic!("{other:?}"),
    }
    assert!(
        replies.is_empty(),
        "a refused start sends nothing, not even a hold: {} replies",
        replies.len()
    );
}

#[test]
fn garbage_and_duplicates_are_skipped_and_lost_samples_interpolated() {
    let (out, _) = scripted(
        |i| match i {
            5 => Some(vec![0xff; 17]),
            9 => Some(message(8, START, true)),
            13 | 14 => None,
            _ => Some(message(i, START, true)),
        },
        70,
    );
    let data = out.unwrap();
    let d = &data.diagnostics;
    assert_eq!(
        (d["egm_lost"], d["egm_late_or_duplicate"], d["egm_rejected_datagrams"]),
        (4.0, 1.0, 1.0),
        "{d:?}"
    );
    let t = data.measured.get("egm_time").unwrap();
    assert!(
        (t[13] - (100.0 + 13.0 * 0.004)).abs() < 1e-9,
        "time interpolated across the gap: {}",
        t[13]
    );
}

#[test]
fn a_session_that_ends_early_aborts_the_trial_instead_of_mixing_sessions() {
    // Seqno 0..29, then the controller starts over (a RAPID program restarted mid-trial).
    let (out, replies) = scripted(|i| Some(message(if i < 30 { i } else { i - 30 }, START, true)), 50);
    assert_aborted(out, 30, "new EGM session");
    assert_held(&replies);
}

/// Issue 16: a session is accepted only from the configured controller. A stray sender's
/// seqno-0 messages neither start the trial nor join it; alone, they are named in the timeout.
#[test]
fn a_stray_sender_neither_starts_nor_joins_a_session() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let controller = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut cfg = config();
    cfg.sensor = None;
    cfg.controller = controller.local_addr().unwrap().to_string();
    let mut plant = EgmPlant::new(cfg.clone()).unwrap();
    let to = plant.local_addr().unwrap();
    // The stray sender starts first and keeps sending a session of its own.
    let stray = fake(to, 70, |i| Some(message(i, START, true)));
    std::thread::sleep(Duration::from_millis(40));
    let robot = fake_on(controller, to, 70, |i| Some(message(i, START, true)));
    let data = plant.run_trial(&command(60, 0.001)).unwrap();
    // Every message but the last (which the session ends with) is answered.
    let answered = robot.join().unwrap().len();
    assert!(answered >= 59, "the controller was answered {answered} times");
    assert!(stray.join().unwrap().is_empty(), "the stray sender got no reply");
    let d = &data.diagnostics;
    assert!(d["egm_foreign_datagrams"] >= 10.0, "{d:?}");
    assert_eq!(d["egm_lost"], 0.0, "{d:?}");

    // Alone, the stray sender starts nothing: the timeout says what was ignored.
    cfg.start_timeout_s = 0.5;
    cfg.controller = "127.0.0.2".into();
    let mut plant = EgmPlant::new(cfg.clone()).unwrap();
    let stray = fake(plant.local_addr().unwrap(), 60, |i| Some(message(i, START, true)));
    let err = plant.run_trial(&command(60, 0.001)).unwrap_err().to_string();
    stray.join().unwrap();
    assert!(
        err.contains("no session started") && err.contains("ignored") && err.contains("127.0.0.2"),
        "{err}"
    );
    cfg.controller = "the robot".into();
    let err = EgmPlant::new(cfg).err().unwrap().to_string();
    assert!(err.contains("controller: `the robot`"), "{err}");
}
