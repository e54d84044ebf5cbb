//! The adapter's cycle, unpaced: a controller on another thread sends the next message as soon
//! as it has the reply to the last, over UDP loopback, for one trial of 10⁶ messages; the
//! adapter's receive-to-send time (a datagram read → the reply sent) per message, p50 / p99 /
//! p99.9, from the trial's own link statistics.
//!
//! `cargo bench -p ilc-egm --bench cycle` (`ILC_BENCH_MESSAGES=N` for another count).

use ilc_core::{Channel, InjectionPoint, Plant, Signals, TrialCommand};
use ilc_egm::proto::egm::*;
use ilc_egm::units::AxisKind;
use ilc_egm::{AxisLimits, EgmConfig, EgmPlant, Limits, VersionSetting, codec};
use prost::Message;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

const START: [f64; 3] = [0.5, -0.2, 0.3];

fn robot(seqno: u32, pos_mm: [f64; 3]) -> EgmRobot {
    EgmRobot {
        header: Some(EgmHeader {
            seqno: Some(seqno),
            tm: Some(seqno.wrapping_mul(4)),
            mtype: Some(egm_header::MessageType::MsgtypeData as i32),
        }),
        feed_back: Some(EgmFeedBack {
            joints: Some(EgmJoints {
                joints: pos_mm.iter().map(|v| (v / 1000.0).to_degrees()).collect(),
            }),
            cartesian: Some(EgmPose {
                pos: Some(EgmCartesian {
                    x: pos_mm[0],
                    y: pos_mm[1],
                    z: pos_mm[2],
                }),
                ..Default::default()
            }),
            time: Some(EgmClock {
                sec: u64::from(seqno) / 250,
                usec: u64::from(seqno % 250) * 4000,
            }),
            time_stamp: Some(EgmTimestamp { sec: 0, nsec: 0 }),
            ..Default::default()
        }),
        motor_state: Some(EgmMotorState { state: 1 }),
        rapid_exec_state: Some(EgmRapidCtrlExecState { state: 2 }),
        ..Default::default()
    }
}

fn main() {
    let n: usize = std::env::var("ILC_BENCH_MESSAGES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let mut cfg = EgmConfig::new(
        ["j1", "j2", "j3"]
            .iter()
            .map(|j| (j.to_string(), AxisKind::Rotary))
            .collect(),
        ["px".into(), "py".into(), "pz".into()],
        ["x".into(), "y".into(), "z".into()],
    );
    cfg.bind = "127.0.0.1:0".into();
    cfg.robotware = VersionSetting::Rw7;
    cfg.tool_limits = Some(Limits {
        axes: vec![
            AxisLimits {
                min: -1.0,
                max: 1.0,
                speed: 1.0,
                accel: 100.0,
            };
            3
        ],
        start_tolerance: 1e-3,
        max_tracking_error: 0.05,
    });
    let mut plant = EgmPlant::new(cfg).unwrap();
    let to = plant.local_addr().unwrap();
    // A slow circle of 1 mm: the command changes every cycle.
    let ch = |name: &str, c: f64, f: fn(f64) -> f64| {
        Channel::new(name, "m", (0..n).map(|i| c + 1e-3 * f(i as f64 * 1e-4)).collect())
    };
    let reference = Signals::new(
        0.004,
        vec![
            ch("x", START[0], |t| t.cos() - 1.0),
            ch("y", START[1], f64::sin),
            ch("z", START[2], |_| 0.0),
        ],
    )
    .unwrap();
    let cmd = TrialCommand {
        iteration: 0,
        input: reference.select(&["x", "y"]).unwrap().zeros_like(),
        reference,
        injection: InjectionPoint::ToolReference,
    };
    let controller = std::thread::spawn(move || {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        let mut pos = START.map(|v| v * 1000.0);
        let mut buf = [0u8; 4096];
        let mut bytes = Vec::with_capacity(512);
        let t0 = Instant::now();
        for i in 0..n as u32 {
            bytes.clear();
            robot(i, pos).encode(&mut bytes).unwrap();
            sock.send_to(&bytes, to).unwrap();
            if i + 1 == n as u32 {
                break;
            }
            let Ok((len, _)) = sock.recv_from(&mut buf) else {
                panic!("no reply to message {i}");
            };
            let reply = codec::decode_sensor(&buf[..len]).unwrap();
            if let Some(p) = reply.planned.and_then(|p| p.cartesian).and_then(|c| c.pos) {
                pos = [p.x, p.y, p.z];
            }
        }
        t0.elapsed()
    });
    let data = plant.run_trial(&cmd).unwrap();
    let wall = controller.join().unwrap();
    let d = &data.diagnostics;
    let us = |k: &str| d[k] * 1e3;
    println!(
        "egm cycle, unpaced over UDP loopback, {n} messages in {:.2} s ({:.0} messages/s)",
        wall.as_secs_f64(),
        n as f64 / wall.as_secs_f64()
    );
    println!(
        "adapter receive-to-send: p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us; round trip (period) p50 {:.1} us, p99 {:.1} us",
        us("egm_reply_p50_ms"),
        us("egm_reply_p99_ms"),
        us("egm_reply_p999_ms"),
        us("egm_period_p50_ms"),
        us("egm_period_p99_ms"),
    );
    println!(
        "lost {}, late {}, unanswered {}, resynced {}",
        d["egm_lost"], d["egm_late_or_duplicate"], d["egm_unanswered"], d["egm_resynced"]
    );
}
