//! One trial of the simulated Gantry-Tau, advanced a sample at a time. The batch
//! [`GantryTauSim::run_trial`] feeds it the whole commanded path after checking it once; the
//! [`StreamingPlant`] feeds it each sample as it arrives (the simulated EGM controller), checking
//! every sample on its own. Both give the same samples from the same model and noise.

use crate::{GantryTauSim, MOTOR_CHANNELS};
use ilc_core::{
    Channel, ChannelSpec, InjectionPoint, Plant, PlantError, Signals, StreamingPlant, TrialData, trial_seed,
};
use nalgebra::{Vector2, Vector3};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// Measured channels: three motor angles, the accelerometer's three axes, two gauges, `yc`.
const MEASURED_CHANNELS: usize = 11;

/// One trial in progress.
#[derive(Debug, Clone)]
pub(crate) struct TrialState {
    injection: InjectionPoint,
    samples: usize,
    /// Motor angles at rest before the trial, rad.
    start: Vector3<f64>,
    /// The non-repeatable disturbance per motor and sample, rad (drawn up front, so a trial's
    /// noise does not depend on how it is played).
    disturbance: [Vec<f64>; 3],
    /// Sensor noise per sample: accelerometer x, y, z (m/s²), gauges x, y (m), unscaled N(0, 1).
    sensor_noise: Vec<[f64; 5]>,
    /// The loop recursion's output per motor (before the delay), per fed sample, rad: the
    /// correction to the planned path (all of the reference when there is no plan).
    filtered: [Vec<f64>; 3],
    /// The loop's response to its own planned path through the controller's feedforward (no
    /// delay: the planner knows its path ahead), per fed sample, rad; empty without a plan.
    planned: [Vec<f64>; 3],
    /// The planned path's last sample, relative to `start`, rad (the feedforward's memory).
    last_planned: Vector3<f64>,
    /// True motor angles through one sample ahead of the last emitted one, rad.
    theta: [Vec<f64>; 3],
    /// Rigid tool point from the true kinematics, per computed `theta` sample, m.
    rigid: Vec<Vector3<f64>>,
    modes: Vec<Vector2<f64>>,
    /// Per emitted sample: the tool position, m.
    z: Vec<Vector3<f64>>,
    /// Per emitted sample, the measured channels in `describe()` order.
    measured: Vec<[f64; MEASURED_CHANNELS]>,
    /// Why the trial stopped early, if it did.
    stopped: Option<PlantError>,
}

fn no_trial() -> PlantError {
    PlantError::Failed("no streamed trial in progress: call begin first".into())
}

impl GantryTauSim {
    /// Motor angles (rad) of one played sample.
    fn played_motors(
        &self,
        injection: InjectionPoint,
        play: &[f64],
        sample: usize,
    ) -> Result<Vector3<f64>, PlantError> {
        if play.len() != 3 || play.iter().any(|v| !v.is_finite()) {
            return Err(PlantError::Aborted {
                sample,
                reason: format!("a played sample needs 3 finite values, got {play:?}"),
            });
        }
        let p = Vector3::new(play[0], play[1], play[2]);
        Ok(match injection {
            InjectionPoint::MotorReference => p,
            InjectionPoint::ToolReference => {
                self.nominal.inverse3(&p).map_err(|e| PlantError::Aborted {
                    sample,
                    reason: e.to_string(),
                })? / self.cfg.gear_ratio_m_per_rad
            }
        })
    }

    /// The per-sample safety of the batch check: cart strokes and link clearances.
    fn check_sample(
        &self,
        injection: InjectionPoint,
        play: &[f64],
        rm: &Vector3<f64>,
        i: usize,
    ) -> Result<(), PlantError> {
        let q = rm * self.cfg.gear_ratio_m_per_rad;
        let abort = |reason: String| PlantError::Aborted { sample: i, reason };
        for (c, [lo, hi]) in self.cfg.limits.cart_stroke.iter().enumerate() {
            if !(*lo..=*hi).contains(&q[c]) {
                return Err(abort(format!(
                    "cart {} commanded to {:.6} m, outside its stroke [{lo}, {hi}] m",
                    c + 1,
                    q[c]
                )));
            }
        }
        let tool = match injection {
            InjectionPoint::ToolReference => Vector3::new(play[0], play[1], play[2]),
            InjectionPoint::MotorReference => self.nominal.forward3(&q).map_err(|e| abort(e.to_string()))?,
        };
        self.collision
            .check(&[tool], &[q])
            .map(|_| ())
            .map_err(|(_, r)| abort(r))
    }

    /// Computes the true motor angles and rigid point of sample `k` (needs the fed sample
    /// `k − delay`).
    fn advance_theta(&self, st: &mut TrialState, k: usize) -> Result<(), PlantError> {
        let d = self.cfg.servo.delay_samples;
        let mut q = Vector3::zeros();
        for c in 0..3 {
            let rel = if k >= d { st.filtered[c][k - d] } else { 0.0 };
            let planned = st.planned[c].get(k).copied().unwrap_or(0.0);
            let theta = rel + planned + (st.start[c] + st.disturbance[c][k]);
            st.theta[c].push(theta);
            q[c] = theta;
        }
        let rigid = self
            .actual
            .forward3(&(q * self.cfg.gear_ratio_m_per_rad))
            .map_err(|e| PlantError::Aborted {
                sample: k,
                reason: e.to_string(),
            })?;
        st.rigid.push(rigid);
        Ok(())
    }
}

impl StreamingPlant for GantryTauSim {
    fn play_channels(&self, injection: InjectionPoint) -> Result<Vec<ChannelSpec>, PlantError> {
        Ok(match injection {
            InjectionPoint::ToolReference => ["x", "y", "z"].iter().map(|n| ChannelSpec::new(*n, "m")).collect(),
            InjectionPoint::MotorReference => MOTOR_CHANNELS.iter().map(|n| ChannelSpec::new(*n, "rad")).collect(),
        })
    }

    fn begin(
        &mut self,
        iteration: usize,
        injection: InjectionPoint,
        start: &[f64],
        samples: usize,
    ) -> Result<(), PlantError> {
        if self.cfg.servo.delay_samples == 0 {
            // The accelerometer at sample i needs the carts at i + 1.
            return Err(PlantError::Failed(
                "streaming needs a servo delay of at least one sample".into(),
            ));
        }
        if samples < 2 {
            return Err(PlantError::Failed(format!(
                "a trial needs at least 2 samples, got {samples}"
            )));
        }
        let start = self.played_motors(injection, start, 0)?;
        self.stream = Some(Box::new(self.start_trial(iteration, injection, start, samples)));
        Ok(())
    }

    fn step(&mut self, play: &[f64]) -> Result<Vec<f64>, PlantError> {
        let mut st = self.stream.take().ok_or_else(no_trial)?;
        if let Some(e) = &st.stopped {
            let e = e.clone();
            self.stream = Some(st);
            return Err(e);
        }
        let out = self.step_state(&mut st, play);
        if let Err(e) = &out {
            // The robot stopped: no more samples, but what was played stays for `finish`.
            st.stopped = Some(e.clone());
        }
        self.stream = Some(st);
        out
    }

    fn finish(&mut self) -> Result<TrialData, PlantError> {
        let st = self.stream.take().ok_or_else(no_trial)?;
        self.trial_data(*st)
    }
}

impl GantryTauSim {
    /// A trial at rest with the motors at `start` (rad), its noise drawn from the seed and
    /// `iteration`.
    pub(crate) fn start_trial(
        &self,
        iteration: usize,
        injection: InjectionPoint,
        start: Vector3<f64>,
        samples: usize,
    ) -> TrialState {
        let cfg = &self.cfg;
        let ts = cfg.sample_time_s;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(self.seed, iteration));
        let mut gauss = move || -> f64 { StandardNormal.sample(&mut rng) };
        // Servo loops from rest where the robot stands, plus a slow non-repeatable disturbance:
        // white noise through two first-order low-passes (a smooth drift whose acceleration is
        // negligible next to the accelerometer noise), scaled to the configured σ and started
        // in steady state by a warm-up. The draws: each motor's disturbance, then per sample
        // the accelerometer and gauge noise.
        let p = (-2.0 * PI * cfg.servo.disturbance_cutoff_hz * ts).exp();
        let gain = cfg.servo.disturbance_std_rad / ((1.0 - p).powi(2) * (1.0 + p * p) / (1.0 - p * p).powi(3)).sqrt();
        let warm_up = (5.0 / (1.0 - p)).ceil() as usize;
        let disturbance = std::array::from_fn(|_| {
            let (mut d1, mut d2) = (0.0, 0.0);
            let mut out = Vec::with_capacity(samples);
            for i in 0..warm_up + samples {
                d1 = p * d1 + gain * gauss();
                d2 = p * d2 + (1.0 - p) * d1;
                if i >= warm_up {
                    out.push(d2);
                }
            }
            out
        });
        let sensor_noise = (0..samples).map(|_| std::array::from_fn(|_| gauss())).collect();
        TrialState {
            injection,
            samples,
            start,
            disturbance,
            sensor_noise,
            filtered: std::array::from_fn(|_| Vec::with_capacity(samples)),
            planned: std::array::from_fn(|_| Vec::new()),
            last_planned: Vector3::zeros(),
            theta: std::array::from_fn(|_| Vec::with_capacity(samples)),
            rigid: Vec::with_capacity(samples),
            modes: vec![Vector2::zeros(); self.modes.len()],
            z: Vec::with_capacity(samples),
            measured: Vec::with_capacity(samples),
            stopped: None,
        }
    }

    /// The whole trial for motor references `rm` (rad per sample and motor) already checked:
    /// all samples fed to the loops, then all emitted. `planned`: the controller's own path
    /// (the motor references of the path without the ILC input), which its feedforward plays
    /// when the configuration has one (`servo.feedforward_pole`); `rm − planned` comes in
    /// through the external interface.
    pub(crate) fn play_checked(
        &self,
        iteration: usize,
        injection: InjectionPoint,
        start: Vector3<f64>,
        rm: &[Vector3<f64>],
        planned: Option<&[Vector3<f64>]>,
    ) -> Result<TrialData, PlantError> {
        let mut st = self.start_trial(iteration, injection, start, rm.len());
        for (i, r) in rm.iter().enumerate() {
            self.feed(&mut st, r, planned.map(|p| &p[i]));
        }
        for _ in rm {
            self.emit(&mut st)?;
        }
        self.trial_data(st)
    }

    /// One played sample of a streamed trial: checked, fed, and its measurement emitted.
    fn step_state(&self, st: &mut TrialState, play: &[f64]) -> Result<Vec<f64>, PlantError> {
        let i = st.measured.len();
        let n = st.samples;
        if i >= n {
            return Err(PlantError::Failed(format!("the trial was begun for {n} samples")));
        }
        let rm = self.played_motors(st.injection, play, i)?;
        self.check_sample(st.injection, play, &rm, i)?;
        // A streamed reference comes in whole through the external interface: no plan to feed
        // forward (EGM position guidance).
        self.feed(st, &rm, None);
        self.emit(st)?;
        Ok(st.measured[i].to_vec())
    }

    /// Runs the next motor references `rm` (rad) through the loops' first-order recursion:
    /// the correction `rm − planned` through the bare loop (eq. 20's `Gm` once delayed), the
    /// planned path through the loop and the feedforward of the controller's model of it.
    fn feed(&self, st: &mut TrialState, rm: &Vector3<f64>, planned: Option<&Vector3<f64>>) {
        let plan = planned.zip(self.cfg.servo.feedforward_pole);
        for c in 0..3 {
            let p = self.cfg.servo.true_poles[c];
            let correction = match plan {
                Some((n, pff)) => {
                    // The inverse of the controller's model (1 − p̂)/(1 − p̂ q⁻¹) of its loop:
                    // exact when p̂ is the true pole; a slower true loop lags by τ − τ̂.
                    let x = n[c] - st.start[c];
                    let ff = (x - pff * st.last_planned[c]) / (1.0 - pff);
                    st.last_planned[c] = x;
                    let prev = st.planned[c].last().copied().unwrap_or(0.0);
                    st.planned[c].push((1.0 - p) * ff + p * prev);
                    rm[c] - n[c]
                }
                None => rm[c] - st.start[c],
            };
            let prev = st.filtered[c].last().copied().unwrap_or(0.0);
            st.filtered[c].push((1.0 - p) * correction + p * prev);
        }
    }

    /// The next sample's tool position and measurement; needs the loops fed through the
    /// sample `delay − 1` after it (one sample ahead for the accelerometer).
    fn emit(&self, st: &mut TrialState) -> Result<(), PlantError> {
        let i = st.measured.len();
        let n = st.samples;
        while st.theta[0].len() <= (i + 1).min(n - 1) {
            let k = st.theta[0].len();
            self.advance_theta(st, k)?;
        }
        let cfg = &self.cfg;
        let ts = cfg.sample_time_s;
        let rigid_acc = if i == 0 || i + 1 == n {
            Vector3::zeros()
        } else {
            (st.rigid[i + 1] - 2.0 * st.rigid[i] + st.rigid[i - 1]) / (ts * ts)
        };
        let mut z = st.rigid[i];
        let mut zdd = rigid_acc;
        for (m, state) in self.modes.iter().zip(st.modes.iter_mut()) {
            let w = -m.gain * m.shape.dot(&rigid_acc);
            let eta_dd = w - 2.0 * m.zeta * m.omega * state.y - m.omega * m.omega * state.x;
            z += m.shape * state.x;
            zdd += m.shape * eta_dd;
            *state = m.phi * *state + m.gamma * w;
        }
        let quantum = 2.0 * PI / cfg.servo.encoder_counts_per_rev as f64;
        let theta_meas: [f64; 3] = std::array::from_fn(|c| (st.theta[c][i] / quantum).round() * quantum);
        let acc = &cfg.accelerometer;
        let noise = st.sensor_noise[i];
        let a = self.accel_rotation * (zdd + Vector3::z() * acc.gravity) + Vector3::from(acc.bias);
        let g = &cfg.gauges;
        let half = g.range_m / 2.0;
        let reading = |v: f64, c: f64, noise: f64| if (v - c).abs() <= half { v + noise } else { f64::NAN };
        let eta = cfg.gear_ratio_m_per_rad;
        let qm = Vector3::from(theta_meas) * eta;
        let yc = self.nominal.forward3(&qm).map_err(|e| PlantError::Aborted {
            sample: i,
            reason: format!("kinematic estimate: {e}"),
        })?;
        let row = [
            theta_meas[0],
            theta_meas[1],
            theta_meas[2],
            a.x + acc.noise_std * noise[0],
            a.y + acc.noise_std * noise[1],
            a.z + acc.noise_std * noise[2],
            reading(z.x, g.center[0], g.noise_std_m * noise[3]),
            reading(z.y, g.center[1], g.noise_std_m * noise[4]),
            yc.x,
            yc.y,
            yc.z,
        ];
        st.z.push(z);
        st.measured.push(row);
        Ok(())
    }

    /// The trial's signals: the measurements and the truth of every emitted sample.
    fn trial_data(&self, st: TrialState) -> Result<TrialData, PlantError> {
        let n = st.measured.len();
        let ts = self.cfg.sample_time_s;
        let names = self.describe().measured;
        let measured = names
            .iter()
            .enumerate()
            .map(|(c, spec)| {
                Channel::new(
                    spec.name.clone(),
                    spec.unit.clone(),
                    st.measured.iter().map(|row| row[c]).collect(),
                )
            })
            .collect();
        let eta = self.cfg.gear_ratio_m_per_rad;
        let mut truth: Vec<Channel> = ["x", "y", "z"]
            .iter()
            .enumerate()
            .map(|(k, nm)| Channel::new(*nm, "m", st.z.iter().map(|p| p[k]).collect()))
            .collect();
        for (c, th) in st.theta.iter().enumerate() {
            truth.push(Channel::new(
                format!("q{}", c + 1),
                "m",
                th[..n].iter().map(|v| v * eta).collect(),
            ));
        }
        for (k, nm) in ["dx", "dy", "dz"].iter().enumerate() {
            truth.push(Channel::new(
                *nm,
                "m",
                st.z.iter().zip(&st.rigid).map(|(p, r)| p[k] - r[k]).collect(),
            ));
        }
        Ok(TrialData::new(
            Signals::new(ts, measured)?,
            Some(Signals::new(ts, truth)?),
        ))
    }
}
