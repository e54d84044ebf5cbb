//! A simulated EGM controller: [`ControllerModel`] behind real UDP, paced like a controller
//! (it sends first, one message per cycle), with fault injection.

use crate::codec;
use crate::controller::{ControllerModel, Feedback, Reference};
use crate::proto::egm::{
    EgmCartesian, EgmClock, EgmFeedBack, EgmHeader, EgmJoints, EgmMciState, EgmMeasuredForce, EgmMeasuredForceRw6,
    EgmMotorState, EgmPlanned, EgmPose, EgmQuaternion, EgmRapidCtrlExecState, EgmRobot, EgmSensor, EgmTimestamp,
    egm_header::MessageType, egm_mci_state::MciStateType, egm_motor_state::MotorStateType,
    egm_rapid_ctrl_exec_state::RapidCtrlExecStateType,
};
use crate::proto::sensor::SensorSample;
use crate::units::MM_PER_M;
use crate::version::RobotWare;
use ilc_core::{InjectionPoint, PlantError, StreamingPlant, TrialData};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The controller drops the link for a while mid-session (a cable pulled, a controller fault).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disconnect {
    /// The session it happens in: the n-th (0-based) that the adapter answers (sessions that
    /// nobody answered, the adapter still busy, do not count).
    pub session: usize,
    /// Cycle of that session from which nothing is sent.
    pub cycle: usize,
    /// How long the link stays down before sessions resume, s.
    pub seconds: f64,
}

/// What goes wrong on the simulated link. Probabilities are per message, drawn from the
/// server's seed (the same seed gives the same faults).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// Probability that a message is lost, in each direction.
    pub loss: f64,
    /// Extra latency of every controller message, ms (more than a cycle reorders them).
    pub delay_ms: f64,
    /// Probability that a controller message is sent twice.
    pub duplicate: f64,
    /// Probability that a controller message is swapped with the next.
    pub reorder: f64,
    /// Probability that a garbage datagram is sent next to a message.
    pub malformed: f64,
    /// A mid-session disconnect.
    pub disconnect: Option<Disconnect>,
    /// Probability that a message is sent in the other RobotWare version's message set.
    pub other_version: f64,
    /// Probability that a cycle finds the sensor's reply not yet there though it was sent (the
    /// PC descheduled past the deadline): the cycle holds the last reference, and the reply,
    /// still queued, is read a cycle late — a reply behind from then on, as a socket read in
    /// order is.
    pub late_reply: f64,
}

impl Faults {
    fn validate(&self) -> Result<(), String> {
        for (name, p) in [
            ("loss", self.loss),
            ("duplicate", self.duplicate),
            ("reorder", self.reorder),
            ("malformed", self.malformed),
            ("other_version", self.other_version),
            ("late_reply", self.late_reply),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("faults.{name} must be a probability in [0, 1], is {p}"));
            }
        }
        if !(self.delay_ms.is_finite() && self.delay_ms >= 0.0) {
            return Err(format!("faults.delay_ms must be ≥ 0, is {}", self.delay_ms));
        }
        Ok(())
    }
}

/// How the simulated controller runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServerConfig {
    /// Address the controller sends from. Loopback unless `allow_remote`.
    pub bind: SocketAddr,
    /// Binding a non-loopback address must be asked for explicitly.
    pub allow_remote: bool,
    /// The adapter's EGM address (the controller's UCdevice).
    pub sensor: SocketAddr,
    /// Where the external sensor samples go, if anywhere.
    pub sensor_stream: Option<SocketAddr>,
    /// EGMRunJoint (motor reference) or EGMRunPose (tool reference).
    pub injection: InjectionPoint,
    /// Where the robot rests before each session, played units (SI).
    pub start: Vec<f64>,
    /// Cycles per session (RAPID's condition time).
    pub cycles: usize,
    /// Cycle time, s.
    pub cycle_s: f64,
    /// A session ends after this long without a reply, s.
    pub comm_timeout_s: f64,
    /// Pause between sessions (the RAPID loop moving on), s.
    pub between_sessions_s: f64,
    /// Stop after this many sessions.
    pub max_sessions: Option<usize>,
    /// Faults to inject.
    pub faults: Faults,
    /// Seed of the faults.
    pub seed: u64,
    /// The message set sent: RobotWare 6 (force at field 1, utilisation rate) or 7 (PTP time
    /// stamp, move index, `{fcActive, force}`).
    #[serde(default = "default_robotware")]
    pub robotware: RobotWare,
    /// Send a measured force (zeros: the simulated robots have no force sensor); without it a
    /// RobotWare 6 message has no field that tells its version.
    #[serde(default = "default_true")]
    pub measured_force: bool,
    /// Send joints in radians and positions in metres, as RobotWare older than 6.07.01 did.
    #[serde(default)]
    pub legacy_units: bool,
    /// `SCHED_FIFO` priority of the controller's thread (1–99, [`crate::realtime`]; 0: normal):
    /// a real controller's cycle is never descheduled, a simulated one should not be either.
    #[serde(default = "crate::plant::default_realtime_priority")]
    pub realtime_priority: u8,
}

fn default_robotware() -> RobotWare {
    RobotWare::Rw7
}

fn default_true() -> bool {
    true
}

impl ServerConfig {
    /// A loopback controller sending to `sensor`, `cycles` cycles per session at 4 ms, starting
    /// each session at rest at `start`, no faults.
    pub fn new(sensor: SocketAddr, injection: InjectionPoint, start: Vec<f64>, cycles: usize) -> Self {
        Self {
            bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            allow_remote: false,
            sensor,
            sensor_stream: None,
            injection,
            start,
            cycles,
            cycle_s: 0.004,
            comm_timeout_s: 0.2,
            between_sessions_s: 0.3,
            max_sessions: None,
            faults: Faults::default(),
            seed: 0,
            robotware: RobotWare::Rw7,
            measured_force: true,
            legacy_units: false,
            realtime_priority: crate::plant::default_realtime_priority(),
        }
    }

    fn validate(&self) -> Result<(), String> {
        if !self.bind.ip().is_loopback() && !self.allow_remote {
            return Err(format!(
                "refusing to bind {} : the simulated controller binds loopback unless remote binding is allowed explicitly",
                self.bind
            ));
        }
        for (name, v) in [
            ("cycle_s", self.cycle_s),
            ("comm_timeout_s", self.comm_timeout_s),
            ("between_sessions_s", self.between_sessions_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive, is {v}"));
            }
        }
        if self.cycles < 2 {
            return Err(format!("cycles must be at least 2, is {}", self.cycles));
        }
        self.faults.validate()
    }
}

/// What one session did to the simulated robot.
#[derive(Debug, Clone)]
pub struct TrialTruth {
    /// Session number (0-based; also the plant's trial iteration, so its noise).
    pub session: usize,
    /// Whether all its cycles ran.
    pub completed: bool,
    /// The controller clock of its first message, s (the adapter logs the same value as
    /// `egm_time[0]`, which matches a trial to its session).
    pub start_time_s: f64,
    /// Cycles that found no reply from the sensor (lost, late or never sent).
    pub missed_replies: usize,
    /// Measurements and truth of the cycles played.
    pub data: TrialData,
    /// The reference position each cycle played, per axis, SI: the session's start until a
    /// reply arrives, then the last reply read.
    pub applied: Vec<Vec<f64>>,
}

/// A running simulated controller (a thread).
pub struct ServerHandle {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(), PlantError>>>,
    truth: Arc<Mutex<Vec<TrialTruth>>>,
    addr: SocketAddr,
}

impl ServerHandle {
    /// The controller's address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The sessions so far, with the robot's truth.
    pub fn truth(&self) -> Vec<TrialTruth> {
        self.truth.lock().map(|t| t.clone()).unwrap_or_default()
    }

    /// Stops the controller after its current cycle and returns how it ended.
    pub fn stop(mut self) -> Result<Vec<TrialTruth>, PlantError> {
        self.stop.store(true, Ordering::SeqCst);
        let result = match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(PlantError::Failed("the simulated controller thread panicked".into())),
            None => Ok(()),
        };
        result.map(|()| self.truth())
    }
}

impl Drop for ServerHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The simulated controller (module docs).
pub struct SimController<P> {
    model: ControllerModel<P>,
    cfg: ServerConfig,
    socket: UdpSocket,
    rng: Xoshiro256PlusPlus,
    epoch: Instant,
    seqno_out: u32,
    /// Messages held back by delay or reordering: (when to send, bytes).
    outbox: Vec<(Instant, Vec<u8>)>,
    sent_sample: u32,
    /// The reference in use, as the sensor sent it (reported back as `planned`).
    applied: Option<Vec<f64>>,
    /// Sessions the sensor answered so far.
    answered: usize,
}

enum SessionEnd {
    Completed,
    Silent,
    Disconnected(f64),
    Fault,
}

/// How one session went, as the controller saw it.
struct SessionRun {
    end: SessionEnd,
    /// The controller's time stamp of the session's first message, s.
    start_time_s: f64,
    /// Cycles that got no reply.
    missed_replies: usize,
    /// What was played and measured.
    data: TrialData,
    /// The reference position of each cycle, SI.
    applied: Vec<Vec<f64>>,
}

impl<P: StreamingPlant + Send + 'static> SimController<P> {
    /// A controller around `model`, bound as `cfg` says.
    pub fn new(model: ControllerModel<P>, cfg: ServerConfig) -> Result<Self, PlantError> {
        cfg.validate()
            .map_err(|r| PlantError::Failed(format!("simulated controller: {r}")))?;
        let socket = UdpSocket::bind(cfg.bind)
            .map_err(|e| PlantError::Failed(format!("simulated controller: cannot bind {}: {e}", cfg.bind)))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| PlantError::Failed(format!("simulated controller: {e}")))?;
        Ok(Self {
            model,
            rng: Xoshiro256PlusPlus::seed_from_u64(cfg.seed),
            cfg,
            socket,
            epoch: Instant::now(),
            seqno_out: 0,
            outbox: Vec::new(),
            sent_sample: 0,
            applied: None,
            answered: 0,
        })
    }

    /// The pause between sessions, s (the RAPID loop's; the adapter's learning update must fit
    /// in it or the next session is missed).
    pub fn with_between_sessions(mut self, seconds: f64) -> Self {
        if seconds.is_finite() && seconds > 0.0 {
            self.cfg.between_sessions_s = seconds;
        }
        self
    }

    /// Sends `robotware`'s message set.
    pub fn with_robotware(mut self, robotware: RobotWare) -> Self {
        self.cfg.robotware = robotware;
        self
    }

    /// Runs the controller on its own thread.
    pub fn spawn(self) -> Result<ServerHandle, PlantError> {
        let addr = self
            .socket
            .local_addr()
            .map_err(|e| PlantError::Failed(format!("simulated controller: {e}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let truth = Arc::new(Mutex::new(Vec::new()));
        let (s, t) = (stop.clone(), truth.clone());
        let thread = std::thread::Builder::new()
            .name("egm-controller".into())
            .spawn(move || self.serve(&s, &t))
            .map_err(|e| PlantError::Failed(format!("simulated controller thread: {e}")))?;
        Ok(ServerHandle {
            stop,
            thread: Some(thread),
            truth,
            addr,
        })
    }

    /// Runs sessions until `stop` is set or `max_sessions` have run, logging each into `truth`.
    pub fn serve(mut self, stop: &AtomicBool, truth: &Mutex<Vec<TrialTruth>>) -> Result<(), PlantError> {
        let _realtime = crate::realtime::Realtime::enter(self.cfg.realtime_priority);
        let mut session = 0;
        while !stop.load(Ordering::SeqCst) && self.cfg.max_sessions.is_none_or(|m| session < m) {
            sleep_checked(crate::timing::secs(self.cfg.between_sessions_s), stop);
            if stop.load(Ordering::SeqCst) {
                break;
            }
            let SessionRun {
                end,
                start_time_s,
                missed_replies,
                data,
                applied,
            } = self.session(session, stop)?;
            if let Ok(mut t) = truth.lock() {
                t.push(TrialTruth {
                    session,
                    completed: matches!(end, SessionEnd::Completed),
                    start_time_s,
                    missed_replies,
                    data,
                    applied,
                });
            }
            if let SessionEnd::Disconnected(seconds) = end {
                sleep_checked(crate::timing::secs(seconds), stop);
            }
            session += 1;
        }
        Ok(())
    }

    fn session(&mut self, session: usize, stop: &AtomicBool) -> Result<SessionRun, PlantError> {
        let cfg = self.cfg.clone();
        let cycle = crate::timing::secs(cfg.cycle_s);
        let scale = self.model.wire_scale(cfg.injection);
        let mut this_answered = None;
        let mut fb = self.model.begin(session, cfg.injection, &cfg.start, cfg.cycles)?;
        self.applied = None;
        let mut next = Instant::now();
        let mut last_reply = next;
        let mut end = SessionEnd::Completed;
        let mut start_time = f64::NAN;
        let mut missed = 0;
        let mut used = cfg.start.clone();
        let mut applied = Vec::with_capacity(cfg.cycles);
        for i in 0..cfg.cycles {
            if stop.load(Ordering::SeqCst) {
                end = SessionEnd::Silent;
                break;
            }
            if i > 0 {
                self.wait_until(next);
                // Drawn only when asked for, so the other faults' draws stay as they were.
                let late = cfg.faults.late_reply > 0.0 && self.rng.random::<f64>() < cfg.faults.late_reply;
                let reply = if late {
                    None
                } else {
                    self.take_reply(cfg.injection, &scale).map(|(r, wire)| {
                        self.applied = Some(wire);
                        r
                    })
                };
                if let Some(r) = &reply {
                    used.clone_from(&r.position);
                }
                if reply.is_some() {
                    last_reply = Instant::now();
                    if this_answered.is_none() {
                        this_answered = Some(self.answered);
                        self.answered += 1;
                    }
                } else {
                    missed += 1;
                }
                if reply.is_none() && last_reply.elapsed().as_secs_f64() > cfg.comm_timeout_s {
                    end = SessionEnd::Silent;
                    break;
                }
                match self.model.advance(reply) {
                    Ok(Some(f)) => fb = f,
                    Ok(None) => break,
                    Err(_) => {
                        // The robot stopped (a refused motion): say so and end the session.
                        let _ = self.send_robot(i, &fb, true);
                        end = SessionEnd::Fault;
                        break;
                    }
                }
            }
            if let Some(d) = cfg.faults.disconnect
                && this_answered == Some(d.session)
                && i >= d.cycle
            {
                end = SessionEnd::Disconnected(d.seconds);
                break;
            }
            applied.push(used.clone());
            let t = self.send_robot(i, &fb, false);
            if i == 0 {
                start_time = t;
            }
            self.send_sample(&fb, t);
            // After a hiccup (the thread descheduled), slip the pace rather than burst: the
            // sensor always gets at least half a cycle to answer.
            next = (next + cycle).max(Instant::now() + cycle / 2);
        }
        self.outbox.clear();
        let data = self.model.finish()?;
        Ok(SessionRun {
            end,
            start_time_s: start_time,
            missed_replies: missed,
            data,
            applied,
        })
    }

    /// Sleeps until `t`, sending held-back messages when they fall due. The last fraction of a
    /// millisecond is spun, so the cycle keeps its pace to tens of microseconds.
    fn wait_until(&mut self, t: Instant) {
        loop {
            self.flush_outbox();
            let now = Instant::now();
            if now >= t {
                return;
            }
            let left = t - now;
            if left > Duration::from_micros(300) {
                std::thread::sleep((left - Duration::from_micros(250)).min(Duration::from_micros(500)));
            } else {
                std::hint::spin_loop();
            }
        }
    }

    fn flush_outbox(&mut self) {
        // Called while waiting out every cycle: nothing to allocate or scan when nothing is held.
        if self.outbox.is_empty() {
            return;
        }
        let now = Instant::now();
        let (socket, to) = (&self.socket, self.cfg.sensor);
        self.outbox.retain(|(t, bytes)| {
            if *t <= now {
                let _ = socket.send_to(bytes, to);
            }
            *t > now
        });
    }

    /// The oldest queued valid reply, as a reference in SI units; a lost one (fault) or a
    /// malformed one is skipped. One per cycle: extra replies stay queued, as lag.
    fn take_reply(&mut self, injection: InjectionPoint, scale: &[f64]) -> Option<(Reference, Vec<f64>)> {
        let mut buf = [0u8; codec::MAX_DATAGRAM + 1];
        loop {
            let (len, _) = self.socket.recv_from(&mut buf).ok()?;
            let lost = self.rng.random::<f64>() < self.cfg.faults.loss;
            let Ok(msg) = codec::decode_sensor(&buf[..len.min(buf.len())]) else {
                continue;
            };
            if lost {
                return None;
            }
            if let Some(r) = reference_of(&msg, injection, scale) {
                return Some(r);
            }
        }
    }

    /// Sends (or, by the faults, loses, delays, duplicates…) the message of cycle `i`; returns
    /// its controller clock, s.
    fn send_robot(&mut self, i: usize, fb: &Feedback, fault: bool) -> f64 {
        let f = &self.cfg.faults;
        let (loss, dup, reorder, garbage, delay) = (f.loss, f.duplicate, f.reorder, f.malformed, f.delay_ms);
        let since = self.epoch.elapsed();
        let time = clock(since).0;
        let mut wire = Wire {
            robotware: self.cfg.robotware,
            measured_force: self.cfg.measured_force,
            legacy_units: self.cfg.legacy_units,
        };
        if self.cfg.faults.other_version > 0.0 && self.rng.random::<f64>() < self.cfg.faults.other_version {
            wire.robotware = match wire.robotware {
                RobotWare::Rw6 => RobotWare::Rw7,
                RobotWare::Rw7 => RobotWare::Rw6,
            };
            wire.measured_force = true;
        }
        let msg = robot_message(
            i as u32,
            since,
            fb,
            &self.model,
            fault,
            self.cfg.injection,
            self.applied.as_deref(),
            wire,
        );
        let bytes = codec::encode(&msg);
        self.seqno_out = self.seqno_out.wrapping_add(1);
        if self.rng.random::<f64>() < garbage {
            let len = self.rng.random_range(1..64);
            let junk: Vec<u8> = (0..len).map(|_| self.rng.random()).collect();
            let _ = self.socket.send_to(&junk, self.cfg.sensor);
        }
        if self.rng.random::<f64>() < loss {
            return time;
        }
        let mut at = Instant::now() + crate::timing::secs(delay * 1e-3);
        if self.rng.random::<f64>() < reorder {
            // Overtaken by the next message.
            at += crate::timing::secs(self.cfg.cycle_s * 1.5);
        }
        let copies = if self.rng.random::<f64>() < dup { 2 } else { 1 };
        for _ in 0..copies {
            self.outbox.push((at, bytes.clone()));
        }
        self.flush_outbox();
        time
    }

    fn send_sample(&mut self, fb: &Feedback, time_s: f64) {
        let Some(to) = self.cfg.sensor_stream else { return };
        self.sent_sample = self.sent_sample.wrapping_add(1);
        let sample = SensorSample {
            seqno: self.sent_sample,
            time_s,
            values: fb.sensors.clone(),
        };
        let _ = self.socket.send_to(&codec::encode(&sample), to);
    }
}

/// Seconds and the EGM clock of a time since the controller's epoch (whole microseconds, so
/// the sensor stream and the feedback carry the very same instant).
fn clock(t: Duration) -> (f64, EgmClock) {
    let usec = t.as_micros() as u64;
    let c = EgmClock {
        sec: usec / 1_000_000,
        usec: usec % 1_000_000,
    };
    (c.sec as f64 + c.usec as f64 * 1e-6, c)
}

/// How a message is laid out on the wire.
#[derive(Clone, Copy)]
struct Wire {
    robotware: RobotWare,
    measured_force: bool,
    legacy_units: bool,
}

#[allow(clippy::too_many_arguments)]
fn robot_message<P: StreamingPlant>(
    seqno: u32,
    since_epoch: Duration,
    fb: &Feedback,
    model: &ControllerModel<P>,
    fault: bool,
    injection: InjectionPoint,
    applied: Option<&[f64]>,
    wire: Wire,
) -> EgmRobot {
    let planned = applied.map(|p| match injection {
        InjectionPoint::MotorReference => EgmPlanned {
            joints: Some(EgmJoints { joints: p.to_vec() }),
            ..Default::default()
        },
        InjectionPoint::ToolReference => EgmPlanned {
            cartesian: Some(EgmPose {
                pos: Some(EgmCartesian {
                    x: p[0],
                    y: p[1],
                    z: p[2],
                }),
                ..Default::default()
            }),
            ..Default::default()
        },
    });
    let joints: Vec<f64> = fb
        .joints
        .iter()
        .zip(&model.map().joints)
        .map(|(v, (_, k))| if wire.legacy_units { *v } else { v * k.wire_per_si() })
        .collect();
    let mm = if wire.legacy_units { 1.0 } else { MM_PER_M };
    let (_, time) = clock(since_epoch);
    let rw7 = wire.robotware == RobotWare::Rw7;
    let force = [0.0; 6].to_vec();
    let measured_force = wire.measured_force.then(|| match wire.robotware {
        RobotWare::Rw6 => codec::encode(&EgmMeasuredForceRw6 { force }),
        RobotWare::Rw7 => codec::encode(&EgmMeasuredForce {
            fc_active: Some(false),
            force,
        }),
    });
    EgmRobot {
        header: Some(EgmHeader {
            seqno: Some(seqno),
            tm: Some(since_epoch.as_millis() as u32),
            mtype: Some(MessageType::MsgtypeData as i32),
        }),
        feed_back: Some(EgmFeedBack {
            joints: Some(EgmJoints { joints }),
            cartesian: Some(EgmPose {
                pos: Some(EgmCartesian {
                    x: fb.pose[0] * mm,
                    y: fb.pose[1] * mm,
                    z: fb.pose[2] * mm,
                }),
                orient: Some(EgmQuaternion {
                    u0: 1.0,
                    u1: 0.0,
                    u2: 0.0,
                    u3: 0.0,
                }),
                euler: None,
            }),
            external_joints: None,
            time: Some(time),
            time_stamp: rw7.then(|| EgmTimestamp {
                sec: time.sec,
                nsec: time.usec * 1000,
            }),
        }),
        planned,
        motor_state: Some(EgmMotorState {
            state: if fault {
                MotorStateType::MotorsOff
            } else {
                MotorStateType::MotorsOn
            } as i32,
        }),
        mci_state: Some(EgmMciState {
            state: if fault {
                MciStateType::MciError
            } else {
                MciStateType::MciRunning
            } as i32,
        }),
        mci_convergence_met: Some(false),
        test_signals: None,
        rapid_exec_state: Some(EgmRapidCtrlExecState {
            state: RapidCtrlExecStateType::RapidRunning as i32,
        }),
        measured_force,
        utilization_rate: Some(12.5),
        move_index: rw7.then_some(seqno),
    }
}

/// The position and speed a sensor message commands, SI units, and the position as it came
/// (wire units); `None` when it lacks them.
fn reference_of(msg: &EgmSensor, injection: InjectionPoint, scale: &[f64]) -> Option<(Reference, Vec<f64>)> {
    let si = |v: &[f64]| -> Vec<f64> { v.iter().zip(scale).map(|(x, s)| x / s).collect() };
    let planned = msg.planned.as_ref()?;
    let (position, speed) = match injection {
        InjectionPoint::MotorReference => {
            let p = &planned.joints.as_ref()?.joints;
            let v = msg
                .speed_ref
                .as_ref()
                .and_then(|s| s.joints.as_ref())
                .map(|j| j.joints.clone())
                .unwrap_or_else(|| vec![0.0; p.len()]);
            (p.clone(), v)
        }
        InjectionPoint::ToolReference => {
            let p = planned.cartesian.as_ref()?.pos.as_ref()?;
            let v = msg
                .speed_ref
                .as_ref()
                .and_then(|s| s.cartesians.as_ref())
                .map(|c| c.value.iter().take(3).copied().collect())
                .unwrap_or_else(|| vec![0.0; 3]);
            (vec![p.x, p.y, p.z], v)
        }
    };
    if position.len() != scale.len()
        || speed.len() != scale.len()
        || position.iter().chain(&speed).any(|v| !v.is_finite())
    {
        return None;
    }
    Some((
        Reference {
            position: si(&position),
            speed: si(&speed),
        },
        position,
    ))
}

fn sleep_checked(d: Duration, stop: &AtomicBool) {
    let end = Instant::now() + d;
    while !stop.load(Ordering::SeqCst) {
        let now = Instant::now();
        if now >= end {
            return;
        }
        std::thread::sleep((end - now).min(Duration::from_millis(20)));
    }
}
