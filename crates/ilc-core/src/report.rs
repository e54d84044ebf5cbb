//! `report.json` (the contract of DESIGN.md) and CSV files of every iteration's signals.

use crate::folder::write_atomic;
use crate::{
    IterationRecord, IterationView, Observer, ObserverError, PerChannel, Problem, RunResult, Signals, StopReason,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A report file could not be written or read.
#[derive(Debug, Error)]
#[error("{}: {reason}", path.display())]
pub struct ReportError {
    /// The file.
    pub path: PathBuf,
    /// What went wrong.
    pub reason: String,
}

impl ReportError {
    /// An error about `path`.
    pub fn at(path: &Path, e: impl std::fmt::Display) -> Self {
        Self {
            path: path.to_owned(),
            reason: e.to_string(),
        }
    }
}

impl From<crate::folder::FolderError> for ReportError {
    fn from(e: crate::folder::FolderError) -> Self {
        match e {
            crate::folder::FolderError::Io { path, reason } => Self { path, reason },
            e => Self {
                path: PathBuf::new(),
                reason: e.to_string(),
            },
        }
    }
}

/// Writes `value` as pretty JSON to `path` atomically (a temporary file renamed into place, so
/// a crash never leaves half a file), creating the parent folder.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), ReportError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| ReportError::at(parent, e))?;
    }
    let json = serde_json::to_string_pretty(value).map_err(|e| ReportError::at(path, e))?;
    write_atomic(path, json.as_bytes()).map_err(ReportError::from)
}

/// The eq. 8 criterion as reported: `max_ω |Q(1 − L(Fu + Fy Tuy))|` and whether it is below
/// the threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stability {
    /// Largest magnitude over the frequency grid.
    pub max_magnitude: f64,
    /// `max_magnitude < threshold`.
    pub satisfied: bool,
    /// Threshold used (1 for eq. 8, 0.95 for the paper's eq. 22).
    pub threshold: f64,
    /// Frequency of the maximum, Hz.
    pub argmax_hz: f64,
}

/// Who ran what: the labels of a report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunLabels {
    /// Robot plugin, e.g. `gantry-tau`.
    pub robot: String,
    /// Case label, e.g. `case2`.
    pub case: String,
    /// Estimator name.
    pub estimator: String,
    /// Learning law description.
    pub learning: String,
    /// Seed of the simulation (0 for hardware).
    pub seed: u64,
}

/// The contents of `report.json` (contract: DESIGN.md, "Reports").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Robot plugin.
    pub robot: String,
    /// Case label.
    pub case: String,
    /// Estimator name.
    pub estimator: String,
    /// Learning law description.
    pub learning: String,
    /// Sample time, s.
    pub sample_time: f64,
    /// Samples per trial.
    pub samples: usize,
    /// Simulation seed.
    pub seed: u64,
    /// One entry per finished iteration.
    pub iterations: Vec<IterationRecord>,
    /// Paper Table 3: mean of eq. 18 over iterations 5..=10 per tool axis, %.
    pub table3: PerChannel,
    /// The eq. 8 criterion of the design, when it was evaluated.
    pub stability: Option<Stability>,
    /// Why the run ended.
    pub stop: StopReason,
    /// Iteration with the smallest control error.
    pub best_k: usize,
}

impl Report {
    /// Assembles the report of a finished run.
    pub fn new(labels: RunLabels, problem: &Problem, result: &RunResult, stability: Option<Stability>) -> Self {
        Self {
            robot: labels.robot,
            case: labels.case,
            estimator: labels.estimator,
            learning: labels.learning,
            sample_time: problem.reference.sample_time_s(),
            samples: problem.reference.len(),
            seed: labels.seed,
            table3: table3(&result.records),
            iterations: result.records.clone(),
            stability,
            stop: result.stop,
            best_k: result.best_k,
        }
    }

    /// Writes `dir/report.json` (pretty-printed), creating `dir`.
    pub fn write(&self, dir: &Path) -> Result<PathBuf, ReportError> {
        std::fs::create_dir_all(dir).map_err(|e| ReportError::at(dir, e))?;
        let path = dir.join("report.json");
        let json = serde_json::to_string_pretty(self).map_err(|e| ReportError::at(&path, e))?;
        write_atomic(&path, json.as_bytes()).map_err(ReportError::from)?;
        Ok(path)
    }

    /// Reads a `report.json`.
    pub fn load(path: &Path) -> Result<Self, ReportError> {
        read_json(path, MAX_REPORT_BYTES)
    }
}

/// The largest `report.json` read: 64 MiB. A run has at most 1001 iterations of a few kB each
/// (16 channels: ≈ 5 kB), so this is ten times any real report; a larger one is refused unread.
pub const MAX_REPORT_BYTES: u64 = 64 << 20;

/// A JSON file of a run (which may come from someone else's folder), refused unread when it is
/// no regular file or longer than `max_bytes`; errors name the file.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path, max_bytes: u64) -> Result<T, ReportError> {
    let text = crate::config::read_text_limited(path, max_bytes).map_err(|e| ReportError::at(path, e))?;
    serde_json::from_str(&text).map_err(|e| ReportError::at(path, e))
}

/// Paper Table 3: per tool axis, the mean of eq. 18 over the iterations 5..=10 that exist.
pub fn table3(records: &[IterationRecord]) -> PerChannel {
    let window: Vec<&IterationRecord> = records.iter().filter(|r| (5..=10).contains(&r.k)).collect();
    let mut out = PerChannel::new();
    if let Some(first) = window.first() {
        for axis in first.tool_error_percent.keys() {
            let vals: Vec<f64> = window
                .iter()
                .filter_map(|r| r.tool_error_percent.get(axis).copied())
                .collect();
            out.insert(axis.clone(), vals.iter().sum::<f64>() / vals.len() as f64);
        }
    }
    out
}

/// Picks one per-channel column group out of a record.
type ColumnOf = fn(&IterationRecord) -> &PerChannel;

/// Writes `iterations.csv`: one row per iteration with every per-channel number of the records.
pub fn write_iterations_csv(dir: &Path, records: &[IterationRecord]) -> Result<PathBuf, ReportError> {
    let path = dir.join("iterations.csv");
    let mut w = csv::Writer::from_writer(Vec::new());
    let Some(first) = records.first() else {
        write_atomic(&path, b"").map_err(ReportError::from)?;
        return Ok(path);
    };
    let mut header = vec!["k".to_owned(), "limited_samples".to_owned()];
    let maps: [(&str, ColumnOf); 6] = [
        ("tool_error_norm_m", |r| &r.tool_error_norm),
        ("tool_error_percent", |r| &r.tool_error_percent),
        ("control_error_norm", |r| &r.control_error_norm),
        ("control_error_percent", |r| &r.control_error_percent),
        ("estimate_error_rms", |r| &r.estimate_error_rms),
        ("input_rms", |r| &r.input_rms),
    ];
    for (label, get) in &maps {
        header.extend(get(first).keys().map(|k| format!("{label}.{k}")));
    }
    for i in 0..first.motor_error_percent.len() {
        header.push(format!("motor_error_percent.{}", i + 1));
    }
    w.write_record(&header).map_err(|e| ReportError::at(&path, e))?;
    for r in records {
        let mut row = vec![r.k.to_string(), r.limited_samples.to_string()];
        for (_, get) in &maps {
            row.extend(
                get(first)
                    .keys()
                    .map(|k| get(r).get(k).map_or(String::new(), |v| v.to_string())),
            );
        }
        row.extend(r.motor_error_percent.iter().map(|v| v.to_string()));
        w.write_record(&row).map_err(|e| ReportError::at(&path, e))?;
    }
    let bytes = w.into_inner().map_err(|e| ReportError::at(&path, e))?;
    write_atomic(&path, &bytes).map_err(ReportError::from)?;
    Ok(path)
}

/// Writes signals side by side as CSV: a `t_s` column, then `PREFIX.NAME [UNIT]` per channel.
/// All signals must share the first one's timing.
pub fn write_signals_csv(path: &Path, groups: &[(&str, &Signals)]) -> Result<(), ReportError> {
    let Some((_, first)) = groups.first() else {
        return Err(ReportError::at(path, "nothing to write"));
    };
    for (_, s) in groups {
        first.check_same_timing(s).map_err(|e| ReportError::at(path, e))?;
    }
    let columns: usize = 1 + groups.iter().map(|(_, s)| s.channels().len()).sum::<usize>();
    // About 20 bytes a number: one allocation for the whole file.
    let mut w = csv::Writer::from_writer(Vec::with_capacity(20 * columns * (first.len() + 1)));
    let mut header = vec!["t_s".to_owned()];
    for (prefix, s) in groups {
        header.extend(s.channels().iter().map(|c| format!("{prefix}.{} [{}]", c.name, c.unit)));
    }
    w.write_record(&header).map_err(|e| ReportError::at(path, e))?;
    let ts = first.sample_time_s();
    let mut bytes = w.into_inner().map_err(|e| ReportError::at(path, e))?;
    // Numbers as shortest round-trip text (zmij; NaN and ±inf as `NaN`, `inf`, `-inf`) need no
    // quoting, so rows skip the CSV writer: formatting is most of a long trial's file cost.
    let mut num = zmij::Buffer::new();
    for i in 0..first.len() {
        bytes.extend_from_slice(num.format(i as f64 * ts).as_bytes());
        for (_, s) in groups {
            for c in s.channels() {
                bytes.push(b',');
                bytes.extend_from_slice(num.format(c.values[i]).as_bytes());
            }
        }
        bytes.push(b'\n');
    }
    write_atomic(path, &bytes).map_err(ReportError::from)
}

/// Reads the named columns (full header text, e.g. `truth.x [m]`) of a CSV written by
/// [`write_signals_csv`]; errors name the file, the missing column or the bad line.
pub fn read_csv_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, ReportError> {
    let mut table = SignalTable::read(path)?;
    names
        .iter()
        .map(|n| {
            let i = table
                .header
                .iter()
                .position(|h| h == *n)
                .ok_or_else(|| ReportError::at(path, format!("no column `{n}`")))?;
            Ok(std::mem::take(&mut table.columns[i]))
        })
        .collect()
}

/// Every column of a CSV written by [`write_signals_csv`].
#[derive(Debug, Clone, PartialEq)]
pub struct SignalTable {
    /// Column headers (`t_s`, then `PREFIX.NAME [UNIT]`).
    pub header: Vec<String>,
    /// One vector per header entry.
    pub columns: Vec<Vec<f64>>,
}

/// One channel of a [`SignalTable`] group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TableChannel<'a> {
    /// Channel name (`x`, `theta_m1`).
    pub name: &'a str,
    /// Unit (`m`, `rad`).
    pub unit: &'a str,
    /// Samples.
    pub values: &'a [f64],
}

impl SignalTable {
    /// Reads `path`; errors name the file and the bad line and column.
    pub fn read(path: &Path) -> Result<Self, ReportError> {
        let file =
            crate::config::open_limited(path, crate::config::MAX_DATA_BYTES).map_err(|e| ReportError::at(path, e))?;
        let mut r = csv::Reader::from_reader(file);
        let header: Vec<String> = r
            .headers()
            .map_err(|e| ReportError::at(path, e))?
            .iter()
            .map(str::to_owned)
            .collect();
        let mut columns = vec![Vec::new(); header.len()];
        for (line, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| ReportError::at(path, e))?;
            for (c, col) in columns.iter_mut().enumerate() {
                let v: f64 =
                    rec.get(c).unwrap_or("").trim().parse().map_err(|e| {
                        ReportError::at(path, format!("line {}: column `{}`: {e}", line + 2, header[c]))
                    })?;
                col.push(v);
            }
        }
        Ok(Self { header, columns })
    }

    /// The table [`write_signals_csv`] writes for `groups`, without the file: the same header
    /// and the same values (the file's numbers read back to the bit).
    pub fn from_groups(groups: &[(&str, &Signals)]) -> Self {
        let n = groups.first().map_or(0, |(_, s)| s.len());
        let ts = groups.first().map_or(0.0, |(_, s)| s.sample_time_s());
        let mut header = vec!["t_s".to_owned()];
        let mut columns = vec![(0..n).map(|i| i as f64 * ts).collect::<Vec<f64>>()];
        for (prefix, s) in groups {
            for c in s.channels() {
                header.push(format!("{prefix}.{} [{}]", c.name, c.unit));
                columns.push(c.values.clone());
            }
        }
        Self { header, columns }
    }

    /// The column headed `name`.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(&self.columns[i])
    }

    /// Every `GROUP.NAME [UNIT]` column (all but `t_s`) as (group, channel), in file order.
    pub fn channels(&self) -> Vec<(&str, TableChannel<'_>)> {
        self.header
            .iter()
            .zip(&self.columns)
            .filter_map(|(h, values)| {
                let (group, rest) = h.split_once('.')?;
                let (name, unit) = rest.split_once(" [")?;
                let unit = unit.strip_suffix(']')?;
                Some((group, TableChannel { name, unit, values }))
            })
            .collect()
    }

    /// The channels written under `prefix` (`eps`, `u`, `truth`), in file order.
    pub fn group(&self, prefix: &str) -> Vec<TableChannel<'_>> {
        self.channels()
            .into_iter()
            .filter_map(|(g, c)| (g == prefix).then_some(c))
            .collect()
    }
}

/// Observer writing `DIR/signals/iter_K.csv` after each iteration: `r`, `u`, `zhat`, `eps`,
/// the measurements `y`, and the truth when the plant has one.
#[derive(Debug, Clone)]
pub struct SignalCsvWriter {
    dir: PathBuf,
}

/// The file of iteration `k`'s signals under `signals/`.
pub fn signal_file(k: usize) -> String {
    format!("iter_{k}.csv")
}

impl SignalCsvWriter {
    /// Writes under `dir/signals/`.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }
}

/// The signals of an iteration as `signals/iter_K.csv` holds them: `r`, `u`, `zhat`, `eps`,
/// the measurements `y`, and the truth when the plant has one.
pub fn signal_groups<'a>(v: &IterationView<'a>) -> Vec<(&'static str, &'a Signals)> {
    let mut groups = vec![
        ("r", &v.command.reference),
        ("u", &v.command.input),
        ("zhat", v.estimate),
        ("eps", v.error),
        ("y", &v.trial.measured),
    ];
    if let Some(t) = &v.trial.truth {
        groups.push(("truth", t));
    }
    groups
}

impl Observer for SignalCsvWriter {
    fn on_iteration(&mut self, v: &IterationView<'_>) -> Result<(), ObserverError> {
        let path = self.dir.join("signals").join(signal_file(v.record.k));
        write_signals_csv(&path, &signal_groups(v))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Channel;

    #[test]
    fn a_table_from_memory_equals_the_file_read_back_to_the_bit() {
        let dir = tempfile::tempdir().unwrap();
        let awkward = [0.1, -1.0 / 3.0, 1e-300, f64::NAN, 2.5e17, -0.0];
        let a = Signals::new(
            0.004,
            vec![
                Channel::new("x", "m", awkward.to_vec()),
                Channel::new("theta_m1", "rad", awkward.iter().map(|v| v * 7.0).collect()),
            ],
        )
        .unwrap();
        let b = Signals::new(0.004, vec![Channel::new("acc_x", "m/s^2", vec![9.81; 6])]).unwrap();
        let groups = [("eps", &a), ("y", &b)];
        let path = dir.path().join("t.csv");
        write_signals_csv(&path, &groups).unwrap();
        let read = SignalTable::read(&path).unwrap();
        let mem = SignalTable::from_groups(&groups);
        assert_eq!(read.header, mem.header);
        for (r, m) in read.columns.iter().zip(&mem.columns) {
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
            // NaN reads back as the canonical NaN the file names.
            let canon = |v: &[f64]| {
                bits(
                    &v.iter()
                        .map(|x| if x.is_nan() { f64::NAN } else { *x })
                        .collect::<Vec<_>>(),
                )
            };
            assert_eq!(bits(r), canon(m));
        }
        let g = read.group("eps");
        assert_eq!((g[1].name, g[1].unit), ("theta_m1", "rad"));
        assert!(read.group("e").is_empty());
    }
}
