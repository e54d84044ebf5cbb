//! The controller's side of EGM as a model: the position loop
//! `speed = k (pos_ref − pos) + speed_ref`, low-passed, integrated into the reference of the
//! robot's own servos, around any [`StreamingPlant`].
//!
//! The same cycle code serves the simulated controller behind UDP ([`crate::SimController`])
//! and the in-process [`Plant`] that a run over the network is compared with.

use crate::units::{AxisKind, MM_PER_M};
use ilc_core::{
    ChannelSpec, InjectionPoint, Plant, PlantError, PlantInfo, Signals, StreamingPlant, TrialCommand, TrialData,
};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Parameters of the EGM position loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopLaw {
    /// k, 1/s (ABB's default 5).
    pub gain_per_s: f64,
    /// Cutoff of the first-order low-pass on the commanded speed, Hz (≈ 20).
    pub lowpass_hz: f64,
}

impl Default for LoopLaw {
    fn default() -> Self {
        Self {
            gain_per_s: 5.0,
            lowpass_hz: 20.0,
        }
    }
}

/// Which plant channels the controller reports as EGM feedback.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedbackMap {
    /// Measured channels reported as `feedBack.joints`, with their axis kind.
    pub joints: Vec<(String, AxisKind)>,
    /// Measured channels reported as `feedBack.cartesian.pos` (the controller's own forward
    /// kinematics of its joints), m.
    pub pose: [String; 3],
    /// Measured channels streamed by the external sensor (accelerometer, gauges).
    pub sensors: Vec<String>,
}

/// One cycle's feedback, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Feedback {
    /// Joint positions.
    pub joints: Vec<f64>,
    /// Tool position, m.
    pub pose: [f64; 3],
    /// External sensor values.
    pub sensors: Vec<f64>,
}

/// The reference a sensor sends for the next cycle: position and speed, SI units, in the order
/// of the played channels.
#[derive(Debug, Clone, PartialEq)]
pub struct Reference {
    /// Position.
    pub position: Vec<f64>,
    /// Speed, per s.
    pub speed: Vec<f64>,
}

impl Reference {
    /// What the adapter sends in reply to sample `i` of a trial playing `columns`: the next
    /// sample and the speed towards it, or, after the last sample, the last with zero speed
    /// (hold).
    pub fn for_reply(columns: &[&[f64]], i: usize, ts: f64) -> Self {
        let mut r = Self::hold(vec![0.0; columns.len()]);
        r.set_for_reply(columns, i, ts);
        r
    }

    /// [`Reference::for_reply`] written into `self` (the cycle's reference, without
    /// allocating).
    pub fn set_for_reply(&mut self, columns: &[&[f64]], i: usize, ts: f64) {
        let n = columns.first().map_or(0, |c| c.len());
        self.position.clear();
        self.speed.clear();
        for c in columns {
            if i + 1 < n {
                self.position.push(c[i + 1]);
                self.speed.push((c[i + 1] - c[i]) / ts);
            } else {
                self.position.push(c[n - 1]);
                self.speed.push(0.0);
            }
        }
    }

    /// Stand still at `position`.
    pub fn hold(position: Vec<f64>) -> Self {
        let speed = vec![0.0; position.len()];
        Self { position, speed }
    }

    /// The same reference after a trip over the wire (SI → degrees / mm → SI), so an in-process
    /// run sees the very values a networked one does.
    pub fn through_wire(&self, wire_per_si: &[f64]) -> Self {
        let trip = |v: &[f64]| v.iter().zip(wire_per_si).map(|(x, s)| (x * s) / s).collect();
        Self {
            position: trip(&self.position),
            speed: trip(&self.speed),
        }
    }
}

struct Running {
    injection: InjectionPoint,
    servo: Vec<f64>,
    speed: Vec<f64>,
    reference: Reference,
    feedback: Feedback,
    cycles: usize,
    played: usize,
}

/// The EGM position loop around a [`StreamingPlant`] (module docs).
pub struct ControllerModel<P> {
    plant: P,
    law: LoopLaw,
    map: FeedbackMap,
    index: FeedbackIndex,
    motor_reference: Option<Signals>,
    running: Option<Running>,
    /// The plant's sample time, s, and the low-pass pole `e^{−2π f_c Ts}` (fixed per plant:
    /// computed once, not every cycle).
    ts: f64,
    lowpass_pole: f64,
}

struct FeedbackIndex {
    joints: Vec<usize>,
    pose: [usize; 3],
    sensors: Vec<usize>,
}

impl<P: StreamingPlant> ControllerModel<P> {
    /// The loop `law` around `plant`, reporting the channels of `map` (each must be a measured
    /// channel of the plant).
    pub fn new(plant: P, law: LoopLaw, map: FeedbackMap) -> Result<Self, PlantError> {
        if !(law.gain_per_s.is_finite() && law.gain_per_s >= 0.0 && law.lowpass_hz.is_finite() && law.lowpass_hz > 0.0)
        {
            return Err(PlantError::Failed(format!(
                "EGM loop: gain must be ≥ 0 and the low-pass cutoff positive, got {law:?}"
            )));
        }
        let info = plant.describe();
        let (measured, ts) = (info.measured, info.sample_time_s);
        let find = |name: &str| {
            measured
                .iter()
                .position(|c| c.name == name)
                .ok_or_else(|| PlantError::Failed(format!("the plant measures no channel `{name}` for EGM feedback")))
        };
        let index = FeedbackIndex {
            joints: map.joints.iter().map(|(n, _)| find(n)).collect::<Result<_, _>>()?,
            pose: [find(&map.pose[0])?, find(&map.pose[1])?, find(&map.pose[2])?],
            sensors: map.sensors.iter().map(|n| find(n)).collect::<Result<_, _>>()?,
        };
        Ok(Self {
            plant,
            law,
            map,
            index,
            motor_reference: None,
            running: None,
            ts,
            lowpass_pole: (-2.0 * PI * law.lowpass_hz * ts).exp(),
        })
    }

    /// The motor references `rm` the input is added to at the motor-reference injection point
    /// (for the in-process [`Plant`]).
    pub fn with_motor_reference(mut self, rm: Signals) -> Self {
        self.motor_reference = Some(rm);
        self
    }

    /// The plant inside.
    pub fn plant(&self) -> &P {
        &self.plant
    }

    /// The feedback channels.
    pub fn map(&self) -> &FeedbackMap {
        &self.map
    }

    /// Sample time, s.
    pub fn sample_time_s(&self) -> f64 {
        self.ts
    }

    /// Wire units per SI unit of each played channel at `injection` (degrees or mm).
    pub fn wire_scale(&self, injection: InjectionPoint) -> Vec<f64> {
        match injection {
            InjectionPoint::MotorReference => self.map.joints.iter().map(|(_, k)| k.wire_per_si()).collect(),
            InjectionPoint::ToolReference => vec![MM_PER_M; 3],
        }
    }

    fn feedback(&self, row: &[f64]) -> Feedback {
        Feedback {
            joints: self.index.joints.iter().map(|&i| row[i]).collect(),
            pose: self.index.pose.map(|i| row[i]),
            sensors: self.index.sensors.iter().map(|&i| row[i]).collect(),
        }
    }

    fn position(fb: &Feedback, injection: InjectionPoint) -> Vec<f64> {
        match injection {
            InjectionPoint::MotorReference => fb.joints.clone(),
            InjectionPoint::ToolReference => fb.pose.to_vec(),
        }
    }

    /// Starts a session of at most `cycles` cycles (trial `iteration` of the plant) with the
    /// robot at rest at `start` (played units); returns the feedback of cycle 0.
    pub fn begin(
        &mut self,
        iteration: usize,
        injection: InjectionPoint,
        start: &[f64],
        cycles: usize,
    ) -> Result<Feedback, PlantError> {
        self.running = None;
        self.plant.begin(iteration, injection, start, cycles)?;
        let row = self.plant.step(start)?;
        let feedback = self.feedback(&row);
        self.running = Some(Running {
            injection,
            servo: start.to_vec(),
            speed: vec![0.0; start.len()],
            reference: Reference::hold(start.to_vec()),
            feedback: feedback.clone(),
            cycles,
            played: 1,
        });
        Ok(feedback)
    }

    /// Cycles played so far in this session.
    pub fn played(&self) -> usize {
        self.running.as_ref().map_or(0, |r| r.played)
    }

    /// Advances one cycle with the sensor's reference, or the last one when `None` (its reply
    /// was lost); returns the new cycle's feedback, `None` when the session is over.
    pub fn advance(&mut self, reference: Option<Reference>) -> Result<Option<Feedback>, PlantError> {
        let (ts, a, k) = (self.ts, self.lowpass_pole, self.law.gain_per_s);
        let run = self
            .running
            .as_mut()
            .ok_or_else(|| PlantError::Failed("no EGM session in progress".into()))?;
        if run.played >= run.cycles {
            return Ok(None);
        }
        if let Some(r) = reference {
            if r.position.len() != run.servo.len() || r.speed.len() != run.servo.len() {
                return Err(PlantError::Failed(format!(
                    "a reference of {} values for {} axes",
                    r.position.len(),
                    run.servo.len()
                )));
            }
            run.reference = r;
        }
        let pos = Self::position(&run.feedback, run.injection);
        let r = &run.reference;
        for ((((servo, v), p), target), feed) in run
            .servo
            .iter_mut()
            .zip(&mut run.speed)
            .zip(&pos)
            .zip(&r.position)
            .zip(&r.speed)
        {
            let command = k * (target - p) + feed;
            *v = a * *v + (1.0 - a) * command;
            *servo += ts * *v;
        }
        let servo = run.servo.clone();
        let row = self.plant.step(&servo)?;
        let fb = self.feedback(&row);
        let run = self.running.as_mut().expect("checked above");
        run.feedback = fb.clone();
        run.played += 1;
        Ok(Some(fb))
    }

    /// Ends the session: everything the plant measured and its truth, for the cycles played.
    pub fn finish(&mut self) -> Result<TrialData, PlantError> {
        self.running = None;
        self.plant.finish()
    }
}

impl<P: StreamingPlant> Plant for ControllerModel<P> {
    fn describe(&self) -> PlantInfo {
        let mut info = self.plant.describe();
        info.name = format!("{} behind EGM (model)", info.name);
        info
    }

    /// One trial as a networked one runs, without the network: the sensor's replies are the
    /// adapter's ([`Reference::for_reply`], through the wire units), none lost.
    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        let play = cmd.play(self.motor_reference.as_ref())?;
        let names: Vec<String> = self
            .plant
            .play_channels(cmd.injection)?
            .into_iter()
            .map(|c: ChannelSpec| c.name)
            .collect();
        let columns: Vec<&[f64]> = names.iter().map(|n| play.get(n)).collect::<Result<_, _>>()?;
        let start = cmd.rest(self.motor_reference.as_ref(), &names)?;
        let n = play.len();
        let ts = self.sample_time_s();
        let scale = self.wire_scale(cmd.injection);
        self.begin(cmd.iteration, cmd.injection, &start, n)?;
        for i in 0..n - 1 {
            let r = Reference::for_reply(&columns, i, ts).through_wire(&scale);
            self.advance(Some(r))?;
        }
        self.finish()
    }
}
