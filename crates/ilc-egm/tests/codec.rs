//! Datagram encode/decode: round trips of every message, an RW7 datagram with `fcActive`, and
//! garbage, truncated and oversized datagrams rejected without panic (bounded fuzzing).

use ilc_egm::codec::{self, DecodeError, MAX_DATAGRAM};
use ilc_egm::proto::egm::*;
use ilc_egm::proto::sensor::SensorSample;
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
        measured_force: Some(EgmMeasuredForce {
            fc_active: Some(true),
            force: vec![1.0, 2.0, 3.0, 0.1, 0.2, 0.3],
        }),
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
fn an_rw7_datagram_with_fc_active_decodes() {
    let m = codec::decode_robot(&rw7_datagram(2)).unwrap();
    assert_eq!(m.header.unwrap().seqno, Some(5));
    assert_eq!(m.feed_back.unwrap().joints.unwrap().joints, vec![10.0, 20.0, 30.0]);
    let f = m.measured_force.unwrap();
    assert_eq!(f.fc_active, Some(true));
    assert_eq!(f.force, vec![1.5, -2.5, 0.25]);
    assert_eq!(
        m.motor_state.unwrap().state(),
        egm_motor_state::MotorStateType::MotorsOn
    );
}

#[test]
fn the_pre_rw7_force_layout_is_rejected_not_misread() {
    // Old schemas put force at field 1, where RW7 has the bool fcActive: a wire-type clash.
    match codec::decode_robot(&rw7_datagram(1)) {
        Err(DecodeError::Malformed { message, .. }) => assert_eq!(message, "EgmRobot"),
        other => panic!("expected a malformed-datagram error, got {other:?}"),
    }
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
        if bytes.is_empty() || bytes.len() > MAX_DATAGRAM {
            prop_assert!(r.is_err());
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
        }
    }
}
