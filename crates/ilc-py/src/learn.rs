//! Learning laws: P-type, model-inverse, gradient (Q/L, eq. 3), norm-optimal (lifted and
//! Riccati), the criterion of eq. 8 as arrays, and the lifted finite-trial checks.

use crate::convert::{Recipe, array, dict_to_signals, err, lock, signals_to_dict, value_error, vec_of};
use crate::dsp::TransferOperator;
use ilc_core::{LearnError, LearningFilter};
use ilc_learn::{Criterion, NormOptimal, NormOptimalWeights, QLearning, RiccatiNormOptimal, WeightProfile};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;

/// A law's implementation: a Q/L law keeps its type for the criterion and the lifted checks.
pub(crate) enum LawImpl {
    Q(QLearning),
    Other(Box<dyn LearningFilter + Send>),
}

impl std::ops::Deref for LawImpl {
    type Target = dyn LearningFilter + Send;
    fn deref(&self) -> &Self::Target {
        match self {
            LawImpl::Q(q) => q,
            LawImpl::Other(o) => o.as_ref(),
        }
    }
}

impl std::ops::DerefMut for LawImpl {
    fn deref_mut(&mut self) -> &mut Self::Target {
        match self {
            LawImpl::Q(q) => q,
            LawImpl::Other(o) => o.as_mut(),
        }
    }
}

/// A learning law of the framework: `update(u, e, sample_time_s)` from Python, or the engine's
/// law in `run_engine`.
#[pyclass(module = "ilc", name = "Law")]
pub struct RustLaw {
    pub(crate) inner: Mutex<LawImpl>,
    recipe: Recipe,
}

fn q_of(q_cutoff_hz: Option<f64>, q_order: usize) -> Option<(usize, f64)> {
    q_cutoff_hz.map(|c| (q_order, c))
}

fn models(ms: &[PyRef<'_, TransferOperator>]) -> PyResult<Vec<ilc_dsp::TransferOperator>> {
    if ms.is_empty() {
        return Err(value_error("models", "one model per channel, none given"));
    }
    Ok(ms.iter().map(|m| m.inner.clone()).collect())
}

impl RustLaw {
    fn q(q: Result<QLearning, LearnError>, recipe: PyResult<Recipe>) -> PyResult<Self> {
        Ok(Self {
            inner: Mutex::new(LawImpl::Q(q.map_err(err)?)),
            recipe: recipe?,
        })
    }

    fn other(
        law: Result<impl LearningFilter + Send + 'static, LearnError>,
        recipe: PyResult<Recipe>,
    ) -> PyResult<Self> {
        Ok(Self {
            inner: Mutex::new(LawImpl::Other(Box::new(law.map_err(err)?))),
            recipe: recipe?,
        })
    }
}

/// The models as Python objects (equal copies), for a recipe.
pub(crate) fn model_list(ms: &[PyRef<'_, TransferOperator>]) -> PyResult<Vec<Py<TransferOperator>>> {
    ms.iter().map(|m| Py::new(m.py(), (**m).clone())).collect()
}

fn weights(error: f64, input: f64, change: f64) -> NormOptimalWeights {
    NormOptimalWeights { error, input, change }
}

#[pymethods]
impl RustLaw {
    /// P-type ILC `u+ = Q(u + γ q^δ e)` (eq. 3 with L = γ q^δ), Q a zero-phase Butterworth of
    /// `q_order` at `q_cutoff_hz` (Hz; None: Q = 1) at sample rate `fs_hz`.
    #[staticmethod]
    #[pyo3(signature = (gamma, fs_hz, delta = 0, q_cutoff_hz = None, q_order = 2))]
    fn p_type(
        py: Python<'_>,
        gamma: f64,
        fs_hz: f64,
        delta: i64,
        q_cutoff_hz: Option<f64>,
        q_order: usize,
    ) -> PyResult<Self> {
        Self::q(
            QLearning::p_type(gamma, delta, q_of(q_cutoff_hz, q_order), fs_hz),
            Recipe::new(py, Some("p_type"), (gamma, fs_hz, delta, q_cutoff_hz, q_order)),
        )
    }

    /// Model-inverse ILC `u+ = Q(u + γ G_i⁻¹ e)` per channel (stable inverse of each model).
    #[staticmethod]
    #[pyo3(signature = (models, gamma, fs_hz, q_cutoff_hz = None, q_order = 2))]
    fn model_inverse(
        py: Python<'_>,
        models: Vec<PyRef<'_, TransferOperator>>,
        gamma: f64,
        fs_hz: f64,
        q_cutoff_hz: Option<f64>,
        q_order: usize,
    ) -> PyResult<Self> {
        let recipe = Recipe::new(
            py,
            Some("model_inverse"),
            (model_list(&models)?, gamma, fs_hz, q_cutoff_hz, q_order),
        );
        let models = self::models(&models)?;
        Self::q(
            QLearning::model_inverse_per_channel(&models, gamma, q_of(q_cutoff_hz, q_order), fs_hz),
            recipe,
        )
    }

    /// Gradient ILC `u+ = Q(u + γ G_iᵀ e)` per channel.
    #[staticmethod]
    #[pyo3(signature = (models, gamma, fs_hz, q_cutoff_hz = None, q_order = 2))]
    fn gradient(
        py: Python<'_>,
        models: Vec<PyRef<'_, TransferOperator>>,
        gamma: f64,
        fs_hz: f64,
        q_cutoff_hz: Option<f64>,
        q_order: usize,
    ) -> PyResult<Self> {
        let recipe = Recipe::new(
            py,
            Some("gradient"),
            (model_list(&models)?, gamma, fs_hz, q_cutoff_hz, q_order),
        );
        Self::q(
            QLearning::gradient(&self::models(&models)?, gamma, q_of(q_cutoff_hz, q_order), fs_hz),
            recipe,
        )
    }

    /// Norm-optimal ILC on the lifted models over `samples` samples: minimises
    /// `error·‖e_{k+1}‖² + input·‖u_{k+1}‖² + change·‖u_{k+1} − u_k‖²` (a Cholesky solve, O(N²)
    /// memory).
    #[staticmethod]
    #[pyo3(signature = (models, samples, error = 1.0, input = 0.0, change = 1e-3))]
    fn norm_optimal(
        py: Python<'_>,
        models: Vec<PyRef<'_, TransferOperator>>,
        samples: usize,
        error: f64,
        input: f64,
        change: f64,
    ) -> PyResult<Self> {
        let recipe = Recipe::new(
            py,
            Some("norm_optimal"),
            (model_list(&models)?, samples, error, input, change),
        );
        let ms = self::models(&models)?;
        // The Cholesky factorisation is O(N³): without the GIL, and refused up front when its
        // matrices would not fit (ilc_learn's memory check).
        let law = py.detach(|| NormOptimal::per_channel(&ms, samples, weights(error, input, change)));
        Self::other(law, recipe)
    }

    /// The same norm-optimal update by a Riccati recursion: O(N) time and memory, any trial
    /// length.
    #[staticmethod]
    #[pyo3(signature = (models, samples, error = 1.0, input = 0.0, change = 1e-3))]
    fn riccati(
        py: Python<'_>,
        models: Vec<PyRef<'_, TransferOperator>>,
        samples: usize,
        error: f64,
        input: f64,
        change: f64,
    ) -> PyResult<Self> {
        let recipe = Recipe::new(
            py,
            Some("riccati"),
            (model_list(&models)?, samples, error, input, change),
        );
        let ms = self::models(&models)?;
        let profile = WeightProfile::uniform(weights(error, input, change), ms.len(), samples).map_err(err)?;
        Self::other(RiccatiNormOptimal::per_channel(&ms, &profile), recipe)
    }

    /// Pickles as the constructor call it was made by (for Dask and multiprocessing).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        slf.borrow().recipe.reduce(slf.as_any())
    }

    /// The law's description in reports.
    #[getter]
    fn name(&self) -> PyResult<String> {
        Ok(lock(&self.inner, "Law")?.name())
    }

    /// The next input `u_{k+1}` from `u_k` and the error `e_k` (each `{channel: array}`, sampled
    /// every `sample_time_s` s).
    fn update<'py>(
        &self,
        py: Python<'py>,
        u: &Bound<'py, PyAny>,
        e: &Bound<'py, PyAny>,
        sample_time_s: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        if !(sample_time_s.is_finite() && sample_time_s > 0.0) {
            return Err(value_error(
                "sample_time_s",
                format!("{sample_time_s} s must be positive"),
            ));
        }
        let u = dict_to_signals(u, sample_time_s, &[], "u")?;
        let e = dict_to_signals(e, sample_time_s, &[], "e")?;
        u.check_finite().map_err(|x| value_error("u", x))?;
        e.check_finite().map_err(|x| value_error("e", x))?;
        let mut guard = lock(&self.inner, "Law")?;
        let law: &mut (dyn LearningFilter + Send) = &mut **guard;
        let next = py.detach(|| law.update(&u, &e)).map_err(err)?;
        signals_to_dict(py, &next)
    }

    /// The convergence criterion of eq. 8 for channel `channel` on `model` T at `freqs_hz`
    /// (Hz), sample rate `fs_hz`: a dict of arrays `freq_hz`, `magnitude` = |Q(1 − L T)|,
    /// `magnitude_without_q` = |1 − L T|, `q_magnitude` = |Q| (the paper's Fig. 12), and
    /// `max` the largest magnitude and `max_freq_hz` where it is (Hz). Q/L laws only.
    #[pyo3(signature = (model, freqs_hz, fs_hz, channel = 0))]
    fn criterion<'py>(
        &self,
        py: Python<'py>,
        model: PyRef<'py, TransferOperator>,
        freqs_hz: &Bound<'py, PyAny>,
        fs_hz: f64,
        channel: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let f = vec_of(freqs_hz, "freqs_hz")?;
        let guard = lock(&self.inner, "Law")?;
        let LawImpl::Q(q) = &*guard else {
            return Err(value_error(
                "criterion",
                "for Q/L laws (P-type, model-inverse, gradient); norm-optimal ILC is monotone on its model by construction",
            ));
        };
        let c = Criterion::siso(q.q(), q.l_for(channel), &model.inner, &f, fs_hz);
        criterion_dict(py, &c)
    }

    /// The lifted finite-trial checks of a Q/L law on `model` over `samples` samples, matrix
    /// free: `norm` = ‖Q(I − L T)‖₂ (Lanczos, never above the norm) and `norm_upper_bound`
    /// (never below it), `monotone` = the bound is below 1 (monotone convergence in the 2-norm,
    /// decided on the side of caution), `radius` = ρ(Q(I − L T)) (below 1: convergence), with
    /// whether each estimate converged.
    #[pyo3(signature = (model, samples, channel = 0))]
    fn lifted_check<'py>(
        &self,
        py: Python<'py>,
        model: PyRef<'py, TransferOperator>,
        samples: usize,
        channel: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let guard = lock(&self.inner, "Law")?;
        let LawImpl::Q(q) = &*guard else {
            return Err(value_error(
                "lifted_check",
                "for Q/L laws (P-type, model-inverse, gradient)",
            ));
        };
        let t = model.inner.clone();
        let (norm, radius) = py
            .detach(|| {
                let norm = ilc_learn::lifted::q_learning_norm_matrix_free(q, channel, &t, samples, 1e-9, 20_000)?;
                let radius = ilc_learn::lifted::q_learning_radius_matrix_free(q, channel, &t, samples, 1e-9)?;
                Ok::<_, ilc_core::LearnError>((norm, radius))
            })
            .map_err(err)?;
        let d = PyDict::new(py);
        d.set_item("norm", norm.spectral_norm)?;
        d.set_item("norm_upper_bound", norm.upper_bound)?;
        d.set_item("norm_converged", norm.converged)?;
        d.set_item("monotone", norm.monotone())?;
        d.set_item("radius", radius.0)?;
        d.set_item("radius_converged", radius.1)?;
        Ok(d)
    }
}

fn criterion_dict<'py>(py: Python<'py>, c: &Criterion) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("freq_hz", array(py, c.freq_hz.clone()))?;
    d.set_item("magnitude", array(py, c.magnitude.clone()))?;
    d.set_item("magnitude_without_q", array(py, c.magnitude_without_q.clone()))?;
    d.set_item("q_magnitude", array(py, c.q_magnitude.clone()))?;
    let (max, at) = c.max();
    d.set_item("max", max)?;
    d.set_item("max_freq_hz", at)?;
    Ok(d)
}
