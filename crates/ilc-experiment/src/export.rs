//! A finished run as one MATLAB (`run.mat`) or NumPy (`run.npz`) file, from its folder: every
//! iteration's signals with their units, the per-iteration records, the run's labels and the
//! design (models, eq. 8 curves, the measured response).

use crate::{Design, ExperimentError};
use ilc_core::export::{MatValue, NpyArray, mat_file, mat_name, npz};
use ilc_core::report::{Report, ReportError, SignalTable, signal_file};
use ilc_core::{IterationRecord, PerChannel};
use std::path::Path;

/// A file format of [`export`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// MATLAB level-5 MAT-file, `run.mat`: variables `run`, `design`, `iterations` (a 1 × K
    /// struct array: `iterations(k+1).signals.eps.x`, `iterations(k+1).units.eps.x`, …).
    Mat,
    /// NumPy archive, `run.npz`: `meta` (JSON: labels, units, the whole design) and its scalars
    /// as typed 0-d arrays (`meta.seed` int64, `meta.sample_time_s` float64, `meta.robot`, …),
    /// `k`, the records per iteration (`tool_error_percent.x`, …), `table3_percent.AXIS`,
    /// `iter_K/GROUP.CHANNEL` per signal, `unit.NAME` (the unit of the record `NAME` or of
    /// the signal `GROUP.CHANNEL` in every iteration), and the design's curves
    /// (`design/CHANNEL/freq_hz`, …).
    Npz,
    /// One long-format table, `run_long.csv`: a row per iteration, sample and channel —
    /// `iteration,t_s,group,channel,unit,value` — what `pandas.read_csv` and R's `read.csv`
    /// take as they are (`df.pivot_table`, `groupby`).
    Long,
}

impl Format {
    /// The file it writes in the run folder.
    pub fn file_name(self) -> &'static str {
        match self {
            Self::Mat => "run.mat",
            Self::Npz => "run.npz",
            Self::Long => "run_long.csv",
        }
    }
}

fn err(dir: &Path, f: Format, e: impl std::fmt::Display) -> ExperimentError {
    ReportError::at(&dir.join(f.file_name()), e).into()
}

fn signals(dir: &Path, report: &Report) -> Result<Vec<(usize, SignalTable)>, ExperimentError> {
    report
        .iterations
        .iter()
        .map(|r| Ok((r.k, SignalTable::read(&dir.join("signals").join(signal_file(r.k)))?)))
        .collect()
}

/// The bytes of the run in `dir` as `format`.
pub fn export(dir: &Path, report: &Report, design: &Design, format: Format) -> Result<Vec<u8>, ExperimentError> {
    let tables = signals(dir, report)?;
    match format {
        Format::Mat => {
            let vars = vec![
                ("run".to_owned(), mat_run(report)),
                ("design".to_owned(), mat_design(design)),
                ("iterations".to_owned(), mat_iterations(&report.iterations, &tables)),
            ];
            let what = format!(
                "ilc run {} on {}; models q^shift*B/A, shift<0 = delay",
                report.case, report.robot
            );
            mat_file(&what, &vars).map_err(|e| err(dir, format, e))
        }
        Format::Npz => {
            let arrays = npz_arrays(report, design, &tables).map_err(|e| err(dir, format, e))?;
            npz(&arrays).map_err(|e| err(dir, format, e))
        }
        Format::Long => Ok(long_csv(&tables)),
    }
}

/// `s` as a CSV field: quoted (quotes doubled) only where it must be.
fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

/// The long-format table of every iteration's signals (numbers as shortest round-trip text).
fn long_csv(tables: &[(usize, SignalTable)]) -> Vec<u8> {
    let rows: usize = tables
        .iter()
        .map(|(_, t)| t.columns.len() * t.columns.first().map_or(0, Vec::len))
        .sum();
    let mut out = Vec::with_capacity(40 * rows + 64);
    out.extend_from_slice(b"iteration,t_s,group,channel,unit,value\n");
    let mut num = zmij::Buffer::new();
    for (k, t) in tables {
        let time = t.column("t_s").unwrap_or_default();
        let k = format!("{k},");
        for (g, c) in t.channels() {
            let head = format!("{},{},{}", csv_field(g), csv_field(c.name), csv_field(c.unit));
            for (ts, v) in time.iter().zip(c.values) {
                out.extend_from_slice(k.as_bytes());
                out.extend_from_slice(num.format(*ts).as_bytes());
                out.push(b',');
                out.extend_from_slice(head.as_bytes());
                out.push(b',');
                out.extend_from_slice(num.format(*v).as_bytes());
                out.push(b'\n');
            }
        }
    }
    out
}

/// How to read a model's `b`, `a` and `shift`, in the file itself (a reader of the file alone
/// has no rustdoc): the sign of `shift` is the one convention users get backwards.
pub const MODEL_CONVENTION: &str = "G(q) = q^shift * B(q^-1) / A(q^-1); b and a are the coefficients of B and A in increasing powers of q^-1 (a(1) = 1); shift < 0 is a delay of -shift samples (the paper's Gm = q^-5 0.03/(1 - 0.97 q^-1) has shift = -5), shift > 0 an advance (L = gamma q^delta)";

fn text(s: &str) -> MatValue {
    MatValue::Char(s.to_owned())
}

fn per_channel(m: &PerChannel) -> MatValue {
    MatValue::record(m.iter().map(|(k, v)| (mat_name(k), MatValue::scalar(*v))).collect())
}

fn mat_run(r: &Report) -> MatValue {
    MatValue::record(vec![
        ("robot".into(), text(&r.robot)),
        ("case_label".into(), text(&r.case)),
        ("estimator".into(), text(&r.estimator)),
        ("learning".into(), text(&r.learning)),
        ("seed".into(), MatValue::scalar(r.seed as f64)),
        ("sample_time_s".into(), MatValue::scalar(r.sample_time)),
        ("samples".into(), MatValue::scalar(r.samples as f64)),
        ("stop".into(), text(&r.stop.to_string())),
        ("best_k".into(), MatValue::scalar(r.best_k as f64)),
        ("table3_percent".into(), per_channel(&r.table3)),
    ])
}

fn mat_design(d: &Design) -> MatValue {
    let id = &d.identified;
    let channels = id
        .channels
        .iter()
        .enumerate()
        .map(|(i, ch)| {
            let mut f: Vec<(String, MatValue)> = vec![
                ("b".into(), MatValue::column(id.models[i].b())),
                ("a".into(), MatValue::column(id.models[i].a())),
                ("shift".into(), MatValue::scalar(id.models[i].shift() as f64)),
                (
                    "fit_percent".into(),
                    MatValue::scalar(id.fit_percent.get(i).copied().unwrap_or(f64::NAN)),
                ),
            ];
            if let Some(v) = id.validation.get(i) {
                f.push(("validation_b".into(), MatValue::column(v.b())));
                f.push(("validation_a".into(), MatValue::column(v.a())));
                f.push(("validation_shift".into(), MatValue::scalar(v.shift() as f64)));
            }
            if let Some(m) = id.measured.get(i) {
                f.push(("welch_freq_hz".into(), MatValue::column(&m.freq_hz)));
                let re: Vec<f64> = m.response.iter().map(|z| z.re).collect();
                let im: Vec<f64> = m.response.iter().map(|z| z.im).collect();
                f.push(("welch_re".into(), MatValue::column(&re)));
                f.push(("welch_im".into(), MatValue::column(&im)));
                f.push(("coherence".into(), MatValue::column(&m.coherence)));
            }
            if let Some((_, c)) = d.criteria.iter().find(|(n, _)| n == ch) {
                f.push(("criterion_freq_hz".into(), MatValue::column(&c.freq_hz)));
                f.push(("q_one_minus_lt".into(), MatValue::column(&c.magnitude)));
                f.push(("one_minus_lt".into(), MatValue::column(&c.magnitude_without_q)));
                f.push(("q_magnitude".into(), MatValue::column(&c.q_magnitude)));
            }
            (mat_name(ch), MatValue::record(f))
        })
        .collect();
    MatValue::record(vec![
        ("model_convention".into(), text(MODEL_CONVENTION)),
        ("learning".into(), text(&d.learning)),
        ("estimator".into(), text(&d.estimator)),
        (
            "q_cutoff_hz".into(),
            MatValue::scalar(d.q_cutoff_hz.unwrap_or(f64::NAN)),
        ),
        ("eq8_max".into(), MatValue::scalar(d.stability.max_magnitude)),
        ("eq8_argmax_hz".into(), MatValue::scalar(d.stability.argmax_hz)),
        ("eq8_threshold".into(), MatValue::scalar(d.stability.threshold)),
        ("eq8_satisfied".into(), MatValue::logical(d.stability.satisfied)),
        ("channels".into(), MatValue::record(channels)),
    ])
}

/// Groups of a table as nested records: `GROUP.NAME` → values (or units).
fn grouped(t: &SignalTable, value: impl Fn(&str, &[f64]) -> MatValue) -> MatValue {
    let mut groups: Vec<(String, Vec<(String, MatValue)>)> = Vec::new();
    for (g, c) in t.channels() {
        let g = mat_name(g);
        let entry = (mat_name(c.name), value(c.unit, c.values));
        match groups.iter_mut().find(|(n, _)| *n == g) {
            Some((_, fields)) => fields.push(entry),
            None => groups.push((g, vec![entry])),
        }
    }
    MatValue::record(groups.into_iter().map(|(g, f)| (g, MatValue::record(f))).collect())
}

fn mat_iterations(recs: &[IterationRecord], tables: &[(usize, SignalTable)]) -> MatValue {
    let fields = [
        "k",
        "t_s",
        "signals",
        "units",
        "tool_error_percent",
        "motor_error_percent",
        "estimate_error_rms_m",
        "control_error_percent",
        "input_rms",
        "limited_samples",
        "plant",
    ];
    let elements = recs
        .iter()
        .zip(tables)
        .map(|(r, (_, t))| {
            vec![
                MatValue::scalar(r.k as f64),
                MatValue::column(t.column("t_s").unwrap_or_default()),
                grouped(t, |_, v| MatValue::column(v)),
                grouped(t, |unit, _| text(unit)),
                per_channel(&r.tool_error_percent),
                MatValue::column(&r.motor_error_percent),
                per_channel(&r.estimate_error_rms),
                per_channel(&r.control_error_percent),
                per_channel(&r.input_rms),
                MatValue::scalar(r.limited_samples as f64),
                per_channel(&r.plant),
            ]
        })
        .collect();
    MatValue::Struct {
        fields: fields.iter().map(|f| f.to_string()).collect(),
        elements,
    }
}

/// The unit of each record array of `run.npz` (norms in the unit of their signal: the error
/// `eps`, the input `u`, the truth's tool axes in m).
fn record_units(units: &serde_json::Map<String, serde_json::Value>, recs: &[IterationRecord]) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    let Some(first) = recs.first() else {
        return out.into();
    };
    let unit_of = |g: &str, c: &str| units.get(&format!("{g}.{c}")).cloned().unwrap_or_else(|| "-".into());
    for a in first.tool_error_percent.keys() {
        out.insert(format!("tool_error_percent.{a}"), "%".into());
        out.insert(format!("tool_error_norm.{a}"), "m".into());
    }
    for a in first.estimate_error_rms.keys() {
        out.insert(format!("estimate_error_rms_m.{a}"), "m".into());
    }
    for c in first.control_error_percent.keys() {
        out.insert(format!("control_error_percent.{c}"), "%".into());
        out.insert(format!("control_error_norm.{c}"), unit_of("eps", c));
    }
    for c in first.input_rms.keys() {
        out.insert(format!("input_rms.{c}"), unit_of("u", c));
    }
    for m in 0..first.motor_error_percent.len() {
        out.insert(format!("motor_error_percent.{}", m + 1), "%".into());
        out.insert(
            format!("motor_error_norm.{}", m + 1),
            "the motor reference's (rad for a rotary motor, m for a linear one)".into(),
        );
    }
    for key in recs.iter().flat_map(|r| r.plant.keys()) {
        let unit = if key.ends_with("_ms") { "ms" } else { "-" };
        out.insert(format!("plant.{key}"), unit.into());
    }
    out.insert("limited_samples".into(), "-".into());
    out.into()
}

/// One per-channel field of a record.
type Field<'a> = &'a dyn Fn(&IterationRecord) -> &PerChannel;

fn npz_arrays(
    report: &Report,
    design: &Design,
    tables: &[(usize, SignalTable)],
) -> Result<Vec<(String, NpyArray)>, serde_json::Error> {
    let recs = &report.iterations;
    let mut units = serde_json::Map::new();
    if let Some((_, t)) = tables.first() {
        for (g, c) in t.channels() {
            units.insert(format!("{g}.{}", c.name), c.unit.into());
        }
    }
    let meta = serde_json::json!({
        "robot": report.robot,
        "case": report.case,
        "estimator": report.estimator,
        "learning": report.learning,
        "seed": report.seed,
        "sample_time_s": report.sample_time,
        "samples": report.samples,
        "stop": report.stop,
        "best_k": report.best_k,
        "table3_percent": report.table3,
        "units": units,
        "record_units": record_units(&units, recs),
        "design": design,
        "model_convention": MODEL_CONVENTION,
    });
    let record_units = record_units(&units, recs);
    let mut out = vec![
        ("meta".to_owned(), NpyArray::Text(serde_json::to_string(&meta)?)),
        ("k".to_owned(), NpyArray::I64(recs.iter().map(|r| r.k as i64).collect())),
    ];
    // The scalars of `meta` once more as typed 0-d arrays, so NumPy reads each as it is
    // (`z["meta.seed"] + 1`, `z["meta.robot"] == "gantry-tau"`) without parsing JSON.
    let int = |v: usize| NpyArray::I64Scalar(i64::try_from(v).unwrap_or(i64::MAX));
    out.extend([
        ("meta.robot".to_owned(), NpyArray::Text(report.robot.clone())),
        ("meta.case".to_owned(), NpyArray::Text(report.case.clone())),
        ("meta.estimator".to_owned(), NpyArray::Text(report.estimator.clone())),
        ("meta.learning".to_owned(), NpyArray::Text(report.learning.clone())),
        ("meta.seed".to_owned(), NpyArray::I64Scalar(report.seed as i64)),
        ("meta.sample_time_s".to_owned(), NpyArray::F64Scalar(report.sample_time)),
        ("meta.samples".to_owned(), int(report.samples)),
        ("meta.stop".to_owned(), NpyArray::Text(report.stop.to_string())),
        ("meta.best_k".to_owned(), int(report.best_k)),
    ]);
    for (axis, v) in &report.table3 {
        out.push((format!("table3_percent.{axis}"), NpyArray::F64Scalar(*v)));
    }
    // The unit of every array that has one, under the array's name.
    for (name, unit) in units.iter().chain(record_units.as_object().into_iter().flatten()) {
        if let Some(u) = unit.as_str() {
            out.push((format!("unit.{name}"), NpyArray::Text(u.to_owned())));
        }
    }
    let over = |f: Field| -> Vec<String> { recs.first().map(|r| f(r).keys().cloned().collect()).unwrap_or_default() };
    // Every record of report.json, a float64 array over the iterations each (the unit of
    // each in `meta["record_units"]`).
    let maps: [(&str, Field); 7] = [
        ("tool_error_percent", &|r| &r.tool_error_percent),
        ("tool_error_norm", &|r| &r.tool_error_norm),
        ("estimate_error_rms_m", &|r| &r.estimate_error_rms),
        ("control_error_percent", &|r| &r.control_error_percent),
        ("control_error_norm", &|r| &r.control_error_norm),
        ("input_rms", &|r| &r.input_rms),
        ("plant", &|r| &r.plant),
    ];
    for (name, f) in maps {
        for key in over(f) {
            let v = recs
                .iter()
                .map(|r| f(r).get(&key).copied().unwrap_or(f64::NAN))
                .collect();
            out.push((format!("{name}.{key}"), NpyArray::F64(v)));
        }
    }
    for m in 0..recs.first().map_or(0, |r| r.motor_error_percent.len()) {
        let v = recs.iter().map(|r| r.motor_error_percent[m]).collect();
        out.push((format!("motor_error_percent.{}", m + 1), NpyArray::F64(v)));
        let v = recs
            .iter()
            .map(|r| r.motor_error_norm.get(m).copied().unwrap_or(f64::NAN))
            .collect();
        out.push((format!("motor_error_norm.{}", m + 1), NpyArray::F64(v)));
    }
    out.push((
        "limited_samples".to_owned(),
        NpyArray::I64(recs.iter().map(|r| r.limited_samples as i64).collect()),
    ));
    for (k, t) in tables {
        out.push((
            format!("iter_{k}/t_s"),
            NpyArray::F64(t.column("t_s").unwrap_or_default().to_vec()),
        ));
        for (g, c) in t.channels() {
            out.push((format!("iter_{k}/{g}.{}", c.name), NpyArray::F64(c.values.to_vec())));
        }
    }
    for (ch, c) in &design.criteria {
        out.push((format!("design/{ch}/freq_hz"), NpyArray::F64(c.freq_hz.clone())));
        out.push((
            format!("design/{ch}/q_one_minus_lt"),
            NpyArray::F64(c.magnitude.clone()),
        ));
        out.push((
            format!("design/{ch}/one_minus_lt"),
            NpyArray::F64(c.magnitude_without_q.clone()),
        ));
        out.push((format!("design/{ch}/q_magnitude"), NpyArray::F64(c.q_magnitude.clone())));
    }
    Ok(out)
}
