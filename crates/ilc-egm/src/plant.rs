//! [`EgmPlant`]: a trial is one EGM session on a real (or simulated) controller.

use crate::codec::{self, DecodeError, RECV_BUFFER};
use crate::controller::Reference;
use crate::link::{self, Divergence, How, Incoming, Recorder, Replay, Transport, Udp};
use crate::proto::egm::{
    EgmCartesian, EgmCartesianSpeed, EgmHeader, EgmJoints, EgmPlanned, EgmPose, EgmQuaternion, EgmSensor, EgmSpeedRef,
    egm_header::MessageType,
};
use crate::safety::Limits;
use crate::socket::Peer;
use crate::timing::CycleStats;
use crate::units::{AxisKind, MM_PER_M};
use crate::version::{self, RobotWare, VersionSetting};
use crate::wire::RobotView;
use ilc_core::file_plant::CommandCheck;
use ilc_core::{
    Channel, ChannelSpec, InjectionPoint, Plant, PlantError, PlantInfo, Signals, TrialCommand, TrialData, fill_gaps,
};
use prost::Message;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::time::Duration;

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
    /// The controller's EGM message set: `"6"` (RobotWare 6.07.01 or later, IRC5), `"7"`
    /// (RobotWare 7, OmniCore) or `"auto"` (detected from a session's first message; a message
    /// that cannot tell is refused). Fixed for the adapter's life once a session has started.
    #[serde(default)]
    pub robotware: VersionSetting,
    /// Measured channels of the controller's `measuredForce` (force sensor option), in its
    /// order: N, then N·m. Empty: the force is not read.
    #[serde(default)]
    pub force: Vec<ChannelSpec>,
    /// `SCHED_FIFO` priority of the thread that answers the controller while a session runs
    /// (1–99, [`crate::realtime`]); 0 runs it at normal priority.
    #[serde(default = "default_realtime_priority")]
    pub realtime_priority: u8,
}

fn default_controller() -> String {
    "127.0.0.1".into()
}

/// 0, normal priority: measured on this project's 2-vCPU virtual machines, `SCHED_FIFO` removed
/// every missed reply of a two-process run beside three busy loops, but made the one-process
/// loopback worse (controller periods p99 6 → 10–13 ms, 0–4 → 30–139 unanswered messages per
/// trial). On a lab PC, measure (`egm_unanswered`, `egm_off_command_samples`) and choose; 20 is
/// above every normal process and below the kernel's threaded interrupt handlers (50).
pub(crate) fn default_realtime_priority() -> u8 {
    0
}

impl EgmConfig {
    /// Defaults for a robot with these joints, pose and tool channels: listen on
    /// 127.0.0.1:6510, 4 ms, start within 10 s, link lost after 250 ms of silence, at most
    /// 4 % of a 1500-sample trial lost (60) and 4 in a row, RobotWare detected. No limits: set
    /// them.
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
            robotware: VersionSetting::Auto,
            force: Vec::new(),
            realtime_priority: default_realtime_priority(),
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
            if !(v.is_finite() && v > 0.0 && v <= crate::timing::MAX_WAIT_S) {
                return bad(format!(
                    "{name} must be positive and at most {} s, is {v}",
                    crate::timing::MAX_WAIT_S
                ));
            }
        }
        if self.joints.is_empty() {
            return bad("joints is empty".into());
        }
        if self.realtime_priority > 99 {
            return bad(format!(
                "realtime_priority must be 0 to 99, is {}",
                self.realtime_priority
            ));
        }
        if self.joints.len() > crate::wire::MAX_AXES || self.force.len() > crate::wire::MAX_AXES {
            return bad(format!("at most {} joints and force values", crate::wire::MAX_AXES));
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

/// A controller datagram that passed the checks: decoded, from the controller.
#[derive(Clone, Copy)]
struct Msg {
    view: RobotView,
    at: Duration,
    from: SocketAddr,
}

/// The adapter's side of the link: the transport, the receive buffer, the sender filter and the
/// counts of what was skipped.
struct Link {
    transport: Box<dyn Transport>,
    buf: Vec<u8>,
    peer: Peer,
    rejected: usize,
    last_rejection: Option<DecodeError>,
    foreign: usize,
    last_foreign: Option<SocketAddr>,
}

impl Link {
    /// The next valid controller message read `how`; rejected datagrams and other senders are
    /// counted and skipped.
    fn recv(&mut self, how: How, deadline: Duration) -> std::io::Result<Option<Msg>> {
        loop {
            let Some(Incoming { len, at, from }) = self.transport.recv(&mut self.buf, how, deadline)? else {
                return Ok(None);
            };
            if !self.peer.admits(from) {
                self.foreign += 1;
                self.last_foreign = Some(from);
                continue;
            }
            match RobotView::decode(&self.buf[..len]) {
                Ok(view) => return Ok(Some(Msg { view, at, from })),
                Err(e) => {
                    self.rejected += 1;
                    self.last_rejection = Some(e);
                }
            }
        }
    }

    /// Discards every queued datagram (stale messages from before a trial); returns how many.
    fn drain(&mut self) -> std::io::Result<usize> {
        let mut n = 0;
        while self
            .transport
            .recv(&mut self.buf, How::Drain, Duration::ZERO)?
            .is_some()
        {
            n += 1;
        }
        Ok(n)
    }
}

/// The reply of every cycle, built in place: no allocation per cycle.
struct ReplyBuf {
    msg: EgmSensor,
    bytes: Vec<u8>,
}

impl ReplyBuf {
    fn new(injection: InjectionPoint, width: usize, orient: Option<EgmQuaternion>) -> Self {
        let joints = || EgmJoints {
            joints: Vec::with_capacity(width),
        };
        let (planned, speed) = match injection {
            InjectionPoint::MotorReference => (
                EgmPlanned {
                    joints: Some(joints()),
                    ..Default::default()
                },
                EgmSpeedRef {
                    joints: Some(joints()),
                    ..Default::default()
                },
            ),
            InjectionPoint::ToolReference => (
                EgmPlanned {
                    cartesian: Some(EgmPose {
                        pos: Some(EgmCartesian { x: 0.0, y: 0.0, z: 0.0 }),
                        orient,
                        euler: None,
                    }),
                    ..Default::default()
                },
                EgmSpeedRef {
                    cartesians: Some(EgmCartesianSpeed {
                        value: Vec::with_capacity(6),
                    }),
                    ..Default::default()
                },
            ),
        };
        Self {
            msg: EgmSensor {
                header: Some(EgmHeader {
                    seqno: Some(0),
                    tm: None,
                    mtype: Some(MessageType::MsgtypeCorrection as i32),
                }),
                planned: Some(planned),
                speed_ref: Some(speed),
            },
            bytes: Vec::with_capacity(codec::MAX_DATAGRAM),
        }
    }

    /// Encodes the reply `seqno` commanding `r` (SI) scaled to the wire by `scale`.
    fn fill(&mut self, seqno: u32, r: &Reference, scale: &[f64]) -> &[u8] {
        let wire = |v: &[f64], out: &mut Vec<f64>| {
            out.clear();
            out.extend(v.iter().zip(scale).map(|(x, s)| x * s));
        };
        if let Some(h) = self.msg.header.as_mut() {
            h.seqno = Some(seqno);
        }
        let planned = self.msg.planned.as_mut();
        let speed = self.msg.speed_ref.as_mut();
        if let (Some(p), Some(s)) = (planned, speed) {
            if let (Some(pj), Some(sj)) = (p.joints.as_mut(), s.joints.as_mut()) {
                wire(&r.position, &mut pj.joints);
                wire(&r.speed, &mut sj.joints);
            } else if let (Some(pos), Some(c)) =
                (p.cartesian.as_mut().and_then(|c| c.pos.as_mut()), s.cartesians.as_mut())
            {
                let at = |k: usize| r.position.get(k).zip(scale.get(k)).map_or(0.0, |(x, s)| x * s);
                (pos.x, pos.y, pos.z) = (at(0), at(1), at(2));
                wire(&r.speed, &mut c.value);
                c.value.extend([0.0; 3]);
            }
        }
        self.bytes.clear();
        // The buffer holds MAX_DATAGRAM bytes and a reply is < 200: encoding cannot fail.
        let _ = self.msg.encode(&mut self.bytes);
        &self.bytes
    }
}

/// A [`Plant`] on a controller over EGM (module docs of the crate). No truth: it is hardware.
pub struct EgmPlant {
    cfg: EgmConfig,
    link: Link,
    motor_reference: Option<Signals>,
    check: Option<CommandCheck>,
    seqno: u32,
    sessions: Vec<(usize, f64)>,
    version: Option<RobotWare>,
}

impl std::fmt::Debug for EgmPlant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EgmPlant")
            .field("cfg", &self.cfg)
            .field("version", &self.version)
            .finish_non_exhaustive()
    }
}

/// A seqno this far below the last one is a new session, not a reordered message.
const RESTART_WINDOW: usize = 16;

/// The sensor samples of one trial: times (controller clock, s) and values, flat.
struct SensorLog {
    width: usize,
    times: Vec<f64>,
    values: Vec<f64>,
    rejected: usize,
}

impl SensorLog {
    fn value(&self, sample: usize, k: usize) -> f64 {
        self.values[sample * self.width + k]
    }
}

/// One trial's log, filled as messages arrive into buffers sized for the whole trial.
struct Log {
    n: usize,
    /// Per measured column (joints, pose, force, controller time), per sample; NaN = lost.
    cols: Vec<Vec<f64>>,
    /// Samples whose feedback arrived, in order.
    known: Vec<usize>,
    last: Option<usize>,
    lost: usize,
    late: usize,
    /// Messages left unanswered because a newer one was already waiting.
    unanswered: usize,
    /// Replies skipped to drain a queue of late replies at the controller.
    resynced: usize,
    /// Messages of the other RobotWare version's layout, skipped.
    conflicts: usize,
    periods: Vec<f64>,
    replies: Vec<f64>,
    previous_arrival: Option<(usize, Duration)>,
    sensor: SensorLog,
}

fn io_failed(e: std::io::Error) -> PlantError {
    PlantError::Failed(format!("EGM socket: {e}"))
}

/// What a replayed recording did: per trial its command and the adapter's outcome, and where
/// the adapter's replies or reads left the recording.
#[derive(Debug)]
pub struct Replayed {
    /// Per recorded trial, in order.
    pub trials: Vec<(TrialCommand, Result<TrialData, PlantError>)>,
    /// What differed from the recording (nothing, for the adapter that made it).
    pub divergence: Divergence,
}

/// The recording's header.
#[derive(Serialize, Deserialize)]
struct RecordingHeader {
    format: u32,
    config: EgmConfig,
    motor_reference: Option<Signals>,
    seqno: u32,
}

impl EgmPlant {
    /// Binds the sockets of `cfg`.
    pub fn new(cfg: EgmConfig) -> Result<Self, PlantError> {
        cfg.validate()?;
        let egm = UdpSocket::bind(&cfg.bind)
            .map_err(|e| PlantError::Failed(format!("EGM: cannot bind {}: {e}", cfg.bind)))?;
        let sensor = match &cfg.sensor {
            Some(s) => Some(
                UdpSocket::bind(&s.bind)
                    .map_err(|e| PlantError::Failed(format!("EGM sensor: cannot bind {}: {e}", s.bind)))?,
            ),
            None => None,
        };
        let udp = Udp::new(egm, sensor).map_err(|e| PlantError::Failed(format!("EGM sensor socket: {e}")))?;
        Self::on(cfg, Box::new(udp))
    }

    /// An adapter over `transport` with a validated `cfg`.
    fn on(cfg: EgmConfig, transport: Box<dyn Transport>) -> Result<Self, PlantError> {
        let peer = Peer::parse(&cfg.controller).ok_or_else(|| PlantError::Failed("EGM config: controller".into()))?;
        Ok(Self {
            cfg,
            link: Link {
                transport,
                buf: vec![0; RECV_BUFFER],
                peer,
                rejected: 0,
                last_rejection: None,
                foreign: 0,
                last_foreign: None,
            },
            motor_reference: None,
            check: None,
            seqno: 0,
            sessions: Vec::new(),
            version: None,
        })
    }

    /// Records every datagram of every following trial, both ways, with receive times, into a
    /// new file at `path` (format: the `link` module docs; an existing file is never
    /// overwritten). [`EgmPlant::replay`] plays it back as the controller.
    pub fn record_to(mut self, path: impl AsRef<Path>) -> Result<Self, PlantError> {
        let path = path.as_ref();
        let header = serde_json::to_vec(&RecordingHeader {
            format: 1,
            config: self.cfg.clone(),
            motor_reference: self.motor_reference.clone(),
            seqno: self.seqno,
        })
        .map_err(|e| PlantError::Failed(format!("EGM recording header: {e}")))?;
        let placeholder: Box<dyn Transport> = Box::new(Replay::new(Vec::new()));
        let live = std::mem::replace(&mut self.link.transport, placeholder);
        let rec = Recorder::create(live, path, &header)
            .map_err(|e| PlantError::Failed(format!("EGM recording {}: {e}", path.display())))?;
        self.link.transport = Box::new(rec);
        Ok(self)
    }

    /// Plays a recording back as the controller: an adapter with the recorded configuration
    /// runs every recorded trial against the recorded datagrams and times. The same adapter
    /// reproduces the recorded replies, aborts and link statistics exactly; what differs is in
    /// [`Replayed::divergence`].
    pub fn replay(path: impl AsRef<Path>) -> Result<Replayed, PlantError> {
        let path = path.as_ref();
        let events = link::read_recording(path).map_err(PlantError::Failed)?;
        let header: RecordingHeader = match events.first() {
            Some((_, link::Event::Header(json))) => serde_json::from_slice(json)
                .map_err(|e| PlantError::Failed(format!("{}: recording header: {e}", path.display())))?,
            _ => {
                return Err(PlantError::Failed(format!(
                    "{}: the recording has no header",
                    path.display()
                )));
            }
        };
        if header.format != 1 {
            return Err(PlantError::Failed(format!(
                "{}: recording format {} (this adapter reads 1)",
                path.display(),
                header.format
            )));
        }
        header.config.validate()?;
        let mut plant = Self::on(header.config, Box::new(Replay::new(events)))?;
        plant.motor_reference = header.motor_reference;
        plant.seqno = header.seqno;
        let mut trials = Vec::new();
        while let Some(json) = plant.link.transport.as_replay().and_then(Replay::next_trial) {
            let cmd: TrialCommand = serde_json::from_slice(&json)
                .map_err(|e| PlantError::Failed(format!("{}: a recorded trial command: {e}", path.display())))?;
            let out = plant.run_trial(&cmd);
            trials.push((cmd, out));
        }
        let divergence = plant
            .link
            .transport
            .as_replay()
            .map(|r| r.divergence.clone())
            .unwrap_or_default();
        Ok(Replayed { trials, divergence })
    }

    /// Where the adapter listens.
    pub fn local_addr(&self) -> Result<SocketAddr, PlantError> {
        self.link
            .transport
            .local_addr()
            .ok_or_else(|| PlantError::Failed("EGM: a replay has no socket".into()))
    }

    /// Where the external sensor stream is received, if configured.
    pub fn sensor_addr(&self) -> Option<SocketAddr> {
        self.link.transport.sensor_addr()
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

    /// The RobotWare version of the sessions so far (`None` before the first).
    pub fn robotware(&self) -> Option<RobotWare> {
        self.version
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

    fn reply(&mut self, to: SocketAddr, buf: &mut ReplyBuf, r: &Reference, scale: &[f64]) -> std::io::Result<Duration> {
        self.seqno = self.seqno.wrapping_add(1);
        let bytes = buf.fill(self.seqno, r, scale);
        self.link.transport.send(to, bytes)
    }

    /// The controller's state must be motors on, RAPID running, and no motion error.
    fn check_state(v: &RobotView) -> Result<(), String> {
        let (Some(motors), Some(rapid)) = (v.motor_state, v.rapid_state) else {
            return Err("the message does not say the motor and RAPID state".into());
        };
        if motors != 1 {
            return Err(format!(
                "motors are {}",
                if motors == 2 { "off" } else { "in an undefined state" }
            ));
        }
        if rapid != 2 {
            return Err(format!(
                "RAPID is {}",
                if rapid == 1 { "stopped" } else { "in an undefined state" }
            ));
        }
        if v.mci_state == Some(1) {
            return Err("the motion controller reports an error".into());
        }
        Ok(())
    }

    /// Writes the joints (SI), pose (m) and force of a message's feedback into `row`; errors on
    /// missing or non-finite values.
    fn feedback(&self, v: &RobotView, version: RobotWare, row: &mut [f64]) -> Result<(), String> {
        let nj = self.cfg.joints.len();
        if !v.has_feedback {
            return Err("no feedback".into());
        }
        let joints = v.joints.as_ref().ok_or_else(|| "no joint feedback".to_owned())?;
        let joints = joints.as_slice();
        if joints.len() < nj {
            return Err(format!("{} joints in the feedback, the robot has {nj}", joints.len()));
        }
        for (k, ((_, kind), w)) in self.cfg.joints.iter().zip(joints).enumerate() {
            row[k] = w / kind.wire_per_si();
        }
        let pos = v.pos.ok_or_else(|| "no Cartesian feedback".to_owned())?;
        for k in 0..3 {
            row[nj + k] = pos[k] / MM_PER_M;
        }
        let nf = self.cfg.force.len();
        if nf > 0 {
            match version::force(version, &v.force) {
                Ok(Some(f)) if f.as_slice().len() >= nf => {
                    row[nj + 3..nj + 3 + nf].copy_from_slice(&f.as_slice()[..nf])
                }
                Ok(Some(f)) => {
                    return Err(format!(
                        "{} measured force values, `force` names {nf}",
                        f.as_slice().len()
                    ));
                }
                Ok(None) => {
                    return Err("no measuredForce in the feedback, but `force` channels are configured \
                         (is the controller's force sensor option set up?)"
                        .into());
                }
                // The other version's layout is skipped before (`version::conflicts`): this is a
                // force field neither layout can read.
                Err(reason) => return Err(format!("{reason} in the feedback")),
            }
        }
        if row[..nj + 3 + nf].iter().any(|x| !x.is_finite()) {
            return Err(format!("non-finite feedback: {:?}", &row[..nj + 3 + nf]));
        }
        Ok(())
    }

    fn drain_sensor(&mut self, log: &mut SensorLog, scratch: &mut [f64]) -> Result<(), PlantError> {
        if self.cfg.sensor.is_none() {
            return Ok(());
        }
        let mut buf = [0u8; 2048];
        while let Some(len) = self.link.transport.sensor(&mut buf).map_err(io_failed)? {
            match crate::wire::decode_sample_into(&buf[..len], scratch) {
                Ok(t) => {
                    log.times.push(t);
                    log.values.extend_from_slice(scratch);
                }
                Err(_) => log.rejected += 1,
            }
        }
        Ok(())
    }

    /// Waits for a session start: a message with seqno 0, or a little later if its first
    /// messages were lost. Messages of a session already under way are skipped.
    fn await_start(&mut self) -> Result<Msg, PlantError> {
        let deadline = self.link.transport.now() + crate::timing::secs(self.cfg.start_timeout_s);
        loop {
            match self.link.recv(How::Wait, deadline).map_err(io_failed)? {
                Some(m) if (m.view.seq() as usize) <= self.cfg.max_consecutive_lost => return Ok(m),
                Some(_) => continue,
                None => {
                    let foreign = match (self.link.foreign, self.link.last_foreign) {
                        (0, _) => String::new(),
                        (n, last) => format!(
                            "; {n} messages from other senders were ignored (last from {}): is `controller` = \"{}\" right?",
                            last.map_or("?".into(), |a| a.to_string()),
                            self.cfg.controller
                        ),
                    };
                    let rejected = match &self.link.last_rejection {
                        Some(e) if self.link.rejected > 0 => {
                            format!("; {} datagrams were not EGM messages (last: {e})", self.link.rejected)
                        }
                        _ => String::new(),
                    };
                    return Err(PlantError::Failed(format!(
                        "EGM: no session started within {} s on {} from {} (is the RAPID EGM instruction running?){foreign}{rejected}",
                        self.cfg.start_timeout_s, self.cfg.bind, self.cfg.controller
                    )));
                }
            }
        }
    }

    /// The session's RobotWare version from its first message, the same as earlier sessions'.
    fn session_version(&mut self, first: &RobotView) -> Result<RobotWare, String> {
        let v = version::decide(self.cfg.robotware, first)?;
        match self.version {
            Some(before) if before != v => Err(format!(
                "this session looks like {v}, earlier sessions were {before}: the controller changed? \
                 set `robotware` to \"{}\" or \"{}\" in the EGM config",
                before.major(),
                v.major()
            )),
            _ => {
                self.version = Some(v);
                Ok(v)
            }
        }
    }
}

/// The wire positions sent in reply to sample `i` (rows of `m`; NaN = none sent).
fn wire_row(sent: &[f64], m: usize, i: usize) -> Option<&[f64]> {
    let r = &sent[i * m..(i + 1) * m];
    (!r[0].is_nan()).then_some(r)
}

/// What the reference the controller used at sample `i` (`planned`) says: `Some(true)` an older
/// reply than the last (one of the three before it), `Some(false)` the last one where it differs
/// from the one before (in step), `None` where it cannot tell.
fn behind_evidence(sent: &[f64], m: usize, i: usize, planned: &[f64]) -> Option<bool> {
    // No reply sent at the last sample (skipped): the controller rightly used an older one.
    let last = wire_row(sent, m, i.checked_sub(1)?)?;
    if last == planned {
        let before = wire_row(sent, m, i.checked_sub(2)?)?;
        return (before != last).then_some(false);
    }
    let older = (2..=4)
        .filter_map(|d| i.checked_sub(d))
        .any(|j| wire_row(sent, m, j) == Some(planned));
    older.then_some(true)
}

/// Largest |a − b| over the pairs.
fn max_deviation(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, c)| (p - c).abs()).fold(0.0, f64::max)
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
        measured.extend(self.cfg.force.iter().cloned());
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
        self.link.transport.begin_trial(cmd).map_err(io_failed)?;
        let realtime = crate::realtime::Realtime::enter(self.cfg.realtime_priority);
        let outcome = self.session(cmd, &names, &columns, &rest, &limits, &scale, ts);
        let realtime = realtime.active();
        // The recording is persisted whatever the trial's outcome; its failure is reported after
        // the session, never mid-motion.
        let recorded = self.link.transport.end_trial();
        let mut data = outcome?;
        recorded.map_err(|e| PlantError::Failed(format!("EGM: {e}")))?;
        data.diagnostics
            .insert("egm_realtime".into(), f64::from(u8::from(realtime)));
        if let Ok(t) = data.measured.get("egm_time") {
            self.sessions.push((cmd.iteration, t[0]));
        }
        Ok(data)
    }
}

impl EgmPlant {
    /// One trial's EGM session: streams `columns` (the played channels, SI) and logs the
    /// feedback. Everything the cycle needs is allocated before the first message.
    #[allow(clippy::too_many_arguments)]
    fn session(
        &mut self,
        cmd: &TrialCommand,
        names: &[String],
        columns: &[&[f64]],
        rest: &[f64],
        limits: &Limits,
        scale: &[f64],
        ts: f64,
    ) -> Result<TrialData, PlantError> {
        let nj = self.cfg.joints.len();
        let nf = self.cfg.force.len();
        let m = columns.len();
        let n = columns.first().map_or(0, |c| c.len());
        let width = nj + 3 + nf + 1;
        let sensor_width = self.cfg.sensor.as_ref().map_or(0, |s| s.channels.len());
        let mut log = Log {
            n,
            cols: vec![vec![f64::NAN; n]; width],
            known: Vec::with_capacity(n),
            last: None,
            lost: 0,
            late: 0,
            unanswered: 0,
            resynced: 0,
            conflicts: 0,
            periods: Vec::with_capacity(n),
            replies: Vec::with_capacity(n),
            previous_arrival: None,
            sensor: SensorLog {
                width: sensor_width,
                times: Vec::with_capacity(2 * n + 64),
                values: Vec::with_capacity((2 * n + 64) * sensor_width),
                rejected: 0,
            },
        };
        let mut sensor_scratch = vec![0.0; sensor_width];
        self.link.drain().map_err(io_failed)?;
        self.drain_sensor(&mut log.sensor, &mut sensor_scratch)?;
        log.sensor.times.clear();
        log.sensor.values.clear();
        log.sensor.rejected = 0;
        let rejected_before = self.link.rejected;
        let foreign_before = self.link.foreign;

        let first = self.await_start()?;
        let version = self
            .session_version(&first.view)
            .map_err(|reason| PlantError::Refused {
                sample: first.view.seq() as usize,
                reason: format!("EGM session refused: {reason}"),
            })?;
        let peer = first.from;
        let orient = first.view.orient.map(|q| EgmQuaternion {
            u0: q[0],
            u1: q[1],
            u2: q[2],
            u3: q[3],
        });
        let mut reply = ReplyBuf::new(cmd.injection, m, orient);
        let mut last_sent = Reference::hold(columns.iter().map(|c| c[0]).collect());
        let mut next_ref = Reference::hold(vec![0.0; m]);
        let mut message = Some(first);
        // The wire positions sent per sample (NaN = none sent), for the lag check.
        let mut sent_wire = vec![f64::NAN; n * m];
        // The wire positions the controller reported using per sample (its `planned` field).
        let mut planned_wire = vec![f64::NAN; n * m];
        // Samples whose cycle found our reply not there yet (the controller held its previous
        // reference, speed feedforward included).
        let mut held_at: Vec<usize> = Vec::with_capacity(n);
        let mut any_sent = false;
        let mut row = vec![0.0; width];
        // Samples in a row (among those that tell) on which the controller used an older reply.
        let mut behind_seen = 0usize;
        let link_timeout = crate::timing::secs(self.cfg.link_timeout_s);
        let outcome: Result<(), PlantError> = loop {
            let msg = match message.take() {
                Some(msg) => msg,
                None => {
                    let deadline = self.link.transport.now() + link_timeout;
                    match self.link.recv(How::Wait, deadline).map_err(io_failed) {
                        Ok(Some(msg)) => msg,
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
                    }
                }
            };
            if msg.from != peer {
                continue;
            }
            let v = &msg.view;
            let i = v.seq() as usize;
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
            if log.last.is_some() && version::conflicts(version, v) {
                // The version is fixed at the session's start: a message of the other message
                // set is skipped (its sample counts as lost), never a reason to switch.
                log.conflicts += 1;
                continue;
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
            if let Err(reason) = Self::check_state(v) {
                break Err(PlantError::Aborted { sample: i, reason });
            }
            if let Err(reason) = self.feedback(v, version, &mut row) {
                break Err(PlantError::Aborted { sample: i, reason });
            }
            let position: &[f64] = match cmd.injection {
                InjectionPoint::MotorReference => &row[..nj],
                InjectionPoint::ToolReference => &row[nj..nj + 3],
            };
            let deviation = if log.last.is_none() {
                max_deviation(position, rest)
            } else {
                position
                    .iter()
                    .zip(columns)
                    .map(|(p, c)| (p - c[i]).abs())
                    .fold(0.0, f64::max)
            };
            let allowed = if log.last.is_none() {
                limits.start_tolerance
            } else {
                limits.max_tracking_error
            };
            if deviation > allowed {
                if log.last.is_none() {
                    break Err(PlantError::Refused {
                        sample: i,
                        reason: start_refusal(position, rest, scale, deviation, allowed),
                    });
                }
                let target: Vec<f64> = columns.iter().map(|c| c[i]).collect();
                break Err(PlantError::Aborted {
                    sample: i,
                    reason: format!(
                        "feedback {position:?} is {deviation:.6} from the command {target:?} (limit {allowed})"
                    ),
                });
            }
            row[width - 1] = v.clock_s().unwrap_or(f64::NAN);
            for (c, x) in log.cols.iter_mut().zip(&row) {
                c[i] = *x;
            }
            log.known.push(i);
            if let Some((j, t)) = log.previous_arrival
                && j + 1 == i
            {
                log.periods.push(msg.at.saturating_sub(t).as_secs_f64());
            }
            log.previous_arrival = Some((i, msg.at));
            log.last = Some(i);

            // The controller reports the reference it is using. One that used an older reply
            // than the last is behind: a lost reply (it held, once) or a late one that queued
            // up (it stays a reply behind, FIFO, until one reply is skipped). Only samples where
            // the last two replies differ tell, and a lost reply is rare: twice in a row among
            // those means a queue, and one reply is skipped so it drains.
            let planned: Option<&[f64]> = match cmd.injection {
                InjectionPoint::MotorReference => v.planned_joints.as_ref().map(|a| a.as_slice()),
                InjectionPoint::ToolReference => v.planned_pos.as_ref().map(|p| &p[..]),
            };
            if let Some(p) = planned
                && p.len() == m
            {
                planned_wire[i * m..(i + 1) * m].copy_from_slice(p);
                match behind_evidence(&sent_wire, m, i, p) {
                    Some(true) => behind_seen += 1,
                    Some(false) => behind_seen = 0,
                    None => {}
                }
            }
            if i + 1 == n {
                // The last sample is not answered: the session ends with it and the controller
                // holds the last reference anyway, while a reply it never reads would wait in
                // its socket for the next session's first cycle, a reply behind from then on.
                break Ok(());
            }
            if behind_seen >= 2 {
                behind_seen = 0;
                log.resynced += 1;
                continue;
            }
            // Fallen behind (this thread was descheduled): a newer message is waiting. Answer
            // only that one; two replies in one cycle would queue up as lag.
            match self.link.recv(How::Queued, Duration::ZERO) {
                Ok(Some(newer)) => {
                    log.unanswered += 1;
                    message = Some(newer);
                    continue;
                }
                Ok(None) => {}
                Err(e) => break Err(io_failed(e)),
            }
            next_ref.set_for_reply(columns, i, ts);
            for (k, (x, s)) in next_ref.position.iter().zip(scale).enumerate() {
                sent_wire[i * m + k] = x * s;
            }
            std::mem::swap(&mut last_sent, &mut next_ref);
            any_sent = true;
            let sent_at = match self.reply(peer, &mut reply, &last_sent, scale) {
                Ok(t) => t,
                Err(e) => break Err(io_failed(e)),
            };
            log.replies.push(sent_at.saturating_sub(msg.at).as_secs_f64());
            if let Err(e) = self.drain_sensor(&mut log.sensor, &mut sensor_scratch) {
                break Err(e);
            }
            // The controller sends a cycle's message after reading the replies: the next one
            // already here means this reply was too late for its cycle.
            match self.link.recv(How::Queued, Duration::ZERO) {
                Ok(Some(next)) => {
                    if next.from == peer && next.view.seq() as usize == i + 1 {
                        held_at.push(i + 1);
                    }
                    message = Some(next);
                }
                Ok(None) => {}
                Err(e) => break Err(io_failed(e)),
            }
        };
        if let Err(e) = outcome {
            // Stop streaming: one last reply that holds the last commanded position, then
            // silence (the controller ends EGM on its own timeout). Never a jump: a trial
            // refused at its first message was never answered and gets no reply at all.
            if any_sent {
                let hold = Reference::hold(last_sent.position.clone());
                let _ = self.reply(peer, &mut reply, &hold, scale);
            }
            return Err(e);
        }
        // The sensor stream lags the feedback by up to a cycle or two: collect its tail over
        // three cycles (a fixed number of waits, so a replay makes the same reads).
        for _ in 0..6 {
            self.link.transport.sleep(crate::timing::secs(ts / 2.0));
            self.drain_sensor(&mut log.sensor, &mut sensor_scratch)?;
        }
        let rejected = self.link.rejected - rejected_before;
        let foreign = self.link.foreign - foreign_before;
        let mut data = self.assemble(log, rejected, foreign, version, ts)?;
        let (applied, off) = applied_columns(columns, &planned_wire, &sent_wire, scale);
        data.diagnostics.insert("egm_off_command_samples".into(), off as f64);
        data.diagnostics.insert("egm_held_cycles".into(), held_at.len() as f64);
        // A held cycle kicks the robot when the reply it repeated carried a speed (a step).
        let kicks = held_at
            .iter()
            .filter(|&&j| j >= 2 && columns.iter().any(|c| c[j - 1] != c[j - 2]))
            .count();
        data.diagnostics
            .insert(ilc_core::DISTURBED_SAMPLES.into(), (off + kicks) as f64);
        if off > 0 {
            let mut input = cmd.input.clone();
            for (name, (applied, sent)) in names.iter().zip(applied.iter().zip(columns)) {
                if let Ok(u) = input.get_mut(name) {
                    for ((u, a), c) in u.iter_mut().zip(applied).zip(sent.iter()) {
                        *u += a - c;
                    }
                }
            }
            data.applied_input = Some(input);
        }
        Ok(data)
    }
}

/// What the controller applied per sample, per played column (SI), from the references it
/// reported using (`planned`): the reply sent at sample `j − d` carried the command of sample
/// `j − d + 1` (exactly, so in step, `d = 1`, it is the command itself); a value no recent reply
/// carried is read as reported. A sample without a report counts as commanded. Also returns
/// how many samples differ from the command.
fn applied_columns(columns: &[&[f64]], planned: &[f64], sent: &[f64], scale: &[f64]) -> (Vec<Vec<f64>>, usize) {
    let m = columns.len();
    let n = columns.first().map_or(0, |c| c.len());
    let mut applied: Vec<Vec<f64>> = columns.iter().map(|c| c.to_vec()).collect();
    let mut off = 0;
    for j in 1..n {
        let Some(p) = wire_row(planned, m, j) else {
            continue;
        };
        if wire_row(sent, m, j - 1) == Some(p) {
            continue;
        }
        let carried = (2..=5.min(j)).find(|&d| wire_row(sent, m, j - d) == Some(p));
        for k in 0..m {
            applied[k][j] = match carried {
                Some(d) => columns[k][j - d + 1],
                None => p[k] / scale[k],
            };
        }
        off += usize::from((0..m).any(|k| applied[k][j] != columns[k][j]));
    }
    (applied, off)
}

/// Why the robot is not where the trial starts. Feedback that matches the rest position when
/// read in SI units instead of degrees and millimetres is RobotWare older than 6.07.01.
fn start_refusal(position: &[f64], rest: &[f64], scale: &[f64], deviation: f64, allowed: f64) -> String {
    let unscaled: Vec<f64> = position.iter().zip(scale).map(|(p, s)| p * s).collect();
    let old_units = scale.iter().any(|s| *s != 1.0) && max_deviation(&unscaled, rest) <= allowed;
    if old_units {
        format!(
            "the feedback {unscaled:?} matches the trial's rest position {rest:?} only when read in radians and metres, \
             not degrees and millimetres: RobotWare older than 6.07.01 uses other EGM units and is not supported \
             (update the controller to RobotWare 6.07.01 or later)"
        )
    } else {
        format!(
            "feedback {position:?} is {deviation:.6} from the trial's rest position {rest:?} (limit {allowed}): refusing to jump"
        )
    }
}

impl EgmPlant {
    /// Turns the log into measurements: lost samples interpolated (they are few and in short
    /// runs, by the limits), the sensor aligned to the feedback time stamps.
    fn assemble(
        &self,
        log: Log,
        rejected: usize,
        foreign: usize,
        version: RobotWare,
        ts: f64,
    ) -> Result<TrialData, PlantError> {
        let n = log.n;
        let Log { mut cols, known, .. } = log;
        for col in cols.iter_mut() {
            fill_gaps(col, &known);
        }
        let times = cols.pop().unwrap_or_default();
        let specs = self.describe().measured;
        let mut channels: Vec<Channel> = Vec::with_capacity(specs.len());
        for (spec, col) in specs.iter().zip(cols) {
            channels.push(Channel::new(spec.name.clone(), spec.unit.clone(), col));
        }
        let mut sensor_missing = 0;
        if let Some(s) = &self.cfg.sensor {
            let order = sorted_samples(&log.sensor);
            // At the samples whose feedback arrived, the sensor at their time stamp; across lost
            // feedback, interpolated like the feedback itself (its time is not known).
            sensor_missing = known
                .iter()
                .filter(|&&i| locate(&log.sensor, &order, times[i], s.max_gap_s).is_none())
                .count();
            for (k, spec) in s.channels.iter().enumerate() {
                let mut values = vec![f64::NAN; n];
                for &i in &known {
                    values[i] = align(&log.sensor, &order, times[i], k, s.max_gap_s);
                }
                fill_gaps(&mut values, &known);
                channels.push(Channel::new(spec.name.clone(), spec.unit.clone(), values));
            }
        }
        channels.push(Channel::new("egm_time", "s", times));
        let stats = CycleStats::new(&log.periods, &log.replies, ts);
        let mut diagnostics = BTreeMap::new();
        for (k, v) in [
            ("egm_robotware", f64::from(version.major())),
            ("egm_lost", log.lost as f64),
            ("egm_late_or_duplicate", log.late as f64),
            ("egm_unanswered", log.unanswered as f64),
            ("egm_resynced", log.resynced as f64),
            ("egm_version_conflicts", log.conflicts as f64),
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
            ("egm_reply_p999_ms", stats.reply_p999_ms),
            ("sensor_missing_samples", sensor_missing as f64),
            ("sensor_rejected", log.sensor.rejected as f64),
        ] {
            diagnostics.insert(k.to_owned(), v);
        }
        let mut data = TrialData::new(Signals::new(ts, channels)?, None);
        data.diagnostics = diagnostics;
        Ok(data)
    }
}

/// The sensor samples' indices sorted by time, one per time stamp (later duplicates dropped).
fn sorted_samples(log: &SensorLog) -> Vec<usize> {
    let mut order: Vec<usize> = (0..log.times.len()).collect();
    // Ties broken by arrival, in place: the stable order without a stable sort's scratch memory.
    order.sort_unstable_by(|&a, &b| log.times[a].total_cmp(&log.times[b]).then(a.cmp(&b)));
    order.dedup_by(|a, b| log.times[*a] == log.times[*b]);
    order
}

/// The sensor samples bracketing time `t` (positions in `order`, sorted by time), when they
/// are at most `max_gap` apart.
fn locate(log: &SensorLog, order: &[usize], t: f64, max_gap: f64) -> Option<(usize, usize)> {
    if !t.is_finite() {
        return None;
    }
    let time = |j: usize| log.times[order[j]];
    let after = order.partition_point(|&s| log.times[s] < t);
    if after < order.len() && time(after) == t {
        return Some((after, after));
    }
    if after == 0 || after == order.len() {
        return None;
    }
    (time(after) - time(after - 1) <= max_gap).then_some((after - 1, after))
}

/// Value `k` of the sensor at time `t`: linear between the bracketing samples, NaN when none.
fn align(log: &SensorLog, order: &[usize], t: f64, k: usize, max_gap: f64) -> f64 {
    let (time, value) = (|j: usize| log.times[order[j]], |j: usize| log.value(order[j], k));
    match locate(log, order, t, max_gap) {
        Some((a, b)) if a == b => value(a),
        Some((a, b)) => {
            let f = (t - time(a)) / (time(b) - time(a));
            value(a) + f * (value(b) - value(a))
        }
        None => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One axis, commands 0, 1, 1, 2, 3, 3, 4; the reply sent at sample `i` carries the command
    /// of `i + 1` (wire scale 10). The controller: in step, then a reply behind from sample 4.
    #[test]
    fn the_applied_reference_and_the_evidence_of_lag_read_off_planned() {
        let cmd = [0.0, 1.0, 1.0, 2.0, 3.0, 3.0, 4.0];
        let sent: Vec<f64> = (0..7)
            .map(|i| if i < 6 { cmd[i + 1] * 10.0 } else { f64::NAN })
            .collect();
        let planned = [f64::NAN, 10.0, 10.0, 20.0, 20.0, 30.0, 30.0];
        let (applied, off) = applied_columns(&[&cmd], &planned, &sent, &[10.0]);
        assert_eq!(applied[0], vec![0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0]);
        assert_eq!(off, 2, "samples 4 and 6 played the previous command");
        // Sample 3: the last two replies differ and the controller used the last: in step.
        assert_eq!(behind_evidence(&sent, 1, 3, &[20.0]), Some(false));
        // Sample 2: the last two replies are equal, nothing to tell.
        assert_eq!(behind_evidence(&sent, 1, 2, &[10.0]), None);
        // Samples 4 and 6: an older reply than the last.
        assert_eq!(behind_evidence(&sent, 1, 4, &[20.0]), Some(true));
        assert_eq!(behind_evidence(&sent, 1, 6, &[30.0]), Some(true));
        // A skipped reply (NaN) before the sample: the older one is right, nothing to tell.
        let mut skipped = sent.clone();
        skipped[5] = f64::NAN;
        assert_eq!(behind_evidence(&skipped, 1, 6, &[30.0]), None);
        // A value no recent reply carried is read as reported.
        let (odd, off) = applied_columns(&[&cmd], &[f64::NAN, 10.0, 10.0, 25.0, 30.0, 30.0, 40.0], &sent, &[10.0]);
        assert_eq!((odd[0][3], off), (2.5, 1));
    }

    #[test]
    fn sensor_alignment_interpolates_within_the_gap_only() {
        let log = SensorLog {
            width: 1,
            times: vec![0.1, 0.0, 0.004, 0.004],
            values: vec![5.0, 0.0, 4.0, 9.0],
            rejected: 0,
        };
        let s = sorted_samples(&log);
        assert_eq!(s, vec![1, 2, 0], "sorted by time, the later duplicate dropped");
        assert_eq!(align(&log, &s, 0.004, 0, 0.01), 4.0);
        assert!((align(&log, &s, 0.001, 0, 0.01) - 1.0).abs() < 1e-12);
        assert!(align(&log, &s, 0.05, 0, 0.01).is_nan());
        assert!(align(&log, &s, -0.001, 0, 0.01).is_nan());
        assert!(align(&log, &s, f64::NAN, 0, 0.01).is_nan());
    }
}
