//! Datagram encode/decode: round trips of every message; RobotWare 6 and 7 datagrams built from
//! each wire format, told apart and read in their own layout; the cycle's allocation-free
//! decoder agreeing with prost; garbage, truncated and oversized datagrams rejected without
//! panic (bounded fuzzing).

use ilc_egm::codec::{self, DecodeError, MAX_DATAGRAM};
use ilc_egm::proto::egm::*;
use ilc_egm::proto::sensor::SensorSample;
use ilc_egm::version::{self, RobotWare, VersionSetting};
use ilc_egm::wire::RobotView;
use proptest::prelude::*;
use prost::Message;

fn header(seqno: u32, t: egm_header::MessageType) -> Option<EgmHeader> {
    Some(EgmHeader {
        seqno: Some(seqno),
        tm: Some(4 * seqno),
        mtype: Some(t as i32),
    })
}

fn pose(x: f64) -> EgmPose {
    EgmPose {
        pos: Some(EgmCartesian { x, y: -878.0, z: 550.0 }),
        orient: Some(EgmQuaternion {
            u0: 1.0,
            u1: 0.0,
            u2: 0.0,
            u3: 0.0,
        }),
        euler: Some(EgmEuler {
            x: 0.0,
            y: 90.0,
            z: 0.0,
        }),
    }
}

/// Every field of `EgmRobot` set.
fn full_robot() -> EgmRobot {
    let fb = EgmFeedBack {
        joints: Some(EgmJoints {
            joints: vec![1.0, -2.5, 3.25, 0.0, 90.0, -180.0],
        }),
        cartesian: Some(pose(1367.0)),
        external_joints: Some(EgmJoints { joints: vec![1500.0] }),
        time: Some(EgmClock { sec: 12, usec: 345_678 }),
        time_stamp: Some(EgmTimestamp {
            sec: 12,
            nsec: 345_678_000,
        }),
    };
    EgmRobot {
        header: header(42, egm_header::MessageType::MsgtypeData),
        feed_back: Some(fb.clone()),
        planned: Some(EgmPlanned {
            joints: fb.joints.clone(),
            cartesian: fb.cartesian,
            external_joints: fb.external_joints.clone(),
            time: fb.time,
            time_stamp: fb.time_stamp,
        }),
        motor_state: Some(EgmMotorState {
            state: egm_motor_state::MotorStateType::MotorsOn as i32,
        }),
        mci_state: Some(EgmMciState {
            state: egm_mci_state::MciStateType::MciRunning as i32,
        }),
        mci_convergence_met: Some(true),
        test_signals: Some(EgmTestSignals { signals: vec![0.5; 12] }),
        rapid_exec_state: Some(EgmRapidCtrlExecState {
            state: egm_rapid_ctrl_exec_state::RapidCtrlExecStateType::RapidRunning as i32,
        }),
        measured_force: Some(codec::encode(&EgmMeasuredForce {
            fc_active: Some(true),
            force: vec![1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
        })),
        utilization_rate: Some(37.5),
        move_index: Some(3),
    }
}

fn full_sensor() -> EgmSensor {
    EgmSensor {
        header: header(7, egm_header::MessageType::MsgtypeCorrection),
        planned: Some(EgmPlanned {
            joints: Some(EgmJoints {
                joints: vec![10.0, 20.0, 30.0],
            }),
            cartesian: Some(pose(1368.5)),
            external_joints: None,
            time: None,
            time_stamp: None,
        }),
        speed_ref: Some(EgmSpeedRef {
            joints: Some(EgmJoints {
                joints: vec![0.1, 0.2, 0.3],
            }),
            cartesians: Some(EgmCartesianSpeed {
                value: vec![5.0, -5.0, 0.0, 0.0, 0.0, 0.0],
            }),
            external_joints: Some(EgmJoints { joints: vec![0.0] }),
        }),
    }
}

#[test]
fn every_message_round_trips() {
    let robot = full_robot();
    let bytes = codec::encode(&robot);
    assert!(bytes.len() < MAX_DATAGRAM);
    assert_eq!(codec::decode_robot(&bytes).unwrap(), robot);
    let sensor = full_sensor();
    assert_eq!(codec::decode_sensor(&codec::encode(&sensor)).unwrap(), sensor);
    let sample = SensorSample {
        seqno: 9,
        time_s: 12.345678,
        values: vec![0.1, -9.81, f64::NAN],
    };
    let back = codec::decode_sample(&codec::encode(&sample)).unwrap();
    assert_eq!((back.seqno, back.time_s), (9, 12.345678));
    assert_eq!(back.values[..2], [0.1, -9.81]);
    assert!(back.values[2].is_nan(), "NaN (a gauge out of range) survives the wire");
    // The nested messages on their own, too.
    let fb = full_robot().feed_back.unwrap();
    assert_eq!(EgmFeedBack::decode(fb.encode_to_vec().as_slice()).unwrap(), fb);
}

/// Appends a protobuf key.
fn key(out: &mut Vec<u8>, field: u32, wire: u8) {
    varint(out, ((field << 3) | wire as u32) as u64);
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    loop {
        let b = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(b);
            return;
        }
        out.push(b | 0x80);
    }
}

fn nested(out: &mut Vec<u8>, field: u32, body: &[u8]) {
    key(out, field, 2);
    varint(out, body.len() as u64);
    out.extend_from_slice(body);
}

fn double(out: &mut Vec<u8>, field: u32, v: f64) {
    key(out, field, 1);
    out.extend_from_slice(&v.to_le_bytes());
}

/// An `EgmRobot` as an RW7 controller lays it out, built byte by byte from the wire format
/// (not by prost): header, joint feedback, motor and RAPID state, `measuredForce` with
/// `fcActive` = 1 and `force` = 2 as unpacked doubles, and a field this schema does not
/// declare (RAPIDfromRobot = 13).
fn rw7_datagram(force_field: u32) -> Vec<u8> {
    let mut h = Vec::new();
    key(&mut h, 1, 0);
    varint(&mut h, 5);
    key(&mut h, 2, 0);
    varint(&mut h, 20);
    key(&mut h, 3, 0);
    varint(&mut h, 2);
    let mut joints = Vec::new();
    for v in [10.0, 20.0, 30.0] {
        double(&mut joints, 1, v);
    }
    let mut fb = Vec::new();
    nested(&mut fb, 1, &joints);
    let mut state_on = Vec::new();
    key(&mut state_on, 1, 0);
    varint(&mut state_on, 1);
    let mut rapid = Vec::new();
    key(&mut rapid, 1, 0);
    varint(&mut rapid, 2);
    let mut force = Vec::new();
    if force_field == 2 {
        key(&mut force, 1, 0);
        varint(&mut force, 1);
    }
    for v in [1.5, -2.5, 0.25] {
        double(&mut force, force_field, v);
    }
    let mut out = Vec::new();
    nested(&mut out, 1, &h);
    nested(&mut out, 2, &fb);
    nested(&mut out, 4, &state_on);
    nested(&mut out, 8, &rapid);
    nested(&mut out, 9, &force);
    nested(&mut out, 13, b"\x0a\x03abc");
    out
}

#[test]
fn an_rw7_datagram_with_fc_active_decodes_as_robotware_7() {
    let bytes = rw7_datagram(2);
    let m = codec::decode_robot(&bytes).unwrap();
    assert_eq!(m.header.unwrap().seqno, Some(5));
    assert_eq!(m.feed_back.unwrap().joints.unwrap().joints, vec![10.0, 20.0, 30.0]);
    assert_eq!(
        m.motor_state.unwrap().state(),
        egm_motor_state::MotorStateType::MotorsOn
    );
    let v = RobotView::decode(&bytes).unwrap();
    assert_eq!(v.seq(), 5);
    assert_eq!(v.joints.unwrap().as_slice(), &[10.0, 20.0, 30.0]);
    assert!(v.rw7_extras, "field 13 (RAPIDfromRobot) is seen");
    assert_eq!(version::decide(VersionSetting::Auto, &v), Ok(RobotWare::Rw7));
    let f = version::force(RobotWare::Rw7, &v.force).unwrap().unwrap();
    assert_eq!(f.as_slice(), &[1.5, -2.5, 0.25]);
    assert_eq!(v.force.unwrap().fc_active, Some(true));
    // Read as RobotWare 6 it is refused, never misread.
    assert!(version::force(RobotWare::Rw6, &v.force).is_err());
    let e = version::decide(VersionSetting::Rw6, &v).unwrap_err();
    assert!(e.contains("only RobotWare 7 sends") && e.contains("\"7\""), "{e}");
}

#[test]
fn a_robotware_6_datagram_with_force_at_field_1_decodes_as_robotware_6() {
    // RobotWare 6 (sensor interface V1.1) puts force at field 1, where RobotWare 7 has the bool
    // fcActive: the same bytes must not be read as RobotWare 7.
    let mut bytes = rw7_datagram(1);
    // Drop the RAPIDfromRobot field (13), which RobotWare 6 does not have.
    bytes.truncate(bytes.len() - 7);
    let v = RobotView::decode(&bytes).unwrap();
    assert!(!v.rw7_extras);
    assert_eq!(version::decide(VersionSetting::Auto, &v), Ok(RobotWare::Rw6));
    assert_eq!(version::decide(VersionSetting::Rw6, &v), Ok(RobotWare::Rw6));
    let e = version::decide(VersionSetting::Rw7, &v).unwrap_err();
    assert!(e.contains("RobotWare 6 layout") && e.contains("\"6\""), "{e}");
    let f = version::force(RobotWare::Rw6, &v.force).unwrap().unwrap();
    assert_eq!(f.as_slice(), &[1.5, -2.5, 0.25]);
    assert!(version::force(RobotWare::Rw7, &v.force).is_err());
    // The same force, packed (proto3-style encoders), reads the same.
    let mut packed = Vec::new();
    key(&mut packed, 1, 2);
    varint(&mut packed, 24);
    for x in [1.5f64, -2.5, 0.25] {
        packed.extend_from_slice(&x.to_le_bytes());
    }
    let mut with_packed = bytes[..bytes.len() - (2 + 27)].to_vec();
    nested(&mut with_packed, 9, &packed);
    let p = RobotView::decode(&with_packed).unwrap();
    assert_eq!(
        version::force(RobotWare::Rw6, &p.force).unwrap().unwrap().as_slice(),
        f.as_slice()
    );
}

#[test]
fn a_message_with_no_version_field_is_ambiguous_and_contradicting_ones_are_refused() {
    let mut robot = full_robot();
    robot.measured_force = None;
    robot.move_index = None;
    if let Some(fb) = robot.feed_back.as_mut() {
        fb.time_stamp = None;
    }
    let v = RobotView::decode(&codec::encode(&robot)).unwrap();
    let e = version::decide(VersionSetting::Auto, &v).unwrap_err();
    assert!(
        e.contains("no field that tells RobotWare 6 from 7") && e.contains("robotware"),
        "{e}"
    );
    assert_eq!(version::decide(VersionSetting::Rw6, &v), Ok(RobotWare::Rw6));
    assert_eq!(version::decide(VersionSetting::Rw7, &v), Ok(RobotWare::Rw7));
    robot.measured_force = Some(codec::encode(&EgmMeasuredForceRw6 { force: vec![1.0; 6] }));
    robot.move_index = Some(1);
    let v = RobotView::decode(&codec::encode(&robot)).unwrap();
    let e = version::decide(VersionSetting::Auto, &v).unwrap_err();
    assert!(e.contains("of RobotWare 6") && e.contains("of RobotWare 7"), "{e}");
}

fn assert_view_equals_prost(v: &RobotView, m: &EgmRobot) {
    let h = m.header.unwrap_or_default();
    assert_eq!(v.seqno, h.seqno);
    assert_eq!(v.tm, h.tm);
    let fb = m.feed_back.clone().unwrap_or_default();
    assert_eq!(v.has_feedback, m.feed_back.is_some());
    assert_eq!(v.joints.map(|a| a.as_slice().to_vec()), fb.joints.map(|j| j.joints));
    assert_eq!(v.pos, fb.cartesian.and_then(|c| c.pos).map(|p| [p.x, p.y, p.z]));
    assert_eq!(
        v.orient,
        fb.cartesian.and_then(|c| c.orient).map(|q| [q.u0, q.u1, q.u2, q.u3])
    );
    assert_eq!(v.clock, fb.time.map(|c| (c.sec, c.usec)));
    assert_eq!(v.timestamp, fb.time_stamp.map(|c| (c.sec, c.nsec)));
    let planned = m.planned.clone().unwrap_or_default();
    assert_eq!(
        v.planned_joints.map(|a| a.as_slice().to_vec()),
        planned.joints.map(|j| j.joints)
    );
    assert_eq!(
        v.planned_pos,
        planned.cartesian.and_then(|c| c.pos).map(|p| [p.x, p.y, p.z])
    );
    assert_eq!(v.motor_state, m.motor_state.map(|s| s.state));
    assert_eq!(v.mci_state, m.mci_state.map(|s| s.state));
    assert_eq!(v.rapid_state, m.rapid_exec_state.map(|s| s.state));
    assert_eq!(v.utilization.map(f64::to_bits), m.utilization_rate.map(f64::to_bits));
    assert_eq!(v.move_index, m.move_index);
    assert_eq!(v.force.is_some(), m.measured_force.is_some());
}

#[test]
fn the_cycle_decoder_reads_what_prost_reads() {
    let full = full_robot();
    let bytes = codec::encode(&full);
    assert_view_equals_prost(&RobotView::decode(&bytes).unwrap(), &full);
    let v = RobotView::decode(&bytes).unwrap();
    assert_eq!(
        version::force(RobotWare::Rw7, &v.force).unwrap().unwrap().as_slice(),
        &[1.0, 2.0, 3.0, 0.1, 0.2, 0.3]
    );
    // Sub-messages sent twice merge (repeated fields append), as protobuf says.
    let mut twice = bytes.clone();
    twice.extend_from_slice(&codec::encode(&EgmRobot {
        feed_back: full.feed_back.clone(),
        ..Default::default()
    }));
    assert_view_equals_prost(
        &RobotView::decode(&twice).unwrap(),
        &codec::decode_robot(&twice).unwrap(),
    );
}

#[test]
fn empty_oversized_headerless_and_wrong_type_datagrams_are_rejected() {
    assert_eq!(codec::decode_robot(&[]), Err(DecodeError::Empty));
    let big = vec![0u8; MAX_DATAGRAM + 1];
    assert!(matches!(codec::decode_robot(&big), Err(DecodeError::Oversized { len, .. }) if len == MAX_DATAGRAM + 1));
    let mut no_header = full_robot();
    no_header.header = None;
    assert!(matches!(
        codec::decode_robot(&codec::encode(&no_header)),
        Err(DecodeError::Invalid { .. })
    ));
    let mut no_seqno = full_robot();
    no_seqno.header.as_mut().unwrap().seqno = None;
    assert!(matches!(
        codec::decode_robot(&codec::encode(&no_seqno)),
        Err(DecodeError::Invalid { .. })
    ));
    // A sensor message sent to the sensor port (or the other way round) is refused by type.
    assert!(codec::decode_robot(&codec::encode(&full_sensor())).is_err());
    assert!(codec::decode_sensor(&codec::encode(&full_robot())).is_err());
    let bad_time = SensorSample {
        seqno: 1,
        time_s: f64::INFINITY,
        values: vec![],
    };
    assert!(codec::decode_sample(&codec::encode(&bad_time)).is_err());
}

#[test]
fn a_truncated_datagram_is_rejected_unless_cut_at_a_field_boundary() {
    let bytes = codec::encode(&full_robot());
    let mut rejected = 0;
    for cut in 0..bytes.len() {
        match codec::decode_robot(&bytes[..cut]) {
            // Protobuf has no framing: a cut between top-level fields is a shorter valid
            // message, and then it must be exactly that prefix.
            Ok(m) => assert_eq!(codec::encode(&m), bytes[..cut].to_vec(), "cut at {cut}"),
            Err(_) => rejected += 1,
        }
    }
    assert!(
        rejected > bytes.len() * 9 / 10,
        "{rejected} of {} cuts rejected",
        bytes.len()
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..6000)) {
        let r = codec::decode_robot(&bytes);
        let v = RobotView::decode(&bytes);
        if bytes.is_empty() || bytes.len() > MAX_DATAGRAM {
            prop_assert!(r.is_err() && v.is_err());
        }
        let _ = codec::decode_sensor(&bytes);
        let _ = codec::decode_sample(&bytes);
    }

    #[test]
    fn mutated_datagrams_never_panic(flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 1..8)) {
        let mut bytes = codec::encode(&full_robot());
        for (at, x) in flips {
            let n = bytes.len();
            bytes[at % n] ^= x;
        }
        if let Ok(m) = codec::decode_robot(&bytes) {
            prop_assert!(m.header.and_then(|h| h.seqno).is_some());
            // Where both accept a damaged datagram, they read the same values.
            if let Ok(v) = RobotView::decode(&bytes) {
                assert_view_equals_prost(&v, &m);
            }
        }
    }
}
