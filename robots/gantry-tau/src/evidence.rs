//! The paper's observations of its robot, measured on the simulated one: what the shipped
//! parameters are calibrated on (`examples/calibrate.rs`) and what `tests/paper.rs` checks,
//! each beside the paper's figure. Table 3 is not among them: it is the held-out prediction.

use crate::{GantryTauConfig, GantryTauSim, MOTOR_CHANNELS};
use ilc_core::{InjectionPoint, Plant, PlantError, Signals, TrialCommand, TrialData};

/// A nominal trial (no ILC input) of `path`, iteration `k` of the robot's noise.
pub fn nominal_trial(sim: &mut GantryTauSim, path: &Signals, k: usize) -> Result<TrialData, PlantError> {
    let input = Signals::zeros(path.sample_time_s(), &[("x", "m"), ("y", "m"), ("z", "m")], path.len())?;
    sim.run_trial(&TrialCommand {
        iteration: k,
        reference: path.clone(),
        input,
        injection: InjectionPoint::ToolReference,
    })
}

/// The largest cart-position error of a nominal trial per cart, m: `(rm − θm) η` from the
/// measured motor angles, as the paper reads it ("the maximum cart-position error, which is of
/// the order of one millimetre as can be seen in Figure 6", section 3.5).
pub fn nominal_cart_error(sim: &mut GantryTauSim, path: &Signals) -> Result<[f64; 3], PlantError> {
    let rm = sim.motor_reference(path)?;
    let d = nominal_trial(sim, path, 0)?;
    let eta = sim.config().gear_ratio_m_per_rad;
    let mut out = [0.0; 3];
    for (c, name) in MOTOR_CHANNELS.iter().enumerate() {
        let (r, y) = (rm.get(name)?, d.measured.get(name)?);
        out[c] = r.iter().zip(y).map(|(r, y)| (r - y).abs() * eta).fold(0.0, f64::max);
    }
    Ok(out)
}

/// Eq. 9 / Fig. 7: `experiments` identical nominal trials; per sample of cart `cart` (0-based)
/// the deviation of each experiment's measured cart position `θm η` from their mean. Returns
/// the fraction of deviations within 0.01 mm and the largest, m.
pub fn repeatability(
    sim: &mut GantryTauSim,
    path: &Signals,
    experiments: usize,
    cart: usize,
) -> Result<(f64, f64), PlantError> {
    let eta = sim.config().gear_ratio_m_per_rad;
    let name = MOTOR_CHANNELS[cart];
    let runs: Vec<Vec<f64>> = (0..experiments)
        .map(|k| Ok(nominal_trial(sim, path, k)?.measured.get(name)?.to_vec()))
        .collect::<Result<_, PlantError>>()?;
    let n = path.len();
    let mut devs = Vec::with_capacity(n * experiments);
    for i in 0..n {
        let mean = runs.iter().map(|r| r[i]).sum::<f64>() / experiments as f64;
        devs.extend(runs.iter().map(|r| ((r[i] - mean) * eta).abs()));
    }
    let within = devs.iter().filter(|d| **d <= 1e-5).count() as f64 / devs.len().max(1) as f64;
    Ok((within, devs.iter().copied().fold(0.0, f64::max)))
}

/// The largest error of the kinematic estimate `yc` against the tool per axis X, Y in a
/// nominal trial, m (Fig. 8, "kinematics": up to ≈ 0.3 mm in Y, less in the stiffer X).
pub fn kinematic_estimate_error(sim: &mut GantryTauSim, path: &Signals) -> Result<[f64; 2], PlantError> {
    let d = nominal_trial(sim, path, 0)?;
    let truth = d.truth.as_ref().ok_or_else(|| PlantError::Failed("no truth".into()))?;
    let mut out = [0.0; 2];
    for (i, (yc, z)) in [("yc_x", "x"), ("yc_y", "y")].into_iter().enumerate() {
        let (a, b) = (d.measured.get(yc)?, truth.get(z)?);
        out[i] = a.iter().zip(b).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    }
    Ok(out)
}

/// The controller's feedforward pole for which the largest nominal cart error over the three
/// carts is `target_m` on `path` (the error falls as the model's pole approaches the loops',
/// so a bisection between 0.5 and the fastest true loop finds it). The seed does not matter
/// to 0.1 %: the non-repeatable part is two orders smaller.
pub fn calibrate_feedforward_pole(cfg: &GantryTauConfig, path: &Signals, target_m: f64) -> Result<f64, PlantError> {
    let fastest = cfg.servo.true_poles.iter().copied().fold(1.0, f64::min);
    bisect("feedforward pole", (0.5, fastest), target_m, |p| {
        let mut c = cfg.clone();
        c.servo.feedforward_pole = Some(p);
        Ok(nominal_cart_error(&mut sim_of(c)?, path)?
            .into_iter()
            .fold(0.0, f64::max))
    })
}

/// The factor on every mode's participation gain for which the kinematic estimate's largest
/// error in Y on `path` is `target_m` (Fig. 8: ≈ 0.3 mm): the structure's response to the
/// path grows with the gains, the shapes and frequencies (Table 2) stay.
pub fn calibrate_mode_gain_scale(cfg: &GantryTauConfig, path: &Signals, target_m: f64) -> Result<f64, PlantError> {
    bisect("mode gain factor", (0.0, 4.0), target_m, |s| {
        let mut c = cfg.clone();
        c.modes.iter_mut().for_each(|m| m.gain *= s);
        Ok(kinematic_estimate_error(&mut sim_of(c)?, path)?[1])
    })
}

/// The non-repeatable disturbance's σ (rad of motor) for which the largest deviation of eq. 9
/// over five experiments of cart 3 on `path` is `target_m` (Fig. 7: 0.04 mm).
pub fn calibrate_disturbance(cfg: &GantryTauConfig, path: &Signals, target_m: f64) -> Result<f64, PlantError> {
    bisect("disturbance σ", (0.0, 0.05), target_m, |std| {
        let mut c = cfg.clone();
        c.servo.disturbance_std_rad = std;
        Ok(repeatability(&mut sim_of(c)?, path, 5, 2)?.1)
    })
}

fn sim_of(cfg: GantryTauConfig) -> Result<GantryTauSim, PlantError> {
    GantryTauSim::new(cfg, 1).map_err(|e| PlantError::Failed(e.to_string()))
}

/// The `x` in `range` where the monotone `f` equals `target` (bisection, 40 halvings).
fn bisect(
    what: &str,
    (mut lo, mut hi): (f64, f64),
    target: f64,
    f: impl Fn(f64) -> Result<f64, PlantError>,
) -> Result<f64, PlantError> {
    let below_at_lo = f(lo)? < target;
    if below_at_lo == (f(hi)? < target) {
        return Err(PlantError::Failed(format!(
            "no {what} in [{lo}, {hi}] reaches {target}"
        )));
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if (f(mid)? < target) == below_at_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}
