//! Extended Kalman filter and smoother fusing joint measurements through any robot's
//! [`Kinematics`] with a tool accelerometer.

use crate::tool_kalman::{AxisMode, ToolKalman, ToolKalmanParams};
use ilc_core::{Channel, EstimateError, Estimator, Kinematics, SignalError, Signals, TrialCommand};
use nalgebra::{DVector, Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

/// 3 task axes × `[p, v, a, η, η̇, b]`.
const N: usize = 18;
type State = SVector<f64, N>;
type Cov = SMatrix<f64, N, N>;

/// The stacked linear part of the model: transition, process noise, the accelerometer row of
/// each axis (over its 6 states), prior covariance.
#[derive(Debug, Clone, Copy)]
struct Model {
    f: Cov,
    q: Cov,
    acc_rows: [SVector<f64, 6>; 3],
    p0: Cov,
}

/// Which measured channels the EKF reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EkfChannels {
    /// One per joint of the kinematics: the channel and the factor that turns it into the
    /// kinematics' joint unit (Gantry-Tau: motor angle in rad × 0.005 m/rad = cart position).
    pub joints: Vec<(String, f64)>,
    /// Accelerometer channels along the task X, Y, Z axes (m/s²); `None` for an axis without
    /// one (or whose reading is dominated by gravity, like the Gantry-Tau's Z).
    pub accel: [Option<String>; 3],
    /// Output channel names for the tool position X, Y, Z (m).
    pub outputs: [String; 3],
}

/// Noise levels of the EKF.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EkfParams {
    /// The per-axis motion, bias and accelerometer model (as [`ToolKalman`]).
    pub axis: ToolKalmanParams,
    /// Standard deviation of a joint measurement in joint units (m or rad). It mostly stands
    /// for what the rigid model does not explain (deflection, calibration): a tuning knob.
    pub joint_std: f64,
    /// For a robot with fewer than 3 joints: how far (m) the tool may be off the set its rigid
    /// chain can reach, along the directions no joint moves it (a 1-joint arm's tip stays on
    /// its circle: the arm bends sideways, it hardly shortens). Unused with 3 or more joints.
    pub constraint_std_m: f64,
}

impl Default for EkfParams {
    fn default() -> Self {
        Self {
            axis: ToolKalmanParams::default(),
            joint_std: 1e-4,
            constraint_std_m: 1e-4,
        }
    }
}

/// Extended Kalman filter (and, by default, Rauch–Tung–Striebel smoother) for the tool position
/// of any robot with a [`Kinematics`].
///
/// States per task axis `[p, v, a, η, η̇, b]` as [`ToolKalman`] (rigid motion driven by white
/// jerk, an optional structural mode excited by the rigid acceleration, accelerometer bias).
/// Measurements: the joints, `q = IK(p)` — nonlinear, linearised at the state after that
/// sample's accelerometer update, with
/// `∂IK/∂p = J⁻¹` from [`Kinematics::jacobian`] (central finite differences of `inverse` when
/// the robot is not 3-jointed) — and the accelerometer, linear as in [`ToolKalman`]. A robot
/// with fewer than 3 joints cannot say where the tool is along the directions its joints do not
/// move it; there the rigid chain's own constraint, `p − FK(IK(p)) = 0` with
/// [`EkfParams::constraint_std_m`], is a pseudo-measurement at every sample. The prior
/// starts at `FK(q₀)`. Updates are sequential scalar Joseph-form steps with the innovation of
/// the linearised model, so the covariance stays symmetric PSD; NaN samples are skipped. The
/// smoother is exact for the linear dynamics given the filter's linearisation points.
#[derive(Debug, Clone)]
pub struct KinematicEkf<K> {
    kinematics: K,
    channels: EkfChannels,
    modes: [Option<AxisMode>; 3],
    params: EkfParams,
    smooth: bool,
    /// The discretised model for the last sample time seen (it depends on `Ts` only).
    model: Option<(f64, Model)>,
}

impl<K: Kinematics> KinematicEkf<K> {
    /// An EKF over `kinematics`; `modes[i]` is task axis i's dominant structural mode, if any.
    /// Errors if the joint channels do not match the kinematics or a noise level is not positive.
    pub fn new(
        kinematics: K,
        channels: EkfChannels,
        modes: [Option<AxisMode>; 3],
        params: EkfParams,
        smooth: bool,
    ) -> Result<Self, EstimateError> {
        if channels.joints.len() != kinematics.joint_count() {
            return Err(EstimateError::Failed(format!(
                "EKF: {} joint channels for a robot with {} joints",
                channels.joints.len(),
                kinematics.joint_count()
            )));
        }
        if let Some((name, s)) = channels.joints.iter().find(|(_, s)| !(s.is_finite() && *s != 0.0)) {
            return Err(EstimateError::Failed(format!(
                "EKF: joint `{name}` scale {s} must be finite and non-zero"
            )));
        }
        for (name, v) in [
            ("joint_std", params.joint_std),
            ("constraint_std_m", params.constraint_std_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimateError::Failed(format!(
                    "EKF parameter `{name}` = {v} must be positive"
                )));
            }
        }
        // Validates the axis parameters the same way as the linear estimator.
        ToolKalman::rigid(Vec::new(), params.axis)?;
        Ok(Self {
            kinematics,
            channels,
            modes,
            params,
            smooth,
            model: None,
        })
    }

    /// The rigid chain's Jacobian at `q`, checked to be 3 × joints.
    fn jacobian(&self, q: &DVector<f64>) -> Result<nalgebra::DMatrix<f64>, String> {
        let j = self.kinematics.jacobian(q).map_err(|e| e.to_string())?;
        if j.shape() != (3, q.len()) {
            return Err(format!(
                "the Jacobian is {} x {}, not 3 x {} (joints)",
                j.nrows(),
                j.ncols(),
                q.len()
            ));
        }
        Ok(j)
    }

    /// `∂q/∂p` at the tool point `p` (joints × 3).
    fn inverse_jacobian(&self, p: &Vector3<f64>, q: &DVector<f64>) -> Result<nalgebra::DMatrix<f64>, String> {
        let n = q.len();
        if n == 3 {
            let j = self.jacobian(q)?;
            let j3 = Matrix3::from_fn(|r, c| j[(r, c)]);
            let inv = j3.try_inverse().ok_or("singular Jacobian")?;
            return Ok(nalgebra::DMatrix::from_fn(3, 3, |r, c| inv[(r, c)]));
        }
        let h = 1e-7;
        let mut d = nalgebra::DMatrix::zeros(n, 3);
        for axis in 0..3 {
            let mut e = Vector3::zeros();
            e[axis] = h;
            let plus = self.kinematics.inverse(&(p + e)).map_err(|e| e.to_string())?;
            let minus = self.kinematics.inverse(&(p - e)).map_err(|e| e.to_string())?;
            d.set_column(axis, &((plus - minus) / (2.0 * h)));
        }
        Ok(d)
    }

    fn model(&mut self, ts: f64) -> Result<Model, EstimateError> {
        if let Some((cached, m)) = self.model
            && cached == ts
        {
            return Ok(m);
        }
        let proto = ToolKalman::rigid(Vec::new(), self.params.axis)?;
        let (mut f, mut q, mut p0) = (Cov::zeros(), Cov::zeros(), Cov::zeros());
        let mut acc_rows = [SVector::<f64, 6>::zeros(); 3];
        for (i, mode) in self.modes.iter().enumerate() {
            let m = proto.axis_model(ts, 0.0, *mode);
            m.validate()
                .map_err(|e| EstimateError::Failed(format!("EKF axis {i}: {e}")))?;
            f.fixed_view_mut::<6, 6>(6 * i, 6 * i).copy_from(&m.f);
            q.fixed_view_mut::<6, 6>(6 * i, 6 * i).copy_from(&m.q);
            p0.fixed_view_mut::<6, 6>(6 * i, 6 * i).copy_from(&m.p0);
            acc_rows[i] = m.h.row(1).transpose();
        }
        let m = Model { f, q, acc_rows, p0 };
        self.model = Some((ts, m));
        Ok(m)
    }
}

/// One scalar Joseph-form update: measurement row `h` (dense), innovation `nu`, variance `r`.
fn scalar_update(x: &mut State, p: &mut Cov, h: &State, nu: f64, r: f64) {
    let ph = *p * h;
    let s = h.dot(&ph) + r;
    let k = ph / s;
    *x += k * nu;
    // (I − k hᵀ) P (I − k hᵀ)ᵀ + r k kᵀ = P − k (Ph)ᵀ − (Ph) kᵀ + s k kᵀ.
    *p += -(k * ph.transpose()) - ph * k.transpose() + k * k.transpose() * s;
    *p = (*p + p.transpose()) * 0.5;
}

impl<K: Kinematics> Estimator for KinematicEkf<K> {
    fn name(&self) -> String {
        if self.smooth { "eks".into() } else { "ekf".into() }
    }

    fn estimate(&mut self, _cmd: &TrialCommand, measured: &Signals) -> Result<Signals, EstimateError> {
        let ts = measured.sample_time_s();
        let len = measured.len();
        let joints: Vec<(&[f64], f64)> = self
            .channels
            .joints
            .iter()
            .map(|(name, s)| measured.get(name).map(|v| (v, *s)))
            .collect::<Result<_, _>>()?;
        let acc: Vec<Option<&[f64]>> = self
            .channels
            .accel
            .iter()
            .map(|n| n.as_ref().map(|n| measured.get(n)).transpose())
            .collect::<Result<_, _>>()?;
        let failed = |k: usize, why: String| EstimateError::Failed(format!("EKF sample {k}: {why}"));
        let q_at = |k: usize| DVector::from_iterator(joints.len(), joints.iter().map(|(v, s)| v[k] * s));

        let Model { f, q: qn, acc_rows, p0 } = self.model(ts)?;
        let first = (0..len)
            .find(|&k| q_at(k).iter().all(|v| v.is_finite()))
            .ok_or_else(|| {
                EstimateError::Signal(SignalError::NonFinite {
                    channel: self.channels.joints[0].0.clone(),
                    sample: 0,
                    value: f64::NAN,
                })
            })?;
        let start = self
            .kinematics
            .forward(&q_at(first))
            .map_err(|e| failed(first, e.to_string()))?;
        let mut x = State::zeros();
        for i in 0..3 {
            x[6 * i] = start[i];
        }
        let mut p = p0;
        let (r_joint, r_acc) = (self.params.joint_std.powi(2), self.params.axis.accel_std.powi(2));
        let r_constraint = self.params.constraint_std_m.powi(2);
        let (mut priors, mut posts) = (Vec::with_capacity(len), Vec::with_capacity(len));
        for k in 0..len {
            if k > 0 {
                x = f * x;
                p = f * p * f.transpose() + qn;
            }
            priors.push((x, p));
            for i in 0..3 {
                let Some(a) = acc[i].map(|a| a[k]) else { continue };
                if a.is_finite() {
                    let mut h = State::zeros();
                    h.fixed_rows_mut::<6>(6 * i).copy_from(&acc_rows[i]);
                    let nu = a - h.dot(&x);
                    scalar_update(&mut x, &mut p, &h, nu, r_acc);
                }
            }
            let qk = q_at(k);
            let underactuated = qk.len() < 3;
            if underactuated || qk.iter().any(|v| v.is_finite()) {
                // Linearise at the prior; each scalar step uses the linearised innovation, so the
                // sequence equals one batch update.
                let lin = x;
                let pr = Vector3::new(lin[0], lin[6], lin[12]);
                let q_pred = self.kinematics.inverse(&pr).map_err(|e| failed(k, e.to_string()))?;
                let d = self.inverse_jacobian(&pr, &q_pred).map_err(|e| failed(k, e))?;
                if underactuated {
                    // c(p) = p − FK(IK(p)), ∂c/∂p = I − J ∂IK/∂p: a projector on the directions
                    // the joints cannot move the tool along, whose rows together carry each
                    // such direction once.
                    let reach = self.kinematics.forward(&q_pred).map_err(|e| failed(k, e.to_string()))?;
                    let jd = self.jacobian(&q_pred).map_err(|e| failed(k, e))? * &d;
                    let dc = Matrix3::identity() - Matrix3::from_fn(|r, c| jd[(r, c)]);
                    let c = pr - reach;
                    for row in 0..3 {
                        let mut h = State::zeros();
                        for a in 0..3 {
                            h[6 * a] = dc[(row, a)];
                        }
                        let nu = -c[row] - h.dot(&(x - lin));
                        scalar_update(&mut x, &mut p, &h, nu, r_constraint);
                    }
                }
                for j in 0..qk.len() {
                    if !qk[j].is_finite() {
                        continue;
                    }
                    let mut h = State::zeros();
                    for a in 0..3 {
                        h[6 * a] = d[(j, a)];
                    }
                    let nu = qk[j] - q_pred[j] - h.dot(&(x - lin));
                    scalar_update(&mut x, &mut p, &h, nu, r_joint);
                }
            }
            if !x.iter().all(|v| v.is_finite()) {
                return Err(failed(k, "the state became non-finite".into()));
            }
            posts.push((x, p));
        }

        let mut means: Vec<State> = posts.iter().map(|(x, _)| *x).collect();
        if self.smooth {
            for k in (0..len.saturating_sub(1)).rev() {
                let (xk, pk) = &posts[k];
                let (xp, pp) = &priors[k + 1];
                let chol = pp
                    .cholesky()
                    .ok_or_else(|| failed(k + 1, "predicted covariance is not positive definite".into()))?;
                // C = P_k Fᵀ P⁻¹_{k+1}, solved rather than inverted.
                let c = chol.solve(&(f * pk)).transpose();
                means[k] = xk + c * (means[k + 1] - xp);
            }
        }
        let outputs: Vec<Channel> = (0..3)
            .map(|i| {
                Channel::new(
                    self.channels.outputs[i].clone(),
                    "m",
                    means.iter().map(|x| x[6 * i] + x[6 * i + 3]).collect(),
                )
            })
            .collect();
        let z = Signals::new(ts, outputs)?;
        z.check_finite()?;
        Ok(z)
    }
}
