//! [`EgmPlant`]: a trial is one EGM session on a real (or simulated) controller.

use crate::codec;
use crate::controller::Reference;
use crate::proto::egm::{
    EgmCartesian, EgmCartesianSpeed, EgmHeader, EgmJoints, EgmPlanned, EgmPose, EgmQuaternion, EgmRobot, EgmSensor,
    EgmSpeedRef, egm_header::MessageType, egm_mci_state::MciStateType, egm_motor_state::MotorStateType,
    egm_rapid_ctrl_exec_state::RapidCtrlExecStateType,
};
use crate::safety::Limits;
use crate::socket::{EgmSocket, Peer, Received};
use crate::timing::CycleStats;
use crate::units::{AxisKind, MM_PER_M};
use ilc_core::file_plant::CommandCheck;
use ilc_core::{
    Channel, ChannelSpec, InjectionPoint, Plant, PlantError, PlantInfo, Signals, TrialCommand, TrialData, fill_gaps,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// An external sensor streamed over UDP as `ilc.sensor.SensorSample`, stamped in the
/// controller's clock.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Address to receive on.
    pub bind: String,
    /// The values of a sample, in order (name and SI unit).
    pub channels: Vec<ChannelSpec>,
    /// Largest time between the two sensor samples a feedback sample is interpolated between, s;
    /// a wider gap leaves NaN.
    pub max_gap_s: f64,
}

/// Everything the adapter needs to know about the link and the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EgmConfig {
    /// Address the adapter listens on (the controller's UCdevice points here).
    pub bind: String,
    /// The controller: `IP` (any port) or `IP:PORT`. Messages from any other sender are
    /// skipped and counted (`egm_foreign_datagrams`): only the controller starts a session.
    #[serde(default = "default_controller")]
    pub controller: String,
    /// The controller's EGM cycle, s (nominally 0.004; measured ≈ 0.004032).
    pub sample_time_s: f64,
    /// The robot's joints in EGM order: the measured channel each becomes (and the motor
    /// reference channel it is commanded by, case 1) and its kind (rad ↔ deg, m ↔ mm).
    pub joints: Vec<(String, AxisKind)>,
    /// Measured channel names of the controller's Cartesian feedback, m.
    pub pose: [String; 3],
    /// Reference channels commanded as the Cartesian target (cases 2–3), m.
    pub tool: [String; 3],
    /// Limits of joint-mode commands; `None` refuses joint mode.
    pub joint_limits: Option<Limits>,
    /// Limits of pose-mode commands; `None` refuses pose mode.
    pub tool_limits: Option<Limits>,
    /// The external sensor, if any.
    pub sensor: Option<SensorConfig>,
    /// How long a trial waits for the controller to start a session, s.
    pub start_timeout_s: f64,
    /// Silence after which the link counts as lost, s.
    pub link_timeout_s: f64,
    /// Lost messages a trial tolerates in all.
    pub max_lost: usize,
    /// Lost messages in a row a trial tolerates (they are interpolated).
    pub max_consecutive_lost: usize,
}

fn default_controller() -> String {
    "127.0.0.1".into()
}

impl EgmConfig {
    /// Defaults for a robot with these joints, pose and tool channels: listen on
    /// 127.0.0.1:6510, 4 ms, start within 10 s, link lost after 250 ms of silence, at most
    /// 2 % of a 1500-sample trial lost (30) and 4 in a row. No limits: set them.
    pub fn new(joints: Vec<(String, AxisKind)>, pose: [String; 3], tool: [String; 3]) -> Self {
        Self {
            bind: "127.0.0.1:6510".into(),
            controller: default_controller(),
            sample_time_s: 0.004,
            joints,
            pose,
            tool,
            joint_limits: None,
            tool_limits: None,
            sensor: None,
            start_timeout_s: 10.0,
            link_timeout_s: 0.25,
            max_lost: 60,
            max_consecutive_lost: 4,
        }
    }

    fn validate(&self) -> Result<(), PlantError> {
        let bad = |r: String| Err(PlantError::Failed(format!("EGM config: {r}")));
        if Peer::parse(&self.controller).is_none() {
            return bad(format!(
                "controller: `{}` is neither an IP address nor IP:PORT",
                self.controller
            ));
        }
        if !(self.sample_time_s.is_finite() && self.sample_time_s > 0.0) {
            return bad(format!("sample_time_s must be positive, is {}", self.sample_time_s));
        }
        for (name, v) in [
            ("start_timeout_s", self.start_timeout_s),
            ("link_timeout_s", self.link_timeout_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be positive, is {v}"));
            }
        }
        if self.joints.is_empty() {
            return bad("joints is empty".into());
        }
        for (name, l) in [("joint_limits", &self.joint_limits), ("tool_limits", &self.tool_limits)] {
            if let Some(l) = l {
                l.validate()
                    .map_err(|r| PlantError::Failed(format!("EGM config: {name}: {r}")))?;
            }
        }
        if let Some(s) = &self.sensor
            && !(s.max_gap_s.is_finite() && s.max_gap_s > 0.0)
        {
            return bad(format!("sensor.max_gap_s must be positive, is {}", s.max_gap_s));
        }
        Ok(())
    }
}

/// A [`Plant`] on a controller over EGM (module docs of the crate). No truth: it is hardware.
pub struct EgmPlant {
    cfg: EgmConfig,
    socket: EgmSocket,
    sensor: Option<UdpSocket>,
    motor_reference: Option<Signals>,
    check: Option<CommandCheck>,
    seqno: u32,
    sessions: Vec<(usize, f64)>,
}

impl std::fmt::Debug for EgmPlant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EgmPlant")
            .field("cfg", &self.cfg)
            .field("socket", &self.socket)
            .finish_non_exhaustive()
    }
}

/// A seqno this far below the last one is a new session, not a reordered message.
const RESTART_WINDOW: usize = 16;

/// One sample's feedback: joints, pose (SI) and the controller's time stamp, s.
type Row = (Vec<f64>, [f64; 3], f64);

/// One trial's log, filled as messages arrive.
struct Log {
    n: usize,
    /// Per sample: joints, pose (SI) and the controller's time stamp, s; `None` = lost.
    rows: Vec<Option<Row>>,
    last: Option<usize>,
    lost: usize,
    late: usize,
    /// Messages left unanswered because a newer one was already waiting.
    unanswered: usize,
    /// Replies skipped to drain a queue of late replies at the controller.
    resynced: usize,
    periods: Vec<f64>,
    replies: Vec<f64>,
    previous_arrival: Option<(usize, Instant)>,
    sensor: Vec<(f64, Vec<f64>)>,
    sensor_rejected: usize,
}

/// The reference the controller reports it is using, in wire units.
fn planned_wire(robot: &EgmRobot, injection: InjectionPoint) -> Option<Vec<f64>> {
    let p = robot.planned.as_ref()?;
    match injection {
        InjectionPoint::MotorReference => Some(p.joints.as_ref()?.joints.clone()),
        InjectionPoint::ToolReference => {
            let c = p.cartesian.as_ref()?.pos.as_ref()?;
            Some(vec![c.x, c.y, c.z])
        }
    }
}

fn clock_s(robot: &EgmRobot) -> Option<f64> {
    let t = robot.feed_back.as_ref()?.time.as_ref()?;
    Some(t.sec as f64 + t.usec as f64 * 1e-6)
}

impl EgmPlant {
    /// Binds the sockets of `cfg`.
    pub fn new(cfg: EgmConfig) -> Result<Self, PlantError> {
        cfg.validate()?;
        let peer = Peer::parse(&cfg.controller).expect("validated");
        let socket = EgmSocket::bind(&cfg.bind)
            .map_err(|e| PlantError::Failed(format!("EGM: cannot bind {}: {e}", cfg.bind)))?
            .accept_only(peer);
        let sensor = match &cfg.sensor {
            Some(s) => {
                let sock = UdpSocket::bind(&s.bind)
                    .map_err(|e| PlantError::Failed(format!("EGM sensor: cannot bind {}: {e}", s.bind)))?;
                sock.set_nonblocking(true)
                    .map_err(|e| PlantError::Failed(format!("EGM sensor socket: {e}")))?;
                Some(sock)
            }
            None => None,
        };
        Ok(Self {
            cfg,
            socket,
            sensor,
            motor_reference: None,
            check: None,
            seqno: 0,
            sessions: Vec::new(),
        })
    }

    /// Where the adapter listens.
    pub fn local_addr(&self) -> Result<SocketAddr, PlantError> {
        self.socket
            .local_addr()
            .map_err(|e| PlantError::Failed(format!("EGM socket: {e}")))
    }

    /// Where the external sensor stream is received, if configured.
    pub fn sensor_addr(&self) -> Option<SocketAddr> {
        self.sensor.as_ref().and_then(|s| s.local_addr().ok())
    }

    /// The motor references `rm` the input is added to at the motor-reference injection point.
    pub fn with_motor_reference(mut self, rm: Signals) -> Self {
        self.motor_reference = Some(rm);
        self
    }

    /// Runs the robot plugin's workspace check on every command before anything moves.
    pub fn with_check(mut self, check: CommandCheck) -> Self {
        self.check = Some(check);
        self
    }

    /// Per finished trial: its iteration and the controller clock of its first sample, s (what
    /// identifies the session on the controller's side).
    pub fn sessions(&self) -> &[(usize, f64)] {
        &self.sessions
    }

    /// The configuration.
    pub fn config(&self) -> &EgmConfig {
        &self.cfg
    }

    fn sensor_specs(&self) -> Vec<ChannelSpec> {
        self.cfg.sensor.as_ref().map(|s| s.channels.clone()).unwrap_or_default()
    }

    /// The played channels at `injection` and their limits and wire scale.
    fn mode(&self, injection: InjectionPoint) -> Result<(Vec<String>, &Limits, Vec<f64>), PlantError> {
        match injection {
            InjectionPoint::MotorReference => Ok((
                self.cfg.joints.iter().map(|(n, _)| n.clone()).collect(),
                self.cfg.joint_limits.as_ref().ok_or_else(|| {
                    PlantError::Failed("EGM: no joint_limits configured: joint-mode trials are refused".into())
                })?,
                self.cfg.joints.iter().map(|(_, k)| k.wire_per_si()).collect(),
            )),
            InjectionPoint::ToolReference => Ok((
                self.cfg.tool.to_vec(),
                self.cfg.tool_limits.as_ref().ok_or_else(|| {
                    PlantError::Failed("EGM: no tool_limits configured: pose-mode trials are refused".into())
                })?,
                vec![MM_PER_M; 3],
            )),
        }
    }

    fn sensor_message(
        &mut self,
        injection: InjectionPoint,
        r: &Reference,
        scale: &[f64],
        orient: &Option<EgmQuaternion>,
    ) -> EgmSensor {
        self.seqno = self.seqno.wrapping_add(1);
        let wire = |v: &[f64]| -> Vec<f64> { v.iter().zip(scale).map(|(x, s)| x * s).collect() };
        let (planned, speed) = match injection {
            InjectionPoint::MotorReference => (
                EgmPlanned {
                    joints: Some(EgmJoints {
                        joints: wire(&r.position),
                    }),
                    ..Default::default()
                },
                EgmSpeedRef {
                    joints: Some(EgmJoints { joints: wire(&r.speed) }),
                    ..Default::default()
                },
            ),
            InjectionPoint::ToolReference => {
                let p = wire(&r.position);
                let mut v = wire(&r.speed);
                v.extend([0.0; 3]);
                (
                    EgmPlanned {
                        cartesian: Some(EgmPose {
                            pos: Some(EgmCartesian {
                                x: p[0],
                                y: p[1],
                                z: p[2],
                            }),
                            orient: *orient,
                            euler: None,
                        }),
                        ..Default::default()
                    },
                    EgmSpeedRef {
                        cartesians: Some(EgmCartesianSpeed { value: v }),
                        ..Default::default()
                    },
                )
            }
        };
        EgmSensor {
            header: Some(EgmHeader {
                seqno: Some(self.seqno),
                tm: None,
                mtype: Some(MessageType::MsgtypeCorrection as i32),
            }),
            planned: Some(planned),
            speed_ref: Some(speed),
        }
    }

    /// The controller's state must be motors on, RAPID running, and no motion error.
    fn check_state(robot: &EgmRobot) -> Result<(), String> {
        if let Some(m) = &robot.motor_state
            && m.state() != MotorStateType::MotorsOn
        {
            return Err(format!("motors are {:?}", m.state()));
        }
        if let Some(r) = &robot.rapid_exec_state
            && r.state() != RapidCtrlExecStateType::RapidRunning
        {
            return Err(format!("RAPID is {:?}", r.state()));
        }
        if let Some(m) = &robot.mci_state
            && m.state() == MciStateType::MciError
        {
            return Err("the motion controller reports an error".into());
        }
        if robot.motor_state.is_none() || robot.rapid_exec_state.is_none() {
            return Err("the message does not say the motor and RAPID state".into());
        }
        Ok(())
    }

    /// Joints and pose (SI) from a message's feedback; errors on missing or non-finite values.
    fn feedback(&self, robot: &EgmRobot) -> Result<(Vec<f64>, [f64; 3]), String> {
        let fb = robot.feed_back.as_ref().ok_or("no feedback")?;
        let joints = &fb.joints.as_ref().ok_or("no joint feedback")?.joints;
        if joints.len() < self.cfg.joints.len() {
            return Err(format!(
                "{} joints in the feedback, the robot has {}",
                joints.len(),
                self.cfg.joints.len()
            ));
        }
        let joints: Vec<f64> = self
            .cfg
            .joints
            .iter()
            .zip(joints)
            .map(|((_, k), v)| v / k.wire_per_si())
            .collect();
        let pos = fb
            .cartesian
            .as_ref()
            .and_then(|c| c.pos.as_ref())
            .ok_or("no Cartesian feedback")?;
        let pose = [pos.x / MM_PER_M, pos.y / MM_PER_M, pos.z / MM_PER_M];
        if joints.iter().chain(&pose).any(|v| !v.is_finite()) {
            return Err(format!("non-finite feedback: joints {joints:?}, pose {pose:?}"));
        }
        Ok((joints, pose))
    }

    fn drain_sensor(&self, log: &mut Log) {
        let Some(sock) = &self.sensor else { return };
        let mut buf = [0u8; 2048];
        let width = self.cfg.sensor.as_ref().map_or(0, |s| s.channels.len());
        while let Ok((len, _)) = sock.recv_from(&mut buf) {
            match codec::decode_sample(&buf[..len]) {
                Ok(s) if s.values.len() == width => log.sensor.push((s.time_s, s.values)),
                _ => log.sensor_rejected += 1,
            }
        }
    }

    /// Waits for a session start: a message with seqno 0, or a little later if its first
    /// messages were lost. Messages of a session already under way are skipped.
    fn await_start(&mut self) -> Result<Received, PlantError> {
        let deadline = Instant::now() + Duration::from_secs_f64(self.cfg.start_timeout_s);
        loop {
            match self.socket.recv_until(deadline).map_err(io_failed)? {
                Some(m) if (m.seqno() as usize) <= self.cfg.max_consecutive_lost => return Ok(m),
                Some(_) => continue,
                None => {
                    let foreign = match self.socket.foreign() {
                        (0, _) => String::new(),
                        (n, last) => format!(
                            "; {n} messages from other senders were ignored (last from {}): is `controller` = \"{}\" right?",
                            last.map_or("?".into(), |a| a.to_string()),
                            self.cfg.controller
                        ),
                    };
                    return Err(PlantError::Failed(format!(
                        "EGM: no session started within {} s on {} from {} (is the RAPID EGM instruction running?){foreign}",
                        self.cfg.start_timeout_s, self.cfg.bind, self.cfg.controller
                    )));
                }
            }
        }
    }
}

fn io_failed(e: std::io::Error) -> PlantError {
    PlantError::Failed(format!("EGM socket: {e}"))
}

impl Plant for EgmPlant {
    fn describe(&self) -> PlantInfo {
        let mut measured: Vec<ChannelSpec> = self
            .cfg
            .joints
            .iter()
            .map(|(n, k)| ChannelSpec::new(n.clone(), if *k == AxisKind::Rotary { "rad" } else { "m" }))
            .collect();
        measured.extend(self.cfg.pose.iter().map(|n| ChannelSpec::new(n.clone(), "m")));
        measured.extend(self.sensor_specs());
        measured.push(ChannelSpec::new("egm_time", "s"));
        PlantInfo {
            name: "egm".into(),
            sample_time_s: self.cfg.sample_time_s,
            injection_points: [
                (InjectionPoint::MotorReference, self.cfg.joint_limits.is_some()),
                (InjectionPoint::ToolReference, self.cfg.tool_limits.is_some()),
            ]
            .into_iter()
            .filter_map(|(p, ok)| ok.then_some(p))
            .collect(),
            measured,
            truth: Vec::new(),
        }
    }

    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        // Before anything moves: the command is well formed, within the limits and the robot's
        // workspace.
        let ts = self.cfg.sample_time_s;
        cmd.check_for(ts)?;
        let play = cmd.play(self.motor_reference.as_ref())?;
        let (names, limits, scale) = self.mode(cmd.injection)?;
        let limits = limits.clone();
        let columns: Vec<&[f64]> = names.iter().map(|n| play.get(n)).collect::<Result<_, _>>()?;
        let n = play.len();
        if n < 2 {
            return Err(PlantError::Failed("a trial needs at least 2 samples".into()));
        }
        // Where the robot must rest: the trial's reference at sample 0 without the input (the
        // input at sample 0 acts through the loops, as in simulation).
        let rest = cmd.rest(self.motor_reference.as_ref(), &names)?;
        limits.check(&names, &columns, &rest, ts)?;
        if let Some(check) = self.check.as_mut() {
            check(cmd)?;
        }

        self.socket.drain().map_err(io_failed)?;
        let mut log = Log {
            n,
            rows: vec![None; n],
            last: None,
            lost: 0,
            late: 0,
            unanswered: 0,
            resynced: 0,
            periods: Vec::with_capacity(n),
            replies: Vec::with_capacity(n),
            previous_arrival: None,
            sensor: Vec::new(),
            sensor_rejected: 0,
        };
        self.drain_sensor(&mut log);
        log.sensor.clear();
        let rejected_before = self.socket.rejected();
        let foreign_before = self.socket.foreign().0;

        let first = self.await_start()?;
        let peer = first.from;
        let orient = first
            .robot
            .feed_back
            .as_ref()
            .and_then(|f| f.cartesian.as_ref())
            .and_then(|c| c.orient);
        let at = |i: usize| -> Vec<f64> { columns.iter().map(|c| c[i]).collect() };
        let mut last_sent = Reference::hold(at(0));
        let mut message = Some(first);
        let mut sent_wire: Vec<Option<Vec<f64>>> = vec![None; n];
        let mut behind_before = false;
        let link_timeout = Duration::from_secs_f64(self.cfg.link_timeout_s);
        let outcome: Result<(), PlantError> = loop {
            let m = match message.take() {
                Some(m) => m,
                None => match self.socket.recv_until(Instant::now() + link_timeout).map_err(io_failed) {
                    Ok(Some(m)) => m,
                    Ok(None) if log.last.is_some_and(|l| n - 1 - l <= self.cfg.max_consecutive_lost) => {
                        // The session's last messages were lost: the trial is over all the
                        // same, its tail interpolated.
                        log.lost += n - 1 - log.last.unwrap_or(0);
                        break Ok(());
                    }
                    Ok(None) => {
                        break Err(PlantError::Aborted {
                            sample: log.last.map_or(0, |l| l + 1),
                            reason: format!(
                                "EGM link lost: no message for {} ms after sample {:?}",
                                self.cfg.link_timeout_s * 1e3,
                                log.last
                            ),
                        });
                    }
                    Err(e) => break Err(e),
                },
            };
            if m.from != peer {
                continue;
            }
            let i = m.seqno() as usize;
            if let Some(l) = log.last
                && i + RESTART_WINDOW < l
            {
                // The seqno went back further than any reordering: the controller began a new
                // session, so ours is over.
                if n - 1 - l <= self.cfg.max_consecutive_lost {
                    log.lost += n - 1 - l;
                    break Ok(());
                }
                break Err(PlantError::Aborted {
                    sample: l + 1,
                    reason: format!(
                        "the controller started a new EGM session (seqno {i}) after sample {l} of {n}: its session ended early"
                    ),
                });
            }
            if log.last.is_some_and(|l| i <= l) {
                // Duplicated or overtaken: its sample is already past, replying would queue lag.
                log.late += 1;
                continue;
            }
            if i >= n {
                break Err(PlantError::Aborted {
                    sample: n,
                    reason: format!("EGM seqno jumped to {i}, past the trial's {n} samples"),
                });
            }
            let gap = i - log.last.map_or(0, |l| l + 1);
            log.lost += gap;
            if gap > self.cfg.max_consecutive_lost || log.lost > self.cfg.max_lost {
                break Err(PlantError::Aborted {
                    sample: i,
                    reason: format!(
                        "EGM lost {gap} messages in a row, {} in all (limits {} and {})",
                        log.lost, self.cfg.max_consecutive_lost, self.cfg.max_lost
                    ),
                });
            }
            if let Err(reason) = Self::check_state(&m.robot) {
                break Err(PlantError::Aborted { sample: i, reason });
            }
            let (joints, pose) = match self.feedback(&m.robot) {
                Ok(v) => v,
                Err(reason) => break Err(PlantError::Aborted { sample: i, reason }),
            };
            let position: &[f64] = match cmd.injection {
                InjectionPoint::MotorReference => &joints,
                InjectionPoint::ToolReference => &pose,
            };
            let (target, allowed) = if log.last.is_none() {
                (rest.clone(), limits.start_tolerance)
            } else {
                (at(i), limits.max_tracking_error)
            };
            let deviation = position
                .iter()
                .zip(&target)
                .map(|(p, c)| (p - c).abs())
                .fold(0.0, f64::max);
            if deviation > allowed {
                let (what, jump) = if log.last.is_none() {
                    ("the trial's rest position", ": refusing to jump")
                } else {
                    ("the command", "")
                };
                let reason =
                    format!("feedback {position:?} is {deviation:.6} from {what} {target:?} (limit {allowed}){jump}");
                break Err(if log.last.is_none() {
                    PlantError::Refused { sample: i, reason }
                } else {
                    PlantError::Aborted { sample: i, reason }
                });
            }
            let time = clock_s(&m.robot).unwrap_or(f64::NAN);
            log.rows[i] = Some((joints, pose, time));
            if let Some((j, t)) = log.previous_arrival
                && j + 1 == i
            {
                log.periods.push((m.at - t).as_secs_f64());
            }
            log.previous_arrival = Some((i, m.at));
            log.last = Some(i);

            // The controller reports the reference it is using. Two cycles in a row on the one
            // sent two cycles ago means a late reply queued up: one reply is skipped so the
            // queue drains and the controller is back in step (a single such cycle is a lost
            // reply, which needs nothing).
            let planned = planned_wire(&m.robot, cmd.injection);
            let behind = i >= 2
                && planned.is_some()
                && planned.as_ref() == sent_wire[i - 2].as_ref()
                && planned.as_ref() != sent_wire[i - 1].as_ref();
            if behind && behind_before {
                behind_before = false;
                log.resynced += 1;
                continue;
            }
            behind_before = behind;
            if i + 1 < n {
                // Fallen behind (this thread was descheduled): a newer message is waiting.
                // Answer only that one; two replies in one cycle would queue up as lag.
                match self.socket.try_recv() {
                    Ok(Some(newer)) => {
                        log.unanswered += 1;
                        message = Some(newer);
                        continue;
                    }
                    Ok(None) => {}
                    Err(e) => break Err(io_failed(e)),
                }
            }
            last_sent = Reference::for_reply(&columns, i, ts);
            sent_wire[i] = Some(last_sent.position.iter().zip(&scale).map(|(x, s)| x * s).collect());
            let reply = self.sensor_message(cmd.injection, &last_sent, &scale, &orient);
            if let Err(e) = self.socket.reply(peer, &reply) {
                break Err(io_failed(e));
            }
            log.replies.push(m.at.elapsed().as_secs_f64());
            self.drain_sensor(&mut log);
            if i + 1 == n {
                break Ok(());
            }
        };
        if let Err(e) = outcome {
            // Stop streaming: one last reply that holds the last commanded position, then
            // silence (the controller ends EGM on its own timeout). Never a jump: a trial
            // refused at its first message was never answered and gets no reply at all.
            if sent_wire.iter().any(Option::is_some) {
                let hold = Reference::hold(last_sent.position.clone());
                let hold = self.sensor_message(cmd.injection, &hold, &scale, &orient);
                let _ = self.socket.reply(peer, &hold);
            }
            return Err(e);
        }
        // The sensor stream lags the feedback by up to a cycle or two: collect its tail.
        let tail = Instant::now() + Duration::from_secs_f64(3.0 * ts);
        while Instant::now() < tail {
            std::thread::sleep(Duration::from_micros(500));
            self.drain_sensor(&mut log);
        }
        let rejected = self.socket.rejected() - rejected_before;
        let foreign = self.socket.foreign().0 - foreign_before;
        let data = self.assemble(log, rejected, foreign, ts)?;
        if let Ok(t) = data.measured.get("egm_time") {
            self.sessions.push((cmd.iteration, t[0]));
        }
        Ok(data)
    }
}

impl EgmPlant {
    /// Turns the log into measurements: lost samples interpolated (they are few and in short
    /// runs, by the limits), the sensor aligned to the feedback time stamps.
    fn assemble(&self, log: Log, rejected: usize, foreign: usize, ts: f64) -> Result<TrialData, PlantError> {
        let n = log.n;
        let nj = self.cfg.joints.len();
        let width = nj + 3 + 1;
        let mut cols: Vec<Vec<f64>> = vec![vec![f64::NAN; n]; width];
        for (i, row) in log.rows.iter().enumerate() {
            if let Some((j, p, t)) = row {
                for (c, v) in j.iter().chain(p).chain(std::iter::once(t)).enumerate() {
                    cols[c][i] = *v;
                }
            }
        }
        let known: Vec<usize> = (0..n).filter(|&i| log.rows[i].is_some()).collect();
        for col in cols.iter_mut() {
            fill_gaps(col, &known);
        }
        let times = cols[width - 1].clone();
        let mut channels: Vec<Channel> = Vec::with_capacity(width + self.sensor_specs().len());
        let specs = self.describe().measured;
        for (c, spec) in specs.iter().take(nj + 3).enumerate() {
            channels.push(Channel::new(spec.name.clone(), spec.unit.clone(), cols[c].clone()));
        }
        let mut sensor_missing = 0;
        if let Some(s) = &self.cfg.sensor {
            let mut samples = log.sensor;
            samples.sort_by(|a, b| a.0.total_cmp(&b.0));
            samples.dedup_by(|a, b| a.0 == b.0);
            // At the samples whose feedback arrived, the sensor at their time stamp; across lost
            // feedback, interpolated like the feedback itself (its time is not known).
            sensor_missing = known
                .iter()
                .filter(|&&i| locate(&samples, times[i], s.max_gap_s).is_none())
                .count();
            for (k, spec) in s.channels.iter().enumerate() {
                let mut values = vec![f64::NAN; n];
                for &i in &known {
                    values[i] = align(&samples, times[i], k, s.max_gap_s);
                }
                fill_gaps(&mut values, &known);
                channels.push(Channel::new(spec.name.clone(), spec.unit.clone(), values));
            }
        }
        channels.push(Channel::new("egm_time", "s", times));
        let stats = CycleStats::new(&log.periods, &log.replies, ts);
        let mut diagnostics = BTreeMap::new();
        for (k, v) in [
            ("egm_lost", log.lost as f64),
            ("egm_late_or_duplicate", log.late as f64),
            ("egm_unanswered", log.unanswered as f64),
            ("egm_resynced", log.resynced as f64),
            ("egm_rejected_datagrams", rejected as f64),
            ("egm_foreign_datagrams", foreign as f64),
            (
                "egm_slow_cycles",
                log.periods.iter().filter(|&&p| p > 1.5 * ts).count() as f64,
            ),
            ("egm_period_p50_ms", stats.period_p50_ms),
            ("egm_period_p99_ms", stats.period_p99_ms),
            ("egm_jitter_p99_ms", stats.jitter_p99_ms),
            ("egm_reply_p50_ms", stats.reply_p50_ms),
            ("egm_reply_p99_ms", stats.reply_p99_ms),
            ("sensor_missing_samples", sensor_missing as f64),
            ("sensor_rejected", log.sensor_rejected as f64),
        ] {
            diagnostics.insert(k.to_owned(), v);
        }
        let mut data = TrialData::new(Signals::new(ts, channels)?, None);
        data.diagnostics = diagnostics;
        Ok(data)
    }
}

/// The sensor samples bracketing time `t` (indices into `samples`, sorted by time), when they
/// are at most `max_gap` apart.
fn locate(samples: &[(f64, Vec<f64>)], t: f64, max_gap: f64) -> Option<(usize, usize)> {
    if !t.is_finite() {
        return None;
    }
    let after = samples.partition_point(|s| s.0 < t);
    if after < samples.len() && samples[after].0 == t {
        return Some((after, after));
    }
    if after == 0 || after == samples.len() {
        return None;
    }
    (samples[after].0 - samples[after - 1].0 <= max_gap).then_some((after - 1, after))
}

/// Value `k` of the sensor at time `t`: linear between the bracketing samples, NaN when none.
fn align(samples: &[(f64, Vec<f64>)], t: f64, k: usize, max_gap: f64) -> f64 {
    match locate(samples, t, max_gap) {
        Some((a, b)) if a == b => samples[a].1[k],
        Some((a, b)) => {
            let (ta, tb) = (samples[a].0, samples[b].0);
            let f = (t - ta) / (tb - ta);
            samples[a].1[k] + f * (samples[b].1[k] - samples[a].1[k])
        }
        None => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_alignment_interpolates_within_the_gap_only() {
        let s = vec![(0.0, vec![0.0]), (0.004, vec![4.0]), (0.1, vec![5.0])];
        assert_eq!(align(&s, 0.004, 0, 0.01), 4.0);
        assert!((align(&s, 0.001, 0, 0.01) - 1.0).abs() < 1e-12);
        assert!(align(&s, 0.05, 0, 0.01).is_nan());
        assert!(align(&s, -0.001, 0, 0.01).is_nan());
        assert!(align(&s, f64::NAN, 0, 0.01).is_nan());
    }
}
