//! Experiment files: one experiment in TOML, for any registered robot. Unknown keys are
//! refused; every error names the file, the key and the reason; a key the robot cannot honour
//! is refused naming the key and the robot.

use crate::pipeline::check_capability;
use crate::{
    Controlled, DesignPlan, EngineSettings, EstimatorChoice, ExperimentError, ExperimentSpec, IdentPlan, LawChoice,
    Registry, Robot,
};
use ilc_core::Signals;
use ilc_core::config::{ConfigError, parse_toml, read_toml};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One experiment file as written. Paths inside it are relative to the file's folder.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// Robot plugin name (`ilc robots` lists them).
    pub robot: String,
    /// The robot's parameter file (default: the one shipped with the plugin).
    pub robot_config: Option<PathBuf>,
    /// Reference path in the robot's path format (default: the robot's shipped path).
    pub path: Option<PathBuf>,
    /// `case1` (motor angles), `case2` (an estimate), `case3` (the tool sensor).
    pub case: String,
    /// case 2: `complementary`, `rts` or `eks`; case 1 allows `motor-angles`, case 3
    /// `measured` (or `gauges`), both implied.
    pub estimator: Option<String>,
    /// Complementary filter cutoff, Hz (default: tuned on a simulated trial; required where no
    /// truth exists: `ilc step`, hardware).
    pub complementary_cutoff_hz: Option<f64>,
    /// Learning law.
    pub law: LawSpec,
    /// Seed of the robot's noise.
    #[serde(default = "one")]
    pub seed: u64,
    /// Iterations after trial 0.
    #[serde(default = "ten")]
    pub iterations: usize,
    /// eq. 8 must stay below this on independent data (the paper: 0.95).
    #[serde(default = "threshold")]
    pub threshold: f64,
    /// Stop when the error grows past this factor times the best so far.
    #[serde(default = "two")]
    pub divergence_factor: f64,
    /// Stop when every channel's RMS error is at most this (unit of the target).
    pub tolerance_rms: Option<f64>,
    /// Identification plan, overriding the robot's defaults key by key.
    pub identification: Option<IdentOverrides>,
    /// Design plan, overriding the defaults key by key.
    pub design: Option<DesignOverrides>,
    /// Name in reports (default: the file's stem).
    pub label: Option<String>,
    /// Output folder (default: `out/<label>`), relative to the working directory.
    pub output: Option<PathBuf>,
}

/// `[identification]`: any subset of [`IdentPlan`]'s keys.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentOverrides {
    /// Samples per trial.
    pub samples: Option<usize>,
    /// Samples of rest before the excitation.
    pub lead_in: Option<usize>,
    /// PRBS amplitude (unit of the injection point).
    pub amplitude: Option<f64>,
    /// PRBS register length, bits.
    pub prbs_bits: Option<u32>,
    /// Samples each PRBS bit is held.
    pub prbs_hold: Option<usize>,
    /// Candidate orders `[[na, nb], ...]`.
    pub orders: Option<Vec<(usize, usize)>>,
    /// Largest delay searched, samples.
    pub max_delay: Option<usize>,
    /// PRBS seeds of the design and validation trials.
    pub seeds: Option<Vec<u64>>,
}

/// `[design]`: any subset of [`DesignPlan`]'s keys except the threshold (top level).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignOverrides {
    /// Q cutoff candidates, Hz.
    pub q_cutoffs_hz: Option<Vec<f64>>,
    /// Frequency grid points.
    pub grid_points: Option<usize>,
    /// Coherence from which the measured response is trusted.
    pub min_coherence: Option<f64>,
}

/// The `[law]` table: `kind` and the parameters that kind uses.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LawSpec {
    /// `p-type` (`Q(u + γ q^δ ε)`, eq. 21), `model-inverse` (`Q(u + γ T̂⁻¹ ε)`), `gradient`
    /// (`Q(u + γ T̂ᵀ ε)`), `norm-optimal`, `constrained-norm-optimal`.
    pub kind: LawKind,
    /// γ (p-type, model-inverse, gradient).
    pub gamma: Option<f64>,
    /// δ, samples (p-type; default: the identified delay).
    pub delta: Option<i64>,
    /// Q cutoff, Hz (default: the first of `[design] q_cutoffs_hz` that passes eq. 8).
    pub q_cutoff_hz: Option<f64>,
    /// Cost weights (norm-optimal, constrained-norm-optimal).
    pub weights: Option<ilc_learn::NormOptimalWeights>,
    /// Largest `|u|`, unit of `u` (constrained-norm-optimal).
    pub max_abs: Option<f64>,
    /// Largest `|u[t] − u[t−1]|` per sample, unit of `u` (constrained-norm-optimal).
    pub max_step: Option<f64>,
    /// The design model `{ b = [...], a = [...], shift = -5 }` of every learning channel, given
    /// instead of identified (`ilc step` runs no identification trials).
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
    /// Gradient ILC through the model's adjoint.
    Gradient,
    /// Norm-optimal ILC (Riccati on the identified state-space model).
    NormOptimal,
    /// Norm-optimal ILC with `|u|` and `|Δu|` limits inside the optimisation (a QP per trial).
    ConstrainedNormOptimal,
}

impl LawKind {
    fn key(self) -> &'static str {
        match self {
            Self::PType => "p-type",
            Self::ModelInverse => "model-inverse",
            Self::Gradient => "gradient",
            Self::NormOptimal => "norm-optimal",
            Self::ConstrainedNormOptimal => "constrained-norm-optimal",
        }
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
fn two() -> f64 {
    2.0
}

/// An experiment ready to run: the spec, the robot with its parameters, the path, the output.
pub struct Loaded {
    /// The file it came from.
    pub file: PathBuf,
    /// The run's definition.
    pub spec: ExperimentSpec,
    /// The robot with its parameters.
    pub robot: Box<dyn Robot>,
    /// The reference path.
    pub path: Signals,
    /// Output folder from the file (or the default).
    pub output: PathBuf,
}

impl Loaded {
    /// An experiment error as one line naming the file and, where it has one, the key.
    pub fn explain(&self, e: &ExperimentError) -> String {
        match e {
            ExperimentError::Unsupported { .. } => format!("{}: {e}", self.file.display()),
            _ => match e.key() {
                Some(key) => format!("{}: {key}: {e}", self.file.display()),
                None => format!("{}: {e}", self.file.display()),
            },
        }
    }
}

fn law_choice(law: &LawSpec, file: &Path, nyquist: f64) -> Result<LawChoice, ConfigError> {
    let kind = law.kind.key();
    let need = |name: &str, v: Option<f64>| {
        v.ok_or_else(|| ConfigError::new(file, format!("law.{name}"), format!("required for kind = \"{kind}\"")))
    };
    let unused = |name: &str, present: bool| {
        if present {
            Err(ConfigError::new(
                file,
                format!("law.{name}"),
                format!("not used by kind = \"{kind}\""),
            ))
        } else {
            Ok(())
        }
    };
    if let Some(c) = law.q_cutoff_hz
        && !(c.is_finite() && c >= MIN_CUTOFF_FRACTION * nyquist && c < nyquist)
    {
        return Err(ConfigError::new(
            file,
            "law.q_cutoff_hz",
            format!(
                "{c:?} must lie in [{}, {nyquist}) Hz: the robot's Nyquist band, from 1e-4 of it (lower, a Butterworth filter has its poles at z = 1 to rounding)",
                MIN_CUTOFF_FRACTION * nyquist
            ),
        ));
    }
    let gamma = |v: Option<f64>| -> Result<f64, ConfigError> {
        let g = need("gamma", v)?;
        if !(g.is_finite() && g > 0.0 && g <= 2.0) {
            return Err(ConfigError::new(file, "law.gamma", format!("{g} must lie in (0, 2]")));
        }
        Ok(g)
    };
    Ok(match law.kind {
        LawKind::PType => {
            unused("weights", law.weights.is_some())?;
            LawChoice::PType {
                gamma: gamma(law.gamma)?,
                delta: law.delta,
                q_cutoff_hz: law.q_cutoff_hz,
            }
        }
        LawKind::ModelInverse => {
            unused("weights", law.weights.is_some())?;
            unused("delta", law.delta.is_some())?;
            LawChoice::ModelInverse {
                gamma: gamma(law.gamma)?,
                q_cutoff_hz: law.q_cutoff_hz,
            }
        }
        LawKind::Gradient => {
            unused("weights", law.weights.is_some())?;
            unused("delta", law.delta.is_some())?;
            let g = need("gamma", law.gamma)?;
            if !(g.is_finite() && g > 0.0) {
                return Err(ConfigError::new(
                    file,
                    "law.gamma",
                    format!("{g} must be finite and > 0"),
                ));
            }
            LawChoice::Gradient {
                gamma: g,
                q_cutoff_hz: law.q_cutoff_hz,
            }
        }
        LawKind::NormOptimal | LawKind::ConstrainedNormOptimal => {
            unused("gamma", law.gamma.is_some())?;
            unused("delta", law.delta.is_some())?;
            unused("q_cutoff_hz", law.q_cutoff_hz.is_some())?;
            let weights = law
                .weights
                .ok_or_else(|| ConfigError::new(file, "law.weights", format!("required for kind = \"{kind}\"")))?;
            if law.kind == LawKind::NormOptimal {
                unused("max_abs", law.max_abs.is_some())?;
                unused("max_step", law.max_step.is_some())?;
                return Ok(LawChoice::NormOptimal { weights });
            }
            let limits = ilc_core::InputLimits {
                max_abs: law.max_abs,
                max_step: law.max_step,
                ..Default::default()
            };
            if let Some((key, v)) = limits.invalid() {
                return Err(ConfigError::new(
                    file,
                    format!("law.{key}"),
                    format!("{v} must be finite and > 0"),
                ));
            }
            if !limits.any() {
                return Err(ConfigError::new(
                    file,
                    "law.max_abs",
                    format!("kind = \"{kind}\" needs max_abs or max_step (without limits use \"norm-optimal\")"),
                ));
            }
            LawChoice::ConstrainedNormOptimal {
                weights,
                max_abs: law.max_abs,
                max_step: law.max_step,
            }
        }
    })
}

fn controlled(exp: &ExperimentFile, file: &Path) -> Result<Controlled, ConfigError> {
    let bad = |field: &str, reason: String| ConfigError::new(file, field, reason);
    let estimator = exp.estimator.as_deref();
    let cutoff_unused = |case: &str| match exp.complementary_cutoff_hz {
        Some(_) => Err(bad(
            "complementary_cutoff_hz",
            format!("only the complementary filter has a cutoff ({case} uses none)"),
        )),
        None => Ok(()),
    };
    Ok(match exp.case.as_str() {
        "case1" => {
            if let Some(e) = estimator.filter(|e| *e != "motor-angles") {
                return Err(bad(
                    "estimator",
                    format!(
                        "case1 controls the motor angles: estimator `{e}` is not used (omit it or say \"motor-angles\")"
                    ),
                ));
            }
            cutoff_unused("case1")?;
            Controlled::MotorAngles
        }
        "case3" => {
            if let Some(e) = estimator.filter(|e| !matches!(*e, "measured" | "gauges")) {
                return Err(bad(
                    "estimator",
                    format!(
                        "case3 controls the measured tool position: estimator `{e}` is not used (omit it or say \"measured\")"
                    ),
                ));
            }
            cutoff_unused("case3")?;
            Controlled::ToolMeasurement
        }
        "case2" => {
            let estimator = match estimator {
                Some("complementary") => EstimatorChoice::Complementary {
                    cutoff_hz: exp.complementary_cutoff_hz,
                },
                Some("rts") => EstimatorChoice::Rts,
                Some("eks") => EstimatorChoice::Eks,
                Some(other) => {
                    return Err(bad(
                        "estimator",
                        format!("unknown estimator `{other}` for case2 (complementary, rts, eks)"),
                    ));
                }
                None => return Err(bad("estimator", "case2 needs one: complementary, rts or eks".into())),
            };
            if !matches!(estimator, EstimatorChoice::Complementary { .. }) {
                cutoff_unused(estimator.key())?;
            }
            Controlled::Estimate { estimator }
        }
        other => {
            return Err(bad(
                "case",
                format!("unknown case `{other}` (case1: motor angles, case2: an estimate, case3: the tool sensor)"),
            ));
        }
    })
}

/// The most samples an identification trial may have.
pub const MAX_IDENT_SAMPLES: usize = 1_000_000;
/// The most frequencies of the design grid: eq. 8 and the Welch estimate on 10⁵ points are
/// already finer than any response; 10⁸ took minutes and gigabytes.
pub const MAX_GRID_POINTS: usize = 100_000;
/// The lowest Q cutoff, as a fraction of the Nyquist frequency.
pub const MIN_CUTOFF_FRACTION: f64 = 1e-4;

fn ident_plan(base: IdentPlan, o: &IdentOverrides, file: &Path) -> Result<IdentPlan, ConfigError> {
    let p = IdentPlan {
        samples: o.samples.unwrap_or(base.samples),
        lead_in: o.lead_in.unwrap_or(base.lead_in),
        amplitude: o.amplitude.unwrap_or(base.amplitude),
        prbs_bits: o.prbs_bits.unwrap_or(base.prbs_bits),
        prbs_hold: o.prbs_hold.unwrap_or(base.prbs_hold),
        orders: o.orders.clone().unwrap_or(base.orders),
        max_delay: o.max_delay.unwrap_or(base.max_delay),
        seeds: match o.seeds.as_deref() {
            None => base.seeds,
            Some(&[a, b]) => [a, b],
            // TOML's reader fills a two-element array from a longer one without a word.
            Some(other) => {
                return Err(ConfigError::new(
                    file,
                    "identification.seeds",
                    format!(
                        "{} seeds given; two are used (the design trial's and the validation trial's)",
                        other.len()
                    ),
                ));
            }
        },
    };
    let bad = |k: &str, r: String| Err(ConfigError::new(file, format!("identification.{k}"), r));
    // 10⁶ samples (over an hour at 4 ms): the identification's regressions take ≈ 600 bytes a
    // sample, so the ten million allowed before took more than 5.7 GB.
    if p.samples < 64 || p.samples > MAX_IDENT_SAMPLES {
        return bad("samples", format!("{} must be in 64..={MAX_IDENT_SAMPLES}", p.samples));
    }
    if p.lead_in >= p.samples {
        return bad("lead_in", format!("{} leaves no sample to excite", p.lead_in));
    }
    if !(p.amplitude.is_finite() && p.amplitude > 0.0) {
        return bad("amplitude", format!("{} must be positive", p.amplitude));
    }
    if p.orders.is_empty() || p.orders.iter().any(|(a, b)| *a == 0 || *b == 0 || *a > 20 || *b > 20) {
        return bad("orders", "each [na, nb] must be in 1..=20, at least one".into());
    }
    if p.prbs_hold == 0 || p.prbs_hold > p.samples {
        return bad(
            "prbs_hold",
            format!(
                "{} must be in 1..={} (the samples of the trial)",
                p.prbs_hold, p.samples
            ),
        );
    }
    if !(2..=16).contains(&p.prbs_bits) {
        return bad("prbs_bits", format!("{} must be in 2..=16", p.prbs_bits));
    }
    // The PRBS period beyond the trial is cut off anyway; past 16 trials it is a mistake (and
    // its allocation was what hold = 10⁹ made abort).
    let period = ((1usize << p.prbs_bits) - 1).saturating_mul(p.prbs_hold);
    if period > 16 * p.samples {
        return bad(
            "prbs_hold",
            format!(
                "a PRBS period of (2^{} − 1) × {} = {period} samples is more than 16 trials of {}",
                p.prbs_bits, p.prbs_hold, p.samples
            ),
        );
    }
    let max_delay = (p.samples / 10).min(1000);
    if p.max_delay > max_delay {
        return bad(
            "max_delay",
            format!(
                "{} samples is more than {max_delay} (a tenth of the trial, at most 1000): the delay regression would have too few rows",
                p.max_delay
            ),
        );
    }
    Ok(p)
}

fn design_plan(o: &DesignOverrides, threshold: f64, file: &Path, nyquist: f64) -> Result<DesignPlan, ConfigError> {
    let d = DesignPlan::default();
    let p = DesignPlan {
        q_cutoffs_hz: o.q_cutoffs_hz.clone().unwrap_or(d.q_cutoffs_hz),
        threshold,
        grid_points: o.grid_points.unwrap_or(d.grid_points),
        min_coherence: o.min_coherence.unwrap_or(d.min_coherence),
    };
    let bad = |k: &str, r: String| Err(ConfigError::new(file, k, r));
    if !(threshold.is_finite() && threshold > 0.0 && threshold <= 1.0) {
        return bad("threshold", format!("{threshold} must lie in (0, 1] (eq. 8 needs < 1)"));
    }
    if let Some(c) = p
        .q_cutoffs_hz
        .iter()
        .find(|c| !(c.is_finite() && **c > 0.0 && **c < nyquist))
    {
        return bad(
            "design.q_cutoffs_hz",
            format!("{c} must lie in (0, {nyquist}) Hz, the robot's Nyquist band"),
        );
    }
    if p.grid_points < 16 || p.grid_points > MAX_GRID_POINTS {
        return bad(
            "design.grid_points",
            format!("{} must be in 16..={MAX_GRID_POINTS}", p.grid_points),
        );
    }
    if let Some(c) = p.q_cutoffs_hz.iter().find(|c| **c < MIN_CUTOFF_FRACTION * nyquist) {
        return bad(
            "design.q_cutoffs_hz",
            format!(
                "{c:?} Hz is below {} Hz (1e-4 of Nyquist): a Butterworth filter there has its poles at z = 1 to rounding",
                MIN_CUTOFF_FRACTION * nyquist
            ),
        );
    }
    if !(0.0..=1.0).contains(&p.min_coherence) {
        return bad(
            "design.min_coherence",
            format!("{} must lie in [0, 1]", p.min_coherence),
        );
    }
    Ok(p)
}

/// Reads and checks an experiment file against the robots of `registry`.
pub fn load(file: &Path, registry: &Registry) -> Result<Loaded, ConfigError> {
    let exp: ExperimentFile = read_toml(file)?;
    checked(exp, file, file.parent().unwrap_or(Path::new(".")), registry)
}

/// [`load`] of an experiment given as TOML text (a program's own, not a file): `origin` names
/// it in errors and gives the default label, `base` is the folder its relative `robot_config`
/// and `path` are read from.
pub fn load_text(text: &str, origin: &Path, base: &Path, registry: &Registry) -> Result<Loaded, ConfigError> {
    let exp: ExperimentFile = parse_toml(text, origin)?;
    checked(exp, origin, base, registry)
}

fn checked(exp: ExperimentFile, file: &Path, dir: &Path, registry: &Registry) -> Result<Loaded, ConfigError> {
    let bad = |field: &str, reason: String| ConfigError::new(file, field, reason);
    let plugin = registry.get(&exp.robot).ok_or_else(|| {
        bad(
            "robot",
            format!(
                "unknown robot `{}` (registered: {})",
                exp.robot,
                registry.names().join(", ")
            ),
        )
    })?;
    let robot = plugin.load(exp.robot_config.as_ref().map(|p| dir.join(p)).as_deref())?;
    let nyquist = 0.5 / robot.sample_time_s();
    if exp.iterations == 0 || exp.iterations > 1000 {
        return Err(bad("iterations", format!("{} must be in 1..=1000", exp.iterations)));
    }
    if !(exp.divergence_factor.is_finite() && exp.divergence_factor > 1.0) {
        return Err(bad(
            "divergence_factor",
            format!("{} must be greater than 1", exp.divergence_factor),
        ));
    }
    if let Some(t) = exp.tolerance_rms
        && !(t.is_finite() && t > 0.0)
    {
        return Err(bad("tolerance_rms", format!("{t} must be positive")));
    }
    let controlled = controlled(&exp, file)?;
    check_capability(robot.as_ref(), controlled).map_err(|e| match e {
        ExperimentError::Unsupported { key, reason } => bad(key, reason),
        other => bad("robot", other.to_string()),
    })?;
    let law = law_choice(&exp.law, file, nyquist)?;
    let identification = match &exp.identification {
        Some(o) => Some(ident_plan(robot.identification(controlled.injection()), o, file)?),
        None => None,
    };
    let design = design_plan(&exp.design.clone().unwrap_or_default(), exp.threshold, file, nyquist)?;
    let path = match &exp.path {
        Some(p) => robot.read_path(&dir.join(p)).map_err(|e| bad("path", e))?,
        None => robot.default_path(),
    };
    let label = exp.label.clone().unwrap_or_else(|| {
        file.file_stem()
            .map_or_else(|| "experiment".into(), |s| s.to_string_lossy().into_owned())
    });
    let output = exp.output.clone().unwrap_or_else(|| PathBuf::from("out").join(&label));
    let spec = ExperimentSpec {
        controlled,
        law,
        identification,
        design,
        engine: EngineSettings {
            iterations: exp.iterations,
            divergence_factor: exp.divergence_factor,
            tolerance_rms: exp.tolerance_rms,
        },
        seed: exp.seed,
        label,
        model: exp.law.model.clone(),
        path: exp.path.clone(),
    };
    Ok(Loaded {
        file: file.to_owned(),
        spec,
        robot,
        path,
        output,
    })
}
