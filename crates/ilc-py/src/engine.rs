//! The iteration engine from Python: Python plants, estimators and learning laws behind the
//! framework's traits, and `run_engine`.
//!
//! A Python callback runs with the GIL taken for it alone; everything else (the engine, the
//! Rust estimators and laws, the checkpoint) runs with the GIL released. An exception raised
//! in a callback stops the run: the engine sees a failed trial (so the checkpoint keeps the
//! finished iterations, as for any failure) and the caller gets the exception itself, with its
//! traceback.

use crate::convert::{Recipe, channel_specs, dict_to_signals, err, lock, signals_to_dict, to_python, value_error};
use crate::estimate::RustEstimator;
use crate::learn::RustLaw;
use ilc_core::{
    ChannelSpec, EngineConfig, EstimateError, Estimator, InjectionPoint, InputLimits, IterationView, LearnError,
    LearningFilter, Observer, ObserverError, Plant, PlantError, PlantInfo, Problem, Signals, TrialCommand, TrialData,
};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::sync::{Arc, Mutex};

/// The first Python exception of a run, kept for the caller.
#[derive(Clone, Default)]
pub struct Raised(Arc<Mutex<Option<PyErr>>>);

impl Raised {
    /// Keeps `e` (the first one wins) and returns its message for the Rust error.
    pub(crate) fn keep(&self, e: PyErr) -> String {
        let msg = e.to_string();
        let mut slot = self.0.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some(e);
        }
        msg
    }

    /// The kept exception, if any.
    pub fn take(&self) -> Option<PyErr> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

/// A trial's command as Python sees it: `iteration`, `injection`, `reference` and `input`
/// (`{channel: array}`), `sample_time_s`, and `play()` = reference + input.
#[pyclass(module = "ilc", name = "TrialCommand", frozen)]
pub struct TrialCommandPy {
    pub(crate) inner: TrialCommand,
}

#[pymethods]
impl TrialCommandPy {
    /// The iteration k (0 = the first trial).
    #[getter]
    fn iteration(&self) -> usize {
        self.inner.iteration
    }

    /// Where the ILC input enters: "tool_reference" or "motor_reference".
    #[getter]
    fn injection(&self) -> &'static str {
        injection_name(self.inner.injection)
    }

    /// Sample time, s.
    #[getter]
    fn sample_time_s(&self) -> f64 {
        self.inner.reference.sample_time_s()
    }

    /// The reference r, `{channel: array}`.
    #[getter]
    fn reference<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        signals_to_dict(py, &self.inner.reference)
    }

    /// The ILC input u_k, `{channel: array}`.
    #[getter]
    fn input<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        signals_to_dict(py, &self.inner.input)
    }

    /// What the robot plays at the tool-reference injection point: r + u_k.
    fn play<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.play(None).map_err(err)?;
        signals_to_dict(py, &p)
    }

    /// Rebuilds a command from its JSON (what pickling writes; not for hand use).
    #[staticmethod]
    fn _from_json(text: &str) -> PyResult<Self> {
        Ok(Self {
            inner: serde_json::from_str(text).map_err(|e| value_error("TrialCommand", e))?,
        })
    }

    /// Pickles as its JSON (every sample, unit and name; NaN kept as ilc's JSON writes it).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let text = serde_json::to_string(&slf.get().inner).map_err(err)?;
        Recipe::new(slf.py(), Some("_from_json"), (text,))?.reduce(slf.as_any())
    }

    fn __repr__(&self) -> String {
        format!(
            "TrialCommand(iteration={}, injection={:?}, samples={})",
            self.inner.iteration,
            injection_name(self.inner.injection),
            self.inner.reference.len()
        )
    }
}

pub(crate) fn injection_name(i: InjectionPoint) -> &'static str {
    match i {
        InjectionPoint::ToolReference => "tool_reference",
        InjectionPoint::MotorReference => "motor_reference",
    }
}

pub(crate) fn injection_of(s: &str) -> PyResult<InjectionPoint> {
    match s {
        "tool_reference" => Ok(InjectionPoint::ToolReference),
        "motor_reference" => Ok(InjectionPoint::MotorReference),
        other => Err(value_error(
            "injection",
            format!("{other:?} is not \"tool_reference\" or \"motor_reference\""),
        )),
    }
}

/// A command for estimators that do not read it: the measured channels as reference, no input.
pub(crate) fn command_from(measured: &Signals) -> TrialCommand {
    TrialCommand {
        iteration: 0,
        reference: measured.clone(),
        input: measured.zeros_like(),
        injection: InjectionPoint::ToolReference,
    }
}

/// Reads a Python plant's `describe()`: a dict with `name`, `sample_time_s` (s, > 0),
/// `measured` and optional `truth` (channel names or `(name, unit)` pairs) and optional
/// `injection_points` (default `["tool_reference"]`).
fn plant_info(obj: &Bound<'_, PyAny>) -> PyResult<PlantInfo> {
    let d = obj.call_method0("describe")?;
    let d = d
        .cast::<PyDict>()
        .map_err(|_| PyTypeError::new_err("describe() must return a dict (name, sample_time_s, measured, truth)"))?;
    let get = |k: &str| d.get_item(k);
    let name: String = match get("name")? {
        Some(n) => n.extract()?,
        None => obj.get_type().name()?.to_string(),
    };
    let ts: f64 = get("sample_time_s")?
        .ok_or_else(|| value_error("describe()", "no sample_time_s"))?
        .extract()
        .map_err(|_| PyTypeError::new_err("describe(): sample_time_s must be a number (s)"))?;
    if !(ts.is_finite() && ts > 0.0) {
        return Err(value_error(
            "describe(): sample_time_s",
            format!("{ts} s must be positive"),
        ));
    }
    let measured = channel_specs(get("measured")?, "describe(): measured")?;
    if measured.is_empty() {
        return Err(value_error("describe(): measured", "no measured channel"));
    }
    let truth = channel_specs(get("truth")?, "describe(): truth")?;
    let injection_points = match get("injection_points")? {
        None => vec![InjectionPoint::ToolReference],
        Some(v) => v
            .extract::<Vec<String>>()?
            .iter()
            .map(|s| injection_of(s))
            .collect::<PyResult<_>>()?,
    };
    Ok(PlantInfo {
        name,
        sample_time_s: ts,
        injection_points,
        measured,
        truth,
    })
}

fn units(specs: &[ChannelSpec]) -> Vec<(String, String)> {
    specs.iter().map(|c| (c.name.clone(), c.unit.clone())).collect()
}

/// Checks that `s` holds exactly the channels of `specs`, in any order, and puts them in
/// `specs`' order.
fn exactly(s: Signals, specs: &[ChannelSpec], what: &str) -> Result<Signals, String> {
    let names: Vec<&str> = specs.iter().map(|c| c.name.as_str()).collect();
    let got: Vec<&str> = s.names().collect();
    let mut sorted_names = names.clone();
    let mut sorted_got = got.clone();
    sorted_names.sort_unstable();
    sorted_got.sort_unstable();
    if sorted_names != sorted_got {
        return Err(format!(
            "run_trial returned {what} channels {got:?}, describe() promised {names:?}"
        ));
    }
    s.select(&names).map_err(|e| e.to_string())
}

/// Any Python object with `describe()` and `run_trial(command)` as a [`Plant`].
///
/// `run_trial` returns `{"measured": {...}, "truth": {...} | None, "diagnostics": {...}}` or a
/// tuple `(measured, truth)`, each `{channel: array}` of the trial's length.
pub struct PyPlant {
    obj: Py<PyAny>,
    info: PlantInfo,
    raised: Raised,
}

impl PyPlant {
    /// Wraps `obj`, reading its `describe()` once.
    pub fn new(obj: &Bound<'_, PyAny>, raised: Raised) -> PyResult<Self> {
        for m in ["describe", "run_trial"] {
            if !obj.hasattr(m)? {
                return Err(PyTypeError::new_err(format!(
                    "a plant needs describe() and run_trial(command); {} has no {m}()",
                    obj.get_type().name()?
                )));
            }
        }
        Ok(Self {
            info: plant_info(obj)?,
            obj: obj.clone().unbind(),
            raised,
        })
    }

    fn trial(&self, py: Python<'_>, cmd: &TrialCommand) -> PyResult<Result<TrialData, String>> {
        let c = Py::new(py, TrialCommandPy { inner: cmd.clone() })?;
        let out = self.obj.bind(py).call_method1("run_trial", (c,))?;
        let ts = self.info.sample_time_s;
        let (measured, truth, diagnostics) = if let Ok(d) = out.cast::<PyDict>() {
            let measured = d
                .get_item("measured")?
                .ok_or_else(|| PyTypeError::new_err("run_trial() returned a dict without \"measured\""))?;
            let truth = d.get_item("truth")?.filter(|t| !t.is_none());
            let diagnostics: std::collections::BTreeMap<String, f64> = match d.get_item("diagnostics")? {
                Some(v) if !v.is_none() => v.extract()?,
                _ => Default::default(),
            };
            (measured, truth, diagnostics)
        } else if let Ok(t) = out.cast::<PyTuple>() {
            if t.len() != 2 {
                return Err(PyTypeError::new_err(
                    "run_trial() returned a tuple; expected (measured, truth)",
                ));
            }
            let truth = Some(t.get_item(1)?).filter(|v| !v.is_none());
            (t.get_item(0)?, truth, Default::default())
        } else {
            return Err(PyTypeError::new_err(format!(
                "run_trial() must return a dict {{\"measured\": ..., \"truth\": ...}} or a tuple (measured, truth), not {}",
                out.get_type().name()?
            )));
        };
        let measured = dict_to_signals(&measured, ts, &units(&self.info.measured), "run_trial() measured")?;
        let truth = truth
            .map(|t| dict_to_signals(&t, ts, &units(&self.info.truth), "run_trial() truth"))
            .transpose()?;
        let measured = match exactly(measured, &self.info.measured, "measured") {
            Ok(m) => m,
            Err(e) => return Ok(Err(e)),
        };
        let truth = match truth {
            Some(t) if !self.info.truth.is_empty() => match exactly(t, &self.info.truth, "truth") {
                Ok(t) => Some(t),
                Err(e) => return Ok(Err(e)),
            },
            other => other,
        };
        let mut data = TrialData::new(measured, truth);
        data.diagnostics = diagnostics;
        Ok(Ok(data))
    }
}

impl Plant for PyPlant {
    fn describe(&self) -> PlantInfo {
        self.info.clone()
    }

    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        Python::attach(|py| match self.trial(py, cmd) {
            Ok(Ok(data)) => Ok(data),
            Ok(Err(reason)) => Err(PlantError::Failed(reason)),
            Err(e) => Err(PlantError::Failed(format!("Python: {}", self.raised.keep(e)))),
        })
    }
}

/// Any Python object with `estimate(command, measured)` (returning `{channel: array}`) and
/// optionally `name` as an [`Estimator`].
pub struct PyEstimator {
    obj: Py<PyAny>,
    name: String,
    raised: Raised,
}

impl PyEstimator {
    fn new(obj: &Bound<'_, PyAny>, raised: Raised) -> PyResult<Self> {
        if !obj.hasattr("estimate")? {
            return Err(PyTypeError::new_err(format!(
                "an estimator needs estimate(command, measured); {} has none",
                obj.get_type().name()?
            )));
        }
        Ok(Self {
            name: display_name(obj)?,
            obj: obj.clone().unbind(),
            raised,
        })
    }
}

/// `obj.name` (an attribute or a method) or its class name.
fn display_name(obj: &Bound<'_, PyAny>) -> PyResult<String> {
    match obj.getattr("name") {
        Ok(n) if n.is_callable() => n.call0()?.extract(),
        Ok(n) => n.extract(),
        Err(_) => Ok(obj.get_type().name()?.to_string()),
    }
}

impl Estimator for PyEstimator {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn estimate(&mut self, cmd: &TrialCommand, measured: &Signals) -> Result<Signals, EstimateError> {
        Python::attach(|py| {
            let run = || -> PyResult<Signals> {
                let c = Py::new(py, TrialCommandPy { inner: cmd.clone() })?;
                let out = self
                    .obj
                    .bind(py)
                    .call_method1("estimate", (c, signals_to_dict(py, measured)?))?;
                dict_to_signals(&out, measured.sample_time_s(), &[], "estimate()")
            };
            run().map_err(|e| EstimateError::Failed(format!("Python: {}", self.raised.keep(e))))
        })
    }
}

/// Any Python object with `update(u, e)` (each `{channel: array}`, returning the next u) and
/// optionally `name` as a [`LearningFilter`].
pub struct PyLaw {
    obj: Py<PyAny>,
    name: String,
    raised: Raised,
}

impl LearningFilter for PyLaw {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn update(&mut self, u: &Signals, error: &Signals) -> Result<Signals, LearnError> {
        Python::attach(|py| {
            let run = || -> PyResult<Signals> {
                let out = self
                    .obj
                    .bind(py)
                    .call_method1("update", (signals_to_dict(py, u)?, signals_to_dict(py, error)?))?;
                let units: Vec<(String, String)> =
                    u.channels().iter().map(|c| (c.name.clone(), c.unit.clone())).collect();
                dict_to_signals(&out, u.sample_time_s(), &units, "update()")
            };
            run().map_err(|e| LearnError::Failed(format!("Python: {}", self.raised.keep(e))))
        })
    }
}

/// The linear plant `y_i = G_i (r_i + u_i) + noise` per channel (a Rust plant, seeded): what a
/// Python plant is compared with.
#[pyclass(module = "ilc", name = "LtiPlant")]
pub struct LtiPlantPy {
    inner: Mutex<ilc_core::LtiPlant>,
    recipe: Recipe,
}

#[pymethods]
impl LtiPlantPy {
    /// One `TransferOperator` per channel in `channels` (names), sampled every
    /// `sample_time_s` s, white measurement noise of σ `noise_std` (the channel's unit), `seed`.
    #[new]
    #[pyo3(signature = (operators, channels, sample_time_s, noise_std = 0.0, seed = 0))]
    fn new(
        py: Python<'_>,
        operators: Vec<PyRef<'_, crate::dsp::TransferOperator>>,
        channels: Vec<String>,
        sample_time_s: f64,
        noise_std: f64,
        seed: u64,
    ) -> PyResult<Self> {
        let ops = crate::learn::model_list(&operators)?;
        let recipe = Recipe::new(py, None, (ops, channels.clone(), sample_time_s, noise_std, seed))?;
        if operators.len() != channels.len() {
            return Err(value_error(
                "operators",
                format!("{} operators for {} channels", operators.len(), channels.len()),
            ));
        }
        if !(sample_time_s.is_finite() && sample_time_s > 0.0) {
            return Err(value_error(
                "sample_time_s",
                format!("{sample_time_s} s must be positive"),
            ));
        }
        if !(noise_std.is_finite() && noise_std >= 0.0) {
            return Err(value_error("noise_std", format!("{noise_std} must be finite and ≥ 0")));
        }
        let layout = channels.iter().map(|c| ChannelSpec::new(c.clone(), "")).collect();
        let ops = operators.iter().map(|o| o.inner.clone()).collect();
        Ok(Self {
            inner: Mutex::new(ilc_core::LtiPlant::new(ops, layout, sample_time_s, noise_std, seed)),
            recipe,
        })
    }

    /// Pickles as the constructor call it was made by (its noise depends only on the seed and
    /// the trial's iteration, so the copy plays the same trials).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        slf.borrow().recipe.reduce(slf.as_any())
    }

    /// The plant's description (as a Python plant's `describe()`).
    fn describe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let info = lock(&self.inner, "LtiPlant")?.describe();
        to_python(py, &info)
    }

    /// One trial: `{"measured": ..., "truth": ...}`.
    fn run_trial<'py>(&self, py: Python<'py>, command: PyRef<'py, TrialCommandPy>) -> PyResult<Bound<'py, PyDict>> {
        let mut plant = lock(&self.inner, "LtiPlant")?;
        let plant: &mut ilc_core::LtiPlant = &mut plant;
        let cmd = command.inner.clone();
        let data = py.detach(|| plant.run_trial(&cmd)).map_err(err)?;
        trial_dict(py, &data)
    }
}

pub(crate) fn trial_dict<'py>(py: Python<'py>, data: &TrialData) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("measured", signals_to_dict(py, &data.measured)?)?;
    match &data.truth {
        Some(t) => d.set_item("truth", signals_to_dict(py, t)?)?,
        None => d.set_item("truth", py.None())?,
    }
    d.set_item("diagnostics", data.diagnostics.clone())?;
    Ok(d)
}

/// What a run keeps of each iteration for the caller.
struct Kept {
    k: usize,
    input: Signals,
    measured: Signals,
    truth: Option<Signals>,
    estimate: Signals,
    error: Signals,
}

/// Which iterations' signals `run_engine` hands back.
#[derive(Clone, Copy, PartialEq)]
enum Keep {
    All,
    Last,
    None,
}

fn keep_of(keep: &str) -> PyResult<Keep> {
    match keep {
        "all" => Ok(Keep::All),
        "last" => Ok(Keep::Last),
        "none" => Ok(Keep::None),
        other => Err(value_error(
            "keep",
            format!("{other:?} is not \"all\", \"last\" or \"none\""),
        )),
    }
}

struct Collect {
    keep: Keep,
    kept: Vec<Kept>,
}

impl Observer for Collect {
    fn on_iteration(&mut self, v: &IterationView<'_>) -> Result<(), ObserverError> {
        if self.keep == Keep::None {
            return Ok(());
        }
        if self.keep == Keep::Last {
            // Memory stays one iteration's signals however long the run.
            self.kept.clear();
        }
        self.kept.push(Kept {
            k: v.record.k,
            input: v.command.input.clone(),
            measured: v.trial.measured.clone(),
            truth: v.trial.truth.clone(),
            estimate: v.estimate.clone(),
            error: v.error.clone(),
        });
        Ok(())
    }
}

/// A plant that looks for Python's signals (Ctrl-C) before each trial: a run on a Rust plant
/// never returns to Python until it ends, so without this KeyboardInterrupt waited for the
/// whole run. An interrupt stops the run between trials, the finished iterations in the
/// checkpoint, and comes out of `run_engine` as the KeyboardInterrupt it was.
struct Interruptible<'a> {
    plant: &'a mut (dyn Plant + Send),
    raised: Raised,
}

impl Plant for Interruptible<'_> {
    fn describe(&self) -> PlantInfo {
        self.plant.describe()
    }

    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        if let Err(e) = Python::attach(|py| py.check_signals()) {
            return Err(PlantError::Failed(self.raised.keep(e)));
        }
        self.plant.run_trial(cmd)
    }
}

enum AnyPlant<'a> {
    Rust(&'a mut ilc_core::LtiPlant),
    Python(PyPlant),
}

impl AnyPlant<'_> {
    fn as_plant(&mut self) -> &mut (dyn Plant + Send) {
        match self {
            AnyPlant::Rust(p) => *p,
            AnyPlant::Python(p) => p,
        }
    }
}

/// Runs the ILC iterations of the paper's loop (eq. 3–6 with the estimate of eq. 10/11) on
/// `plant`: `u_{k+1} = law.update(u_k, r − ẑ_k)` for `iterations` iterations after the first
/// trial. `plant` is an `LtiPlant` or any Python object with `describe()` and
/// `run_trial(command)`; `law` a `Law` or any object with `update(u, e)`; `estimator` an
/// `Estimator`, any object with `estimate(command, measured)`, or None (the measured channels
/// named as the reference's). With `checkpoint` (a file path) each finished iteration is saved
/// there and `resume=True` continues from it. Returns a dict: `records` (one per iteration, as
/// in report.json), `stop`, `best_k`, `best_input`, `last_input` and `signals` (per iteration
/// run here: `input`, `measured`, `truth`, `estimate`, `error`). `keep` says which
/// iterations' signals are kept: "all" (the default), "last" (memory of one iteration however
/// long the run) or "none" (the records only).
#[pyfunction]
#[pyo3(
    signature = (plant, reference, law, estimator = None, iterations = 10, injection = "tool_reference", checkpoint = None, resume = false, divergence_factor = Some(2.0), tolerance_rms = None, max_abs = None, max_step = None, keep = "all"),
    text_signature = "(plant, reference, law, estimator=None, iterations=10, injection='tool_reference', checkpoint=None, resume=False, divergence_factor=2.0, tolerance_rms=None, max_abs=None, max_step=None, keep='all')"
)]
#[allow(clippy::too_many_arguments)]
pub fn run_engine<'py>(
    py: Python<'py>,
    plant: &Bound<'py, PyAny>,
    reference: &Bound<'py, PyAny>,
    law: &Bound<'py, PyAny>,
    estimator: Option<&Bound<'py, PyAny>>,
    iterations: usize,
    injection: &str,
    checkpoint: Option<std::path::PathBuf>,
    resume: bool,
    divergence_factor: Option<f64>,
    tolerance_rms: Option<f64>,
    max_abs: Option<f64>,
    max_step: Option<f64>,
    keep: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let raised = Raised::default();
    let injection = injection_of(injection)?;
    let keep = keep_of(keep)?;
    // The Rust objects stay borrowed (and locked) for the run; the closure gets `Send` views.
    let rust_plant = plant.cast::<LtiPlantPy>().ok().map(|p| p.borrow());
    let mut rust_plant_guard = rust_plant.as_ref().map(|p| lock(&p.inner, "LtiPlant")).transpose()?;
    let mut any_plant = match rust_plant_guard.as_mut() {
        Some(g) => AnyPlant::Rust(g),
        None => AnyPlant::Python(PyPlant::new(plant, raised.clone())?),
    };
    let info = any_plant.as_plant().describe();
    let reference = dict_to_signals(reference, info.sample_time_s, &units(&info.measured), "reference")?;
    if resume && checkpoint.is_none() {
        return Err(value_error("resume", "needs a checkpoint file to resume from"));
    }

    let rust_law = law.cast::<RustLaw>().ok().map(|l| l.borrow());
    let mut rust_law_guard = rust_law.as_ref().map(|l| lock(&l.inner, "Law")).transpose()?;
    let mut py_law = match rust_law_guard {
        Some(_) => None,
        None => {
            if !law.hasattr("update")? {
                return Err(PyTypeError::new_err(format!(
                    "a law needs update(u, e); {} has none",
                    law.get_type().name()?
                )));
            }
            Some(PyLaw {
                name: display_name(law)?,
                obj: law.clone().unbind(),
                raised: raised.clone(),
            })
        }
    };
    let law: &mut (dyn LearningFilter + Send) = match (rust_law_guard.as_mut(), py_law.as_mut()) {
        (Some(g), _) => &mut ***g,
        (None, Some(p)) => p,
        (None, None) => unreachable!("one of the two is set"),
    };

    let rust_est = estimator
        .and_then(|e| e.cast::<RustEstimator>().ok())
        .map(|e| e.borrow());
    let mut rust_est_guard = rust_est.as_ref().map(|e| lock(&e.inner, "Estimator")).transpose()?;
    let mut py_est = match (estimator, rust_est_guard.is_some()) {
        (Some(e), false) if !e.is_none() => Some(PyEstimator::new(e, raised.clone())?),
        _ => None,
    };
    let mut measured = ilc_core::MeasuredChannels::same_names(reference.names().map(String::from));
    let estimator: &mut (dyn Estimator + Send) = match (rust_est_guard.as_mut(), py_est.as_mut()) {
        (Some(g), _) => &mut ***g,
        (None, Some(p)) => p,
        (None, None) => &mut measured,
    };

    let problem = Problem::tracking(reference, injection);
    let config = EngineConfig {
        iterations,
        tolerance_rms,
        divergence_factor,
        limits: InputLimits {
            max_abs,
            max_step,
            ..InputLimits::default()
        },
    };
    let mut plant = Interruptible {
        plant: any_plant.as_plant(),
        raised: raised.clone(),
    };
    let outcome = py.detach(move || {
        let mut engine = ilc_core::Engine::new(problem, config)?;
        if let Some(c) = checkpoint {
            engine = engine.with_checkpoint(c).resuming(resume);
        }
        let mut collect = Collect { keep, kept: Vec::new() };
        let result = engine.run(&mut plant, estimator, law, &mut collect)?;
        Ok::<_, ilc_core::EngineError>((result, collect))
    });
    let (result, collect) = match outcome {
        Ok(r) => r,
        Err(e) => {
            let from_estimator = rust_est.as_ref().and_then(|r| r.raised.as_ref()).and_then(|r| r.take());
            return Err(match raised.take().or(from_estimator) {
                Some(py_err) => py_err,
                None => err(e),
            });
        }
    };
    let out = PyDict::new(py);
    out.set_item("records", to_python(py, &result.records)?)?;
    out.set_item("stop", result.stop.to_string())?;
    out.set_item("best_k", result.best_k)?;
    out.set_item("best_input", signals_to_dict(py, &result.best_input)?)?;
    out.set_item("last_input", signals_to_dict(py, &result.last_input)?)?;
    let signals = pyo3::types::PyList::empty(py);
    for k in &collect.kept {
        let d = PyDict::new(py);
        d.set_item("k", k.k)?;
        d.set_item("input", signals_to_dict(py, &k.input)?)?;
        d.set_item("measured", signals_to_dict(py, &k.measured)?)?;
        match &k.truth {
            Some(t) => d.set_item("truth", signals_to_dict(py, t)?)?,
            None => d.set_item("truth", py.None())?,
        }
        d.set_item("estimate", signals_to_dict(py, &k.estimate)?)?;
        d.set_item("error", signals_to_dict(py, &k.error)?)?;
        signals.append(d)?;
    }
    out.set_item("signals", signals)?;
    Ok(out)
}

/// A Python object as a [`Plant`] for the workbench (`run_experiment(plant=...)`).
pub(crate) fn python_plant(obj: &Bound<'_, PyAny>, raised: Raised) -> PyResult<PyPlant> {
    PyPlant::new(obj, raised)
}
