//! Experiment files: what one `ilc run` does, in TOML.

use gantry_tau::cases::{Case, CaseSpec, EstimatorChoice, LawChoice, Setup};
use gantry_tau::{GantryTauConfig, path};
use ilc_core::config::{ConfigError, read_toml};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Robots this command line can run.
pub const ROBOTS: [&str; 2] = ["gantry-tau", "flexible-link"];

/// One experiment file. Paths inside it are relative to the file's folder.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// Robot plugin (see [`ROBOTS`]).
    pub robot: String,
    /// The robot's parameter file (default: the one shipped with the plugin).
    pub robot_config: Option<PathBuf>,
    /// Tool path as CSV (`t, x, y, z` in s and m; default: the paper's test path).
    pub path: Option<PathBuf>,
    /// `case1`, `case2` or `case3`.
    pub case: Case,
    /// Estimator of the controlled variable (gantry-tau; the flexible link's cases fix theirs).
    pub estimator: Option<EstimatorChoice>,
    /// Learning law (gantry-tau; the flexible link's cases design theirs).
    pub law: Option<LawSpec>,
    /// Seed of the simulation's noise.
    #[serde(default = "one")]
    pub seed: u64,
    /// Iterations after trial 0.
    #[serde(default = "ten")]
    pub iterations: usize,
    /// eq. 8 must stay below this on independent data (the paper: 0.95).
    #[serde(default = "threshold")]
    pub threshold: f64,
    /// Complementary filter cutoff, Hz (default: tuned on a simulated trial; required by
    /// `ilc step`, where no truth exists).
    pub complementary_cutoff_hz: Option<f64>,
    /// Name in reports (default: the file's stem).
    pub label: Option<String>,
    /// Output folder (default: `out/<label>`), relative to the working directory.
    pub output: Option<PathBuf>,
}

/// The `[law]` table: `kind` and the parameters that kind uses.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawSpec {
    /// `p-type` (`Q(u + γ q^δ ε)`, eq. 21), `model-inverse` (`Q(u + γ T̂⁻¹ ε)`), `norm-optimal`.
    pub kind: LawKind,
    /// γ (p-type, model-inverse).
    pub gamma: Option<f64>,
    /// δ, samples (p-type; default: the identified delay).
    pub delta: Option<i64>,
    /// Q cutoff, Hz (default: the highest of 30, 25, 20, … Hz that passes eq. 8).
    pub q_cutoff_hz: Option<f64>,
    /// Cost weights (norm-optimal).
    pub weights: Option<ilc_learn::NormOptimalWeights>,
    /// The design model `{ b = [...], a = [...], shift = -5 }` of every learning channel, for
    /// `ilc step` (which runs no identification trials); `ilc run` identifies its own.
    pub model: Option<ilc_dsp::TransferOperator>,
}

/// The learning laws an experiment can name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    /// The paper's P-type law.
    PType,
    /// Stable model inversion.
    ModelInverse,
    /// Lifted norm-optimal ILC.
    NormOptimal,
}

impl LawSpec {
    fn choice(&self, file: &Path) -> Result<LawChoice, ConfigError> {
        let need = |name: &str, v: Option<f64>| {
            v.ok_or_else(|| {
                ConfigError::new(
                    file,
                    format!("law.{name}"),
                    format!("required for kind = {:?}", self.kind),
                )
            })
        };
        let unused = |name: &str, present: bool| {
            if present {
                Err(ConfigError::new(
                    file,
                    format!("law.{name}"),
                    format!("not used by kind = {:?}", self.kind),
                ))
            } else {
                Ok(())
            }
        };
        if let Some(c) = self.q_cutoff_hz
            && !(c.is_finite() && c > 0.0 && c < 125.0)
        {
            return Err(ConfigError::new(
                file,
                "law.q_cutoff_hz",
                format!("{c} must lie in (0, 125) Hz"),
            ));
        }
        Ok(match self.kind {
            LawKind::PType => {
                unused("weights", self.weights.is_some())?;
                LawChoice::PType {
                    gamma: need("gamma", self.gamma)?,
                    delta: self.delta,
                    q_cutoff_hz: self.q_cutoff_hz,
                }
            }
            LawKind::ModelInverse => {
                unused("weights", self.weights.is_some())?;
                unused("delta", self.delta.is_some())?;
                LawChoice::ModelInverse {
                    gamma: need("gamma", self.gamma)?,
                    q_cutoff_hz: self.q_cutoff_hz,
                }
            }
            LawKind::NormOptimal => {
                unused("gamma", self.gamma.is_some())?;
                unused("delta", self.delta.is_some())?;
                unused("q_cutoff_hz", self.q_cutoff_hz.is_some())?;
                LawChoice::NormOptimal {
                    weights: self
                        .weights
                        .ok_or_else(|| ConfigError::new(file, "law.weights", "required for kind = NormOptimal"))?,
                }
            }
        })
    }
}

fn one() -> u64 {
    1
}
fn ten() -> usize {
    10
}
fn threshold() -> f64 {
    0.95
}

/// An experiment ready to run: the spec, the robot and path, and where its file is.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The robot plugin.
    pub robot: String,
    /// The design model of `[law] model`, if given.
    pub model: Option<ilc_dsp::TransferOperator>,
    /// The run's definition.
    pub spec: CaseSpec,
    /// Robot parameters and path.
    pub setup: Setup,
    /// Output folder from the file (or the default).
    pub output: PathBuf,
}

/// Reads and checks an experiment file; every error names the file, the key and the reason.
pub fn load(file: &Path) -> Result<Loaded, ConfigError> {
    let exp: Experiment = read_toml(file)?;
    let bad = |field: &str, reason: String| ConfigError::new(file, field, reason);
    if !ROBOTS.contains(&exp.robot.as_str()) {
        return Err(bad(
            "robot",
            format!("unknown robot `{}` (known: {})", exp.robot, ROBOTS.join(", ")),
        ));
    }
    if !(exp.threshold.is_finite() && exp.threshold > 0.0 && exp.threshold <= 1.0) {
        return Err(bad(
            "threshold",
            format!("{} must lie in (0, 1] (eq. 8 needs < 1)", exp.threshold),
        ));
    }
    if exp.iterations == 0 || exp.iterations > 1000 {
        return Err(bad("iterations", format!("{} must be in 1..=1000", exp.iterations)));
    }
    let flexible = exp.robot == "flexible-link";
    if flexible {
        for (key, present) in [
            ("estimator", exp.estimator.is_some()),
            ("law", exp.law.is_some()),
            ("robot_config", exp.robot_config.is_some()),
            ("path", exp.path.is_some()),
            ("complementary_cutoff_hz", exp.complementary_cutoff_hz.is_some()),
        ] {
            if present {
                return Err(bad(
                    key,
                    "not set by the file for flexible-link: its cases fix the robot, path, estimator and law (robots/flexible-link)".into(),
                ));
            }
        }
    }
    let estimator = match (exp.estimator, flexible) {
        (Some(e), _) => e,
        (None, true) => EstimatorChoice::MotorAngles,
        (None, false) => return Err(bad("estimator", "missing field `estimator`".into())),
    };
    let law = match (&exp.law, flexible) {
        (Some(l), _) => l.choice(file)?,
        (None, true) => LawChoice::ModelInverse {
            gamma: 0.9,
            q_cutoff_hz: None,
        },
        (None, false) => return Err(bad("law", "missing table `[law]`".into())),
    };
    let dir = file.parent().unwrap_or(Path::new("."));
    let config = match &exp.robot_config {
        Some(p) => GantryTauConfig::from_file(&dir.join(p))?,
        None => GantryTauConfig::default_config(),
    };
    let path = match &exp.path {
        Some(p) => path::from_csv(&dir.join(p), config.sample_time_s).map_err(|e| bad("path", e.to_string()))?,
        None => path::default_path(),
    };
    let label = exp.label.clone().unwrap_or_else(|| {
        file.file_stem()
            .map_or_else(|| "experiment".into(), |s| s.to_string_lossy().into_owned())
    });
    let output = exp.output.clone().unwrap_or_else(|| PathBuf::from("out").join(&label));
    let spec = CaseSpec {
        case: exp.case,
        estimator,
        law,
        seed: exp.seed,
        iterations: exp.iterations,
        threshold: exp.threshold,
        force: false,
        label,
        complementary_cutoff_hz: exp.complementary_cutoff_hz,
        ..CaseSpec::shipped(exp.case, exp.seed)
    };
    if let Some(c) = exp.complementary_cutoff_hz
        && !(c.is_finite() && c > 0.0 && c < 0.5 / config.sample_time_s)
    {
        return Err(bad(
            "complementary_cutoff_hz",
            format!("{c} must lie in (0, Nyquist) Hz"),
        ));
    }
    Ok(Loaded {
        robot: exp.robot.clone(),
        model: exp.law.as_ref().and_then(|l| l.model.clone()),
        spec,
        setup: Setup { config, path },
        output,
    })
}
