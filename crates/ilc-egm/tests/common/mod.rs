//! The fixture of the link tests: a toy plant behind the simulated controller, the adapter's
//! settings for it, and a trial command.
#![allow(dead_code)]

use ilc_core::*;
use ilc_egm::units::AxisKind;
use ilc_egm::*;
use std::sync::Mutex;

/// Real-time threads share the cores: one test at a time.
pub static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

pub const TS: f64 = 0.004;
pub const START: [f64; 3] = [0.5, -0.2, 0.3];

/// Three first-order axes `y = p y₋₁ + (1 − p) r` as joints (rad) and tool position (m), and
/// an "accelerometer" (second difference of x).
#[derive(Default)]
pub struct Toy {
    y: [f64; 3],
    rows: Vec<Vec<f64>>,
    n: usize,
}

pub const P: f64 = 0.9;

impl Plant for Toy {
    fn describe(&self) -> PlantInfo {
        let mut measured: Vec<ChannelSpec> = ["j1", "j2", "j3"].iter().map(|n| ChannelSpec::new(*n, "rad")).collect();
        measured.extend(["px", "py", "pz"].iter().map(|n| ChannelSpec::new(*n, "m")));
        measured.push(ChannelSpec::new("acc", "m/s^2"));
        PlantInfo {
            name: "toy".into(),
            sample_time_s: TS,
            injection_points: vec![InjectionPoint::ToolReference],
            measured,
            truth: vec![],
        }
    }
    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        let play = cmd.play(None)?;
        let cols: Vec<&[f64]> = ["x", "y", "z"].iter().map(|n| play.get(n)).collect::<Result<_, _>>()?;
        let start: Vec<f64> = ["x", "y", "z"]
            .iter()
            .map(|n| cmd.reference.get(n).map(|c| c[0]))
            .collect::<Result<_, _>>()?;
        self.begin(cmd.iteration, cmd.injection, &start, play.len())?;
        for ((x, y), z) in cols[0].iter().zip(cols[1]).zip(cols[2]) {
            self.step(&[*x, *y, *z])?;
        }
        self.finish()
    }
}

impl StreamingPlant for Toy {
    fn play_channels(&self, _: InjectionPoint) -> Result<Vec<ChannelSpec>, PlantError> {
        Ok(["x", "y", "z"].iter().map(|n| ChannelSpec::new(*n, "m")).collect())
    }
    fn begin(&mut self, _: usize, _: InjectionPoint, start: &[f64], samples: usize) -> Result<(), PlantError> {
        self.y = [start[0], start[1], start[2]];
        self.rows.clear();
        self.n = samples;
        Ok(())
    }
    fn step(&mut self, play: &[f64]) -> Result<Vec<f64>, PlantError> {
        for (y, r) in self.y.iter_mut().zip(play) {
            *y = P * *y + (1.0 - P) * r;
        }
        let k = self.rows.len();
        let x = |j: usize| self.rows[j][3];
        let acc = if k >= 2 {
            (self.y[0] - 2.0 * x(k - 1) + x(k - 2)) / (TS * TS)
        } else {
            0.0
        };
        let row = vec![self.y[0], self.y[1], self.y[2], self.y[0], self.y[1], self.y[2], acc];
        self.rows.push(row.clone());
        Ok(row)
    }
    fn finish(&mut self) -> Result<TrialData, PlantError> {
        let specs = self.describe().measured;
        let channels = specs
            .iter()
            .enumerate()
            .map(|(c, s)| Channel::new(s.name.clone(), s.unit.clone(), self.rows.iter().map(|r| r[c]).collect()))
            .collect();
        Ok(TrialData::new(Signals::new(TS, channels)?, None))
    }
}

pub fn map() -> FeedbackMap {
    FeedbackMap {
        joints: ["j1", "j2", "j3"]
            .iter()
            .map(|n| (n.to_string(), AxisKind::Rotary))
            .collect(),
        pose: ["px".into(), "py".into(), "pz".into()],
        sensors: vec!["acc".into()],
    }
}

pub fn config() -> EgmConfig {
    let mut c = EgmConfig::new(
        ["j1", "j2", "j3"]
            .iter()
            .map(|n| (n.to_string(), AxisKind::Rotary))
            .collect(),
        ["px".into(), "py".into(), "pz".into()],
        ["x".into(), "y".into(), "z".into()],
    );
    c.bind = "127.0.0.1:0".into();
    c.tool_limits = Some(Limits {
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
    c.sensor = Some(SensorConfig {
        bind: "127.0.0.1:0".into(),
        channels: vec![ChannelSpec::new("acc", "m/s^2")],
        max_gap_s: 2.5 * TS,
    });
    c.start_timeout_s = 3.0;
    // The scripted controller's messages carry no field that tells the version (the simulated
    // controller's do: the tests of detection use it).
    c.robotware = ilc_egm::VersionSetting::Rw7;
    c
}

pub fn command(n: usize, amplitude: f64) -> TrialCommand {
    let ch = |name: &str, c: f64, a: f64| {
        Channel::new(
            name,
            "m",
            (0..n).map(|i| c + a * (1.0 - (i as f64 * 0.05).cos())).collect(),
        )
    };
    let reference = Signals::new(
        TS,
        vec![
            ch("x", START[0], amplitude),
            ch("y", START[1], -amplitude),
            ch("z", START[2], 0.0),
        ],
    )
    .unwrap();
    TrialCommand {
        iteration: 0,
        input: reference.select(&["x", "y"]).unwrap().zeros_like(),
        reference,
        injection: InjectionPoint::ToolReference,
    }
}

pub fn server(plant: &EgmPlant, cycles: usize, faults: Faults) -> ServerHandle {
    spawn(server_config(plant, cycles, faults))
}

/// The simulated controller's settings for [`server`].
pub fn server_config(plant: &EgmPlant, cycles: usize, faults: Faults) -> ServerConfig {
    let mut cfg = ServerConfig::new(
        plant.local_addr().unwrap(),
        InjectionPoint::ToolReference,
        START.to_vec(),
        cycles,
    );
    cfg.sensor_stream = plant.sensor_addr();
    cfg.between_sessions_s = 0.05;
    cfg.faults = faults;
    cfg.seed = 3;
    cfg
}

/// The simulated controller around the toy plant, on its own thread.
pub fn spawn(cfg: ServerConfig) -> ServerHandle {
    let model = ControllerModel::new(Toy::default(), LoopLaw::default(), map()).unwrap();
    SimController::new(model, cfg).unwrap().spawn().unwrap()
}

pub fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}
