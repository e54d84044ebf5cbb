//! One file for both sides of the EGM link (`egm.toml`): what the adapter listens on and
//! expects, the controller's EGM position loop that the design model and the simulated
//! controller assume, and the RAPID program and UDP device that make the controller run one
//! trial per EGM session ([`EgmSetup::rapid`], [`EgmSetup::sio_cfg`]).
//!
//! The RAPID module is written from the instruction descriptions of ABB's EGM application
//! manual; it has not been loaded on a controller by this project (see the README's bring-up).

use crate::controller::LoopLaw;
use crate::plant::EgmConfig;
use crate::version::VersionSetting;
use ilc_core::config::{ConfigError, read_toml};
use serde::{Deserialize, Serialize};
use std::net::{IpAddr, SocketAddr};
use std::path::Path;

/// How the controller streams a trial: the experiment's injection point decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RapidMode {
    /// `EGMRunPose`: the tool position (cases 2 and 3).
    Pose,
    /// `EGMRunJoint`: the joints (case 1).
    Joint,
}

/// The controller's program and device (`[rapid]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RapidSetup {
    /// Name of the UDPUC transmission protocol (the controller's UDP device).
    #[serde(default = "default_device")]
    pub device: String,
    /// The PC's address as the controller reaches it: the device's remote address.
    pub pc_address: IpAddr,
    /// Pause between sessions, s: the PC's learning update must fit in it.
    pub pause_s: f64,
    /// EGM ramp-in time, s (`\RampInTime`).
    #[serde(default = "default_ramp_in")]
    pub ramp_in_s: f64,
    /// Largest speed correction EGM may command, mm/s or deg/s (`\MaxSpeedDeviation`).
    pub max_speed_deviation: f64,
    /// Largest position correction, mm or deg (`\MaxPosDeviation`).
    pub max_pos_deviation: f64,
    /// Tool data the trial runs with.
    #[serde(default = "default_tool")]
    pub tool: String,
    /// Work object the path is given in.
    #[serde(default = "default_wobj")]
    pub wobj: String,
    /// Tool orientation at the start (pose mode), quaternion `[q1, q2, q3, q4]` in the work
    /// object: EGM holds it through the trial.
    #[serde(default = "default_orientation")]
    pub orientation: [f64; 4],
}

fn default_device() -> String {
    "UCdevice".into()
}
fn default_ramp_in() -> f64 {
    0.05
}
fn default_tool() -> String {
    "tool0".into()
}
fn default_wobj() -> String {
    "wobj0".into()
}
fn default_orientation() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}
fn default_sample_time() -> f64 {
    0.004
}

/// Link limits that override the robot's adapter defaults (`[link]`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkSetup {
    /// How long a trial waits for the controller to start a session, s.
    pub start_timeout_s: Option<f64>,
    /// Silence after which the link counts as lost, s.
    pub link_timeout_s: Option<f64>,
    /// Lost messages a trial tolerates in all.
    pub max_lost: Option<usize>,
    /// Lost messages in a row a trial tolerates.
    pub max_consecutive_lost: Option<usize>,
    /// `SCHED_FIFO` priority of the PC's EGM cycle, 1–99; 0: normal priority (the default).
    pub realtime_priority: Option<u8>,
}

/// Both sides of one lab's EGM link (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EgmSetup {
    /// The controller's message set: `"6"`, `"7"` or `"auto"`.
    #[serde(default)]
    pub robotware: VersionSetting,
    /// Where the adapter listens for EGM (`IP:PORT` on the PC).
    pub bind: String,
    /// The controller's address (`IP`, or `IP:PORT`): only it may start a session.
    pub controller: String,
    /// Where the adapter receives the external sensor stream, if the robot has one.
    #[serde(default)]
    pub sensor_bind: Option<String>,
    /// The EGM cycle, s: a multiple of 4 ms (`\SampleRate`).
    #[serde(default = "default_sample_time")]
    pub sample_time_s: f64,
    /// The controller's position loop `speed = K (pos_ref − pos) + speed_ref`, low-passed:
    /// K is `\PosCorrGain`, the cutoff `\LpFilter`. The simulated controller and the design
    /// model of the EGM loop use these same values.
    #[serde(rename = "loop")]
    pub loop_law: LoopLaw,
    /// The controller's program and UDP device.
    pub rapid: RapidSetup,
    /// Link limits (the robot's defaults where absent).
    #[serde(default)]
    pub link: LinkSetup,
}

fn rapid_identifier(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_alphabetic())
        && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
        && s.len() <= 32
}

impl EgmSetup {
    /// Reads and checks an `egm.toml`; errors name the file and the field.
    pub fn load(file: &Path) -> Result<Self, ConfigError> {
        let s: Self = read_toml(file)?;
        s.validate(file)?;
        Ok(s)
    }

    /// Checks every value against what the controller and the adapter accept.
    pub fn validate(&self, file: &Path) -> Result<(), ConfigError> {
        let bad = |field: &str, reason: String| Err(ConfigError::new(file, field, reason));
        if self.bind.parse::<SocketAddr>().is_err() {
            return bad("bind", format!("`{}` is not IP:PORT", self.bind));
        }
        if crate::socket::Peer::parse(&self.controller).is_none() {
            return bad("controller", format!("`{}` is neither IP nor IP:PORT", self.controller));
        }
        if let Some(b) = &self.sensor_bind
            && b.parse::<SocketAddr>().is_err()
        {
            return bad("sensor_bind", format!("`{b}` is not IP:PORT"));
        }
        let ms = self.sample_time_s * 1e3;
        if !(ms.is_finite() && ms >= 4.0 && (ms / 4.0 - (ms / 4.0).round()).abs() < 1e-9) {
            return bad(
                "sample_time_s",
                format!(
                    "{} s: EGM runs at multiples of 4 ms (0.004, 0.008, ...)",
                    self.sample_time_s
                ),
            );
        }
        for (field, v) in [
            ("rapid.pause_s", self.rapid.pause_s),
            ("rapid.ramp_in_s", self.rapid.ramp_in_s),
        ]
        .into_iter()
        .chain(self.link.start_timeout_s.map(|v| ("link.start_timeout_s", v)))
        .chain(self.link.link_timeout_s.map(|v| ("link.link_timeout_s", v)))
        {
            if v > crate::timing::MAX_WAIT_S {
                return bad(field, format!("{v} s is more than {} s", crate::timing::MAX_WAIT_S));
            }
        }
        for (field, v) in [
            ("loop.gain_per_s", self.loop_law.gain_per_s),
            ("loop.lowpass_hz", self.loop_law.lowpass_hz),
            ("rapid.pause_s", self.rapid.pause_s),
            ("rapid.max_speed_deviation", self.rapid.max_speed_deviation),
            ("rapid.max_pos_deviation", self.rapid.max_pos_deviation),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("must be positive, is {v}"));
            }
        }
        if !(self.rapid.ramp_in_s.is_finite() && self.rapid.ramp_in_s >= 0.0) {
            return bad("rapid.ramp_in_s", format!("must be ≥ 0, is {}", self.rapid.ramp_in_s));
        }
        let nyquist = 0.5 / self.sample_time_s;
        if self.loop_law.lowpass_hz >= nyquist {
            return bad(
                "loop.lowpass_hz",
                format!(
                    "{} Hz is at or above the cycle's Nyquist frequency {nyquist} Hz",
                    self.loop_law.lowpass_hz
                ),
            );
        }
        for (field, name) in [
            ("rapid.device", &self.rapid.device),
            ("rapid.tool", &self.rapid.tool),
            ("rapid.wobj", &self.rapid.wobj),
        ] {
            if !rapid_identifier(name) {
                return bad(
                    field,
                    format!("`{name}` is not a RAPID name (a letter, then letters, digits or _; at most 32)"),
                );
            }
        }
        let q = self.rapid.orientation;
        let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm - 1.0).abs().lt(&1e-6) {
            return bad(
                "rapid.orientation",
                format!("{q:?} is not a unit quaternion (norm {norm})"),
            );
        }
        let link = [
            ("link.start_timeout_s", self.link.start_timeout_s),
            ("link.link_timeout_s", self.link.link_timeout_s),
        ];
        for (field, v) in link {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return bad(field, format!("must be positive, is {v}"));
            }
        }
        if let Some(p) = self.link.realtime_priority
            && p > 99
        {
            return bad(
                "link.realtime_priority",
                format!("{p}: SCHED_FIFO priorities are 1 to 99 (0: none)"),
            );
        }
        Ok(())
    }

    /// The adapter's settings `cfg` (a robot's defaults) with this file's link: where to
    /// listen, who the controller is, its version, the cycle and the link limits.
    pub fn apply(&self, cfg: &mut EgmConfig) {
        cfg.bind = self.bind.clone();
        cfg.controller = self.controller.clone();
        cfg.robotware = self.robotware;
        cfg.sample_time_s = self.sample_time_s;
        if let (Some(s), Some(b)) = (cfg.sensor.as_mut(), &self.sensor_bind) {
            s.bind = b.clone();
        }
        if self.sensor_bind.is_none() {
            cfg.sensor = None;
        }
        let l = &self.link;
        cfg.start_timeout_s = l.start_timeout_s.unwrap_or(cfg.start_timeout_s);
        cfg.link_timeout_s = l.link_timeout_s.unwrap_or(cfg.link_timeout_s);
        cfg.max_lost = l.max_lost.unwrap_or(cfg.max_lost);
        cfg.max_consecutive_lost = l.max_consecutive_lost.unwrap_or(cfg.max_consecutive_lost);
        cfg.realtime_priority = l.realtime_priority.unwrap_or(cfg.realtime_priority);
    }

    /// The RAPID module `ILC_EGM` that runs one trial of `samples` cycles per EGM session from
    /// rest at `start` (pose mode: the tool position in the work object, m; joint mode: joints
    /// 1, 2, … of the robot, rad), forever, with this file's loop and pause.
    pub fn rapid(&self, mode: RapidMode, start: &[f64], samples: usize, source: &str) -> Result<String, String> {
        let r = &self.rapid;
        let ok = match mode {
            RapidMode::Pose => start.len() == 3,
            RapidMode::Joint => (1..=6).contains(&start.len()),
        };
        if !ok || start.iter().any(|v| !v.is_finite()) {
            return Err(format!(
                "a start position of {} values {start:?}: pose mode needs x, y, z; joint mode 1 to 6 joints",
                start.len()
            ));
        }
        if samples < 2 {
            return Err(format!("a trial of {samples} samples"));
        }
        let num = |v: f64| {
            let s = format!("{v:.6}");
            let s = s.trim_end_matches('0').trim_end_matches('.').to_owned();
            if s == "-0" { "0".to_owned() } else { s }
        };
        let (tool, wobj) = (&r.tool, &r.wobj);
        let q = r.orientation.map(num);
        // The lines that differ between EGMRunPose and EGMRunJoint.
        let (start_decl, move_to, setup, act, band, run) = match mode {
            RapidMode::Pose => {
                let p: Vec<String> = start.iter().map(|v| num(v * 1e3)).collect();
                (
                    format!(
                        "    ! Where each trial starts: the path's first point, mm, in {wobj}.\n    CONST robtarget ILC_START := [[{}, {}, {}], [{}, {}, {}, {}], [0, 0, 0, 0], [9E9, 9E9, 9E9, 9E9, 9E9, 9E9]];",
                        p[0], p[1], p[2], q[0], q[1], q[2], q[3]
                    ),
                    "MoveL",
                    "Pose",
                    format!(
                        "EGMActPose ilc_id \\Tool:={tool} \\WObj:={wobj}, ILC_FRAME, EGM_FRAME_WOBJ, ILC_FRAME, EGM_FRAME_WOBJ"
                    ),
                    "\\x:=ILC_BAND \\y:=ILC_BAND \\z:=ILC_BAND \\rx:=ILC_BAND \\ry:=ILC_BAND \\rz:=ILC_BAND".to_owned(),
                    "EGMRunPose ilc_id, EGM_STOP_HOLD \\NoWaitCond \\x \\y \\z".to_owned(),
                )
            }
            RapidMode::Joint => {
                let mut j: Vec<String> = start.iter().map(|v| num(v.to_degrees())).collect();
                j.resize(6, "0".into());
                let joints = 1..=start.len();
                (
                    format!(
                        "    ! Where each trial starts: the joints at the path's first point, deg.\n    CONST jointtarget ILC_START := [[{}], [9E9, 9E9, 9E9, 9E9, 9E9, 9E9]];",
                        j.join(", ")
                    ),
                    "MoveAbsJ",
                    "Joint",
                    format!("EGMActJoint ilc_id \\Tool:={tool} \\WObj:={wobj}"),
                    joints
                        .clone()
                        .map(|k| format!("\\J{k}:=ILC_BAND"))
                        .collect::<Vec<_>>()
                        .join(" "),
                    format!(
                        "EGMRunJoint ilc_id, EGM_STOP_HOLD \\NoWaitCond {}",
                        joints.map(|k| format!("\\J{k}")).collect::<Vec<_>>().join(" ")
                    ),
                )
            }
        };
        let device = &r.device;
        let sample_ms = num(self.sample_time_s * 1e3);
        let lowpass = num(self.loop_law.lowpass_hz);
        let gain = num(self.loop_law.gain_per_s);
        let trial_s = num(samples as f64 * self.sample_time_s);
        let (pause, ramp_in) = (num(r.pause_s), num(r.ramp_in_s));
        let (max_pos, max_speed) = (num(r.max_pos_deviation), num(r.max_speed_deviation));
        Ok(format!(
            r#"MODULE ILC_EGM
    ! One iterative-learning trial per EGM session, for the `ilc` EGM adapter.
    ! Written by `ilc egm rapid` from {source}: change that file and
    ! write this module again rather than editing the values below, so that the
    ! PC's design model and the controller keep the same loop.
    !
    ! Each pass of main: move to the trial's start (a fine point: the
    ! adapter refuses a session that does not start at rest there), stream
    ! the trial for its length, stop and hold, then pause while the PC learns.

    ! UDPUC transmission protocol that sends to the PC (SIO.cfg).
    CONST string ILC_DEVICE := "{device}";
    ! EGM cycle, ms (\SampleRate).
    CONST num ILC_SAMPLE_MS := {sample_ms};
    ! Low-pass of the EGM position loop, Hz (\LpFilter): overrides the configuration's.
    CONST num ILC_LPFILTER_HZ := {lowpass};
    ! K of speed = K (pos_ref - pos) + speed_ref (\PosCorrGain), 1/s.
    CONST num ILC_POSCORRGAIN := {gain};
    ! The trial: {samples} cycles.
    CONST num ILC_TRIAL_S := {trial_s};
    ! Pause between sessions, s: the PC's learning update fits in it.
    CONST num ILC_PAUSE_S := {pause};
    CONST num ILC_RAMP_IN_S := {ramp_in};
    CONST num ILC_MAX_POS_DEV := {max_pos};
    CONST num ILC_MAX_SPEED_DEV := {max_speed};
    ! The session ends by EGMStop after the trial; the controller times out after 1 s of silence.
    CONST num ILC_COMM_TIMEOUT_S := 1;
    ! Convergence is never waited for (\NoWaitCond): any band will do.
    CONST egm_minmax ILC_BAND := [-1, 1];
    CONST pose ILC_FRAME := [[0, 0, 0], [1, 0, 0, 0]];
{start_decl}
    VAR egmident ilc_id;

    PROC main()
        WHILE TRUE DO
            ilc_trial;
            WaitTime ILC_PAUSE_S;
        ENDWHILE
    ENDPROC

    PROC ilc_trial()
        {move_to} ILC_START, v100, fine, {tool} \WObj:={wobj};
        EGMReset ilc_id;
        EGMGetId ilc_id;
        EGMSetupUC ROB_1, ilc_id, "default", ILC_DEVICE \{setup} \CommTimeout:=ILC_COMM_TIMEOUT_S;
        {act}
            {band}
            \LpFilter:=ILC_LPFILTER_HZ \SampleRate:=ILC_SAMPLE_MS \MaxPosDeviation:=ILC_MAX_POS_DEV \MaxSpeedDeviation:=ILC_MAX_SPEED_DEV;
        {run} \RampInTime:=ILC_RAMP_IN_S \PosCorrGain:=ILC_POSCORRGAIN;
        WaitTime ILC_TRIAL_S;
        EGMStop ilc_id, EGM_STOP_HOLD;
    ENDPROC
ENDMODULE
"#
        ))
    }

    /// The controller's UDP device (an `SIO.cfg` to load, or the three values to enter in
    /// RobotStudio: Configuration → Communication → Transmission Protocol).
    pub fn sio_cfg(&self) -> String {
        let port = self.bind.parse::<SocketAddr>().map_or(6510, |a| a.port());
        format!(
            "SIO:CFG_1.0:6:1::\n#\nCOM_TRP:\n\n      -Name \"{}\" -Type \"UDPUC\" -RemoteAdress \"{}\"\\\n      -RemotePortNumber {port}\n",
            self.rapid.device, self.rapid.pc_address
        )
    }
}
