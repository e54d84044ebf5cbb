//! The Gantry-Tau behind ABB EGM: which channels are joints, pose and external sensors, the
//! limits a command must keep, and the simulated controller around the simulated robot.

use crate::cases::Setup;
use crate::{GantryTauSim, MOTOR_CHANNELS};
use ilc_core::{ChannelSpec, InjectionPoint, PlantError, Signals};
use ilc_egm::units::AxisKind;
use ilc_egm::{
    AxisLimits, ControllerModel, EgmConfig, EgmPlant, EgmSetup, Faults, FeedbackMap, Limits, LoopLaw, SensorConfig,
    ServerConfig, SimController, TrialTruth,
};

/// The external sensor channels: accelerometer (m/s²) and length gauges (m).
pub const SENSOR_CHANNELS: [(&str, &str); 5] = [
    ("acc_x", "m/s^2"),
    ("acc_y", "m/s^2"),
    ("acc_z", "m/s^2"),
    ("gauge_x", "m"),
    ("gauge_y", "m"),
];

/// Margin around the task path's bounding box that a tool command may use, m.
pub const TOOL_MARGIN_M: f64 = 0.05;

/// What the controller reports: motor angles as joints, its kinematic estimate `yc` as the
/// Cartesian feedback, and the accelerometer and gauges on the external sensor stream.
pub fn feedback_map() -> FeedbackMap {
    FeedbackMap {
        joints: MOTOR_CHANNELS
            .iter()
            .map(|n| (n.to_string(), AxisKind::Rotary))
            .collect(),
        pose: ["yc_x".into(), "yc_y".into(), "yc_z".into()],
        sensors: SENSOR_CHANNELS.iter().map(|(n, _)| n.to_string()).collect(),
    }
}

/// The adapter's settings for this robot on `setup.path`: the joints are the motors, tool
/// commands stay within [`TOOL_MARGIN_M`] of the path's bounding box at ≤ 2 m/s and
/// ≤ 200 m/s² (motor commands within the cart strokes at the same cart speed and
/// acceleration), the robot must rest within 1 mm of the trial's start and follow within 50 mm.
///
/// Why so much room: the servo loops are slow (≈ 1.3 Hz), so the learned input leads the path
/// by up to ≈ 20 mm with accelerations of 40–100 m/s² at the corners of the default path, and the
/// command is that far ahead of the feedback by design.
pub fn adapter_config(setup: &Setup, bind: &str, sensor_bind: Option<&str>) -> Result<EgmConfig, PlantError> {
    let mut cfg = EgmConfig::new(
        MOTOR_CHANNELS
            .iter()
            .map(|n| (n.to_string(), AxisKind::Rotary))
            .collect(),
        ["yc_x".into(), "yc_y".into(), "yc_z".into()],
        ["x".into(), "y".into(), "z".into()],
    );
    cfg.bind = bind.into();
    cfg.sample_time_s = setup.config.sample_time_s;
    let (speed, accel) = (2.0, 200.0);
    let mut axes = Vec::new();
    for name in ["x", "y", "z"] {
        let v = setup.path.get(name)?;
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
        axes.push(AxisLimits {
            min: lo - TOOL_MARGIN_M,
            max: hi + TOOL_MARGIN_M,
            speed,
            accel,
        });
    }
    let eta = setup.config.gear_ratio_m_per_rad;
    cfg.tool_limits = Some(Limits {
        axes,
        start_tolerance: 1e-3,
        max_tracking_error: 0.05,
    });
    cfg.joint_limits = Some(Limits {
        axes: setup
            .config
            .limits
            .cart_stroke
            .iter()
            .map(|[lo, hi]| AxisLimits {
                min: lo / eta,
                max: hi / eta,
                speed: speed / eta,
                accel: accel / eta,
            })
            .collect(),
        start_tolerance: 1e-3 / eta,
        max_tracking_error: 0.05 / eta,
    });
    cfg.sensor = sensor_bind.map(|b| SensorConfig {
        bind: b.into(),
        channels: ChannelSpec::list(&SENSOR_CHANNELS),
        max_gap_s: 2.5 * setup.config.sample_time_s,
    });
    Ok(cfg)
}

/// The adapter for this robot: [`adapter_config`], the motor references of the path (case 1),
/// and the robot's own workspace and collision check on every command.
pub fn adapter(setup: &Setup, bind: &str, sensor_bind: Option<&str>) -> Result<EgmPlant, PlantError> {
    adapter_from(setup, adapter_config(setup, bind, sensor_bind)?)
}

/// [`adapter`] with the link of a lab's `egm.toml`: its addresses, RobotWare version, cycle and
/// link limits over this robot's channels and limits.
pub fn adapter_for(setup: &Setup, egm: &EgmSetup) -> Result<EgmPlant, PlantError> {
    let mut cfg = adapter_config(setup, &egm.bind, egm.sensor_bind.as_deref())?;
    egm.apply(&mut cfg);
    adapter_from(setup, cfg)
}

fn adapter_from(setup: &Setup, cfg: EgmConfig) -> Result<EgmPlant, PlantError> {
    let checker = GantryTauSim::new(setup.config.clone(), 0).map_err(|e| PlantError::Failed(e.to_string()))?;
    let rm = checker.motor_reference(&setup.path)?;
    Ok(EgmPlant::new(cfg)?
        .with_motor_reference(rm)
        .with_check(Box::new(move |cmd| checker.check_command(cmd).map(|_| ()))))
}

/// The simulated robot (seed `seed`) inside the EGM position loop `law`.
pub fn controller(setup: &Setup, seed: u64, law: LoopLaw) -> Result<ControllerModel<GantryTauSim>, PlantError> {
    let robot = GantryTauSim::new(setup.config.clone(), seed).map_err(|e| PlantError::Failed(e.to_string()))?;
    let rm = robot.motor_reference(&setup.path)?;
    Ok(ControllerModel::new(robot, law, feedback_map())?.with_motor_reference(rm))
}

/// Where the robot rests before a trial at `injection`, in the played channels (the path's
/// first point, or its motor angles).
pub fn start(setup: &Setup, injection: InjectionPoint) -> Result<Vec<f64>, PlantError> {
    let first = |s: &Signals| -> Vec<f64> { s.channels().iter().map(|c| c.values[0]).collect() };
    Ok(match injection {
        InjectionPoint::ToolReference => first(&setup.path.select(&["x", "y", "z"])?),
        InjectionPoint::MotorReference => {
            let robot = GantryTauSim::new(setup.config.clone(), 0).map_err(|e| PlantError::Failed(e.to_string()))?;
            first(&robot.motor_reference(&setup.path)?)
        }
    })
}

/// The simulated controller around the simulated robot (seed `seed`), sending to `adapter`'s
/// EGM and sensor addresses, one session per trial of `setup.path`'s length.
pub fn simulated_controller(
    setup: &Setup,
    seed: u64,
    adapter: &EgmPlant,
    injection: InjectionPoint,
    faults: Faults,
) -> Result<SimController<GantryTauSim>, PlantError> {
    let model = controller(setup, seed, LoopLaw::default())?;
    let mut cfg = ServerConfig::new(
        adapter.local_addr()?,
        injection,
        start(setup, injection)?,
        setup.path.len(),
    );
    cfg.sensor_stream = adapter.sensor_addr();
    cfg.faults = faults;
    cfg.seed = seed;
    SimController::new(model, cfg)
}

/// Fills each record's true tool error (`tool_error_norm`, eq. 18 `tool_error_percent`) from
/// the simulated controller's truth: trial k is the session whose first message carries the
/// time stamp the adapter logged for it ([`EgmPlant::sessions`]). Records without a matching
/// finished session are left as they are; returns how many were filled.
pub fn fill_tool_error(
    records: &mut [ilc_core::IterationRecord],
    reference: &Signals,
    sessions: &[(usize, f64)],
    truth: &[TrialTruth],
    cycle_s: f64,
) -> usize {
    let mut filled = 0;
    let mut first: Option<ilc_core::PerChannel> = None;
    for rec in records.iter_mut() {
        let Some(&(_, t0)) = sessions.iter().rev().find(|(k, _)| *k == rec.k) else {
            continue;
        };
        // The adapter may have missed a session's first few messages: match within a few cycles.
        let Some(z) = truth
            .iter()
            .filter(|t| t.completed && (t.start_time_s - t0).abs() <= 5.0 * cycle_s)
            .find_map(|t| t.data.truth.as_ref())
        else {
            continue;
        };
        let mut norm = ilc_core::PerChannel::new();
        for axis in ["x", "y"] {
            let (Ok(r), Ok(z)) = (reference.get(axis), z.get(axis)) else {
                continue;
            };
            let e: Vec<f64> = r.iter().zip(z).map(|(a, b)| a - b).collect();
            norm.insert(axis.to_owned(), ilc_core::norm2(&e));
        }
        let base = first.get_or_insert_with(|| norm.clone());
        rec.tool_error_percent = norm.iter().map(|(a, v)| (a.clone(), 100.0 * v / base[a])).collect();
        rec.tool_error_norm = norm;
        filled += 1;
    }
    filled
}
