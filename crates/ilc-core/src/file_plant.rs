//! Trials by file exchange: ILC for any controller that can play a reference file and log data.
//!
//! The [`FilePlant`] never moves anything. For trial k it either reads the lab's log of that
//! trial (when one was handed to it) or writes `command_k.csv` — what to play — and reports
//! [`PlantError::AwaitingLog`]. The engine stops there with its state checkpointed, so one
//! `ilc step` per trial continues the same run, one day at a time if need be.
//!
//! **Command file** (`command_K.csv`, written by the framework):
//! ```text
//! # ilc command
//! # iteration = 3
//! # sample_time_s = 0.004
//! # injection = tool-reference
//! t_s,play.x [m],play.y [m],play.z [m],r.x [m],r.y [m],r.z [m],u.x [m],u.y [m]
//! 0,1.362,-0.884,0.55,1.362,-0.884,0.55,0,0
//! ```
//! `play.*` is what the controller must follow: the reference plus the ILC input at the
//! injection point (for `motor-reference`, the motor references plus the input).
//!
//! **Log file** (written by the lab): optional `# name = value` lines, among them
//! `# iteration = K` (required: it must match the command it answers), then a header `t_s`
//! followed by `NAME [UNIT]` for every measured channel the robot defines (more columns are
//! ignored; `truth.NAME [UNIT]` columns, when present, are read as ground truth), one row per
//! sample at the command's sample time.

use crate::{Channel, ChannelSpec, InjectionPoint, Plant, PlantError, PlantInfo, Signals, TrialCommand, TrialData};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A file that cannot be used, with the place: file, 1-based line, column.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{}:{line}: {}{reason}", file.display(), column.as_ref().map_or(String::new(), |c| format!("column `{c}`: ")))]
pub struct FileError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line (0: the file as a whole).
    pub line: usize,
    /// The column, when one is at fault.
    pub column: Option<String>,
    /// What is wrong.
    pub reason: String,
}

impl FileError {
    fn new(file: &Path, line: usize, column: Option<&str>, reason: impl Into<String>) -> Self {
        Self {
            file: file.to_owned(),
            line,
            column: column.map(str::to_owned),
            reason: reason.into(),
        }
    }
}

impl From<FileError> for PlantError {
    fn from(e: FileError) -> Self {
        PlantError::Failed(e.to_string())
    }
}

fn injection_name(i: InjectionPoint) -> &'static str {
    match i {
        InjectionPoint::MotorReference => "motor-reference",
        InjectionPoint::ToolReference => "tool-reference",
    }
}

/// A safety check run on every command before it is written (the robot's workspace and
/// collision check).
pub type CommandCheck = Box<dyn FnMut(&TrialCommand) -> Result<(), PlantError>>;

/// A [`Plant`] whose trials happen elsewhere: it writes commands and reads logs (module docs).
pub struct FilePlant {
    dir: PathBuf,
    info: PlantInfo,
    motor_reference: Option<Signals>,
    check: Option<CommandCheck>,
    logs: BTreeMap<usize, PathBuf>,
    time_tolerance: f64,
    clip: Vec<(String, f64)>,
    may_be_missing: Vec<String>,
}

impl std::fmt::Debug for FilePlant {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FilePlant")
            .field("dir", &self.dir)
            .field("info", &self.info)
            .field("logs", &self.logs)
            .finish_non_exhaustive()
    }
}

impl FilePlant {
    /// A file plant writing commands into `dir` for a robot described by `info` (its name,
    /// sample time, injection points and the measured channels a log must hold).
    pub fn new(dir: impl Into<PathBuf>, info: PlantInfo) -> Self {
        Self {
            dir: dir.into(),
            info,
            motor_reference: None,
            check: None,
            logs: BTreeMap::new(),
            time_tolerance: 0.01,
            clip: Vec::new(),
            may_be_missing: Vec::new(),
        }
    }

    /// Lets `channel` hold NaN (a sensor that is out of range by design, like length gauges);
    /// NaN in any other channel refuses the log.
    pub fn with_missing_allowed(mut self, channel: impl Into<String>) -> Self {
        self.may_be_missing.push(channel.into());
        self
    }

    /// The motor references the input is added to at the motor-reference injection point.
    pub fn with_motor_reference(mut self, rm: Signals) -> Self {
        self.motor_reference = Some(rm);
        self
    }

    /// Runs `check` on every command before writing it.
    pub fn with_check(mut self, check: CommandCheck) -> Self {
        self.check = Some(check);
        self
    }

    /// Refuses a log whose channel reaches `|value| >= limit` (a saturated sensor).
    pub fn with_clip_limit(mut self, channel: impl Into<String>, limit: f64) -> Self {
        self.clip.push((channel.into(), limit));
        self
    }

    /// Time stamps may deviate from `k·Ts` by this fraction of `Ts` (default 0.01).
    pub fn with_time_tolerance(mut self, fraction: f64) -> Self {
        self.time_tolerance = fraction;
        self
    }

    /// Hands over the lab's log of trial `iteration`.
    pub fn provide_log(&mut self, iteration: usize, file: impl Into<PathBuf>) {
        self.logs.insert(iteration, file.into());
    }

    /// Where the command of trial `iteration` is written.
    pub fn command_path(&self, iteration: usize) -> PathBuf {
        self.dir.join(format!("command_{iteration}.csv"))
    }
}

/// Writes a command file (module docs) for `cmd`, `play` being the signal to follow.
pub fn write_command(path: &Path, cmd: &TrialCommand, play: &Signals) -> Result<(), FileError> {
    let mut s = String::new();
    let ts = cmd.reference.sample_time_s();
    let _ = writeln!(s, "# ilc command");
    let _ = writeln!(s, "# iteration = {}", cmd.iteration);
    let _ = writeln!(s, "# sample_time_s = {ts}");
    let _ = writeln!(s, "# injection = {}", injection_name(cmd.injection));
    let groups = [("play", play), ("r", &cmd.reference), ("u", &cmd.input)];
    let mut header = vec!["t_s".to_owned()];
    for (p, g) in groups {
        header.extend(g.channels().iter().map(|c| format!("{p}.{} [{}]", c.name, c.unit)));
    }
    let _ = writeln!(s, "{}", header.join(","));
    for i in 0..cmd.reference.len() {
        let _ = write!(s, "{}", i as f64 * ts);
        for (_, g) in groups {
            for c in g.channels() {
                let _ = write!(s, ",{}", c.values[i]);
            }
        }
        s.push('\n');
    }
    write_atomically(path, &s)
}

fn write_atomically(path: &Path, text: &str) -> Result<(), FileError> {
    crate::folder::write_atomic(path, text.as_bytes()).map_err(|e| FileError::new(path, 0, None, e.to_string()))
}

/// A parsed CSV with `# key = value` comment lines before its header.
struct Table {
    meta: BTreeMap<String, (usize, String)>,
    /// `(name, unit)` per column after `t_s`.
    columns: Vec<(String, String)>,
    header_line: usize,
    times: Vec<f64>,
    rows: Vec<Vec<f64>>,
    /// 1-based line of each row.
    row_lines: Vec<usize>,
}

fn parse_table(path: &Path) -> Result<Table, FileError> {
    let text = crate::config::read_text_limited(path, crate::config::MAX_DATA_BYTES)
        .map_err(|e| FileError::new(path, 0, None, e))?;
    // Spreadsheet exports start with a byte-order mark.
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let mut meta = BTreeMap::new();
    let (mut offset, mut header_line) = (0, 0);
    for (i, l) in text.split_inclusive('\n').enumerate() {
        let t = l.trim();
        if let Some(c) = t.strip_prefix('#') {
            if let Some((k, v)) = c.split_once('=') {
                meta.insert(k.trim().to_owned(), (i + 1, v.trim().to_owned()));
            }
        } else if !t.is_empty() {
            header_line = i + 1;
            break;
        }
        offset += l.len();
    }
    if header_line == 0 {
        return Err(FileError::new(path, 0, None, "no header line"));
    }
    // The table itself is CSV (quoting, CRLF line ends); line numbers count from the file's top.
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(&text.as_bytes()[offset..]);
    let file_line = |p: Option<&csv::Position>| p.map_or(header_line, |p| header_line + p.line() as usize - 1);
    let csv_err = |e: csv::Error| FileError::new(path, file_line(e.position()), None, e.to_string());
    let header = reader.headers().map_err(csv_err)?.clone();
    let mut names = header.iter();
    if names.next() != Some("t_s") {
        return Err(FileError::new(
            path,
            header_line,
            None,
            "the first column must be `t_s` (s)",
        ));
    }
    let mut columns = Vec::new();
    for h in names {
        let (name, unit) = match h.split_once('[') {
            Some((n, u)) if u.ends_with(']') => (n.trim().to_owned(), u.trim_end_matches(']').trim().to_owned()),
            _ => {
                return Err(FileError::new(
                    path,
                    header_line,
                    Some(h),
                    "header entries must read `NAME [UNIT]`",
                ));
            }
        };
        if columns.iter().any(|(n, _)| *n == name) {
            return Err(FileError::new(path, header_line, Some(&name), "appears twice"));
        }
        columns.push((name, unit));
    }
    let (mut times, mut rows, mut row_lines) = (Vec::new(), Vec::new(), Vec::new());
    for rec in reader.records() {
        let rec = rec.map_err(csv_err)?;
        let n = file_line(rec.position());
        if rec.iter().all(str::is_empty) {
            continue;
        }
        if rec.len() != columns.len() + 1 {
            return Err(FileError::new(
                path,
                n,
                None,
                format!("{} fields, the header has {}", rec.len(), columns.len() + 1),
            ));
        }
        let parse = |i: usize, col: &str| {
            rec[i]
                .parse::<f64>()
                .map_err(|e| FileError::new(path, n, Some(col), format!("`{}`: {e}", &rec[i])))
        };
        row_lines.push(n);
        times.push(parse(0, "t_s")?);
        rows.push(
            (0..columns.len())
                .map(|c| parse(c + 1, &columns[c].0))
                .collect::<Result<Vec<_>, _>>()?,
        );
    }
    Ok(Table {
        meta,
        columns,
        header_line,
        times,
        rows,
        row_lines,
    })
}

impl Table {
    fn column(&self, name: &str) -> Option<(usize, &str)> {
        self.columns
            .iter()
            .position(|(n, _)| n == name)
            .map(|i| (i, self.columns[i].1.as_str()))
    }

    /// The file line of row `i` (or the line after the last row).
    fn line(&self, i: usize) -> usize {
        self.row_lines
            .get(i)
            .copied()
            .unwrap_or_else(|| self.row_lines.last().map_or(self.header_line, |l| *l) + 1)
    }

    fn values(&self, c: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[c]).collect()
    }

    fn iteration(&self, path: &Path) -> Result<usize, FileError> {
        let (line, v) = self
            .meta
            .get("iteration")
            .ok_or_else(|| FileError::new(path, 1, None, "missing `# iteration = K` line"))?;
        v.parse()
            .map_err(|e| FileError::new(path, *line, None, format!("iteration `{v}`: {e}")))
    }

    /// Rows at `k·ts` within `tol·ts`, and exactly `n` of them.
    fn check_timing(&self, path: &Path, n: usize, ts: f64, tol: f64) -> Result<(), FileError> {
        if self.rows.len() != n {
            return Err(FileError::new(
                path,
                self.line(self.rows.len().min(n)),
                None,
                format!("{} samples, the trial has {n}", self.rows.len()),
            ));
        }
        // Every comparison below is false for NaN: a NaN time stamp would pass them all.
        if let Some(i) = self.times.iter().position(|t| !t.is_finite()) {
            return Err(FileError::new(
                path,
                self.line(i),
                Some("t_s"),
                format!("time stamp {} is not a finite number of seconds", self.times[i]),
            ));
        }
        // The trial starts at t = 0: a log shifted in time is another trial's timing.
        let t0 = self.times.first().copied().unwrap_or(0.0);
        if t0.abs() > tol * ts {
            return Err(FileError::new(
                path,
                self.line(0),
                Some("t_s"),
                format!("the log starts at {t0} s, the trial at 0 s: shift its time stamps to start at 0"),
            ));
        }
        for (i, t) in self.times.iter().enumerate() {
            if i > 0 && *t <= self.times[i - 1] {
                return Err(FileError::new(
                    path,
                    self.line(i),
                    Some("t_s"),
                    format!("time {t} s does not advance (previous {} s)", self.times[i - 1]),
                ));
            }
            let expected = i as f64 * ts;
            if (t - expected).abs() > tol * ts {
                return Err(FileError::new(
                    path,
                    self.line(i),
                    Some("t_s"),
                    format!(
                        "time {t} s is {:.3} ms off the {ts} s grid (tolerance {:.3} ms): resample the log first",
                        (t - expected) * 1e3,
                        tol * ts * 1e3
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Reads a command file back (what a lab, or a simulated lab, plays): the iteration, and the
/// command with its reference and input.
pub fn read_command(path: &Path) -> Result<TrialCommand, FileError> {
    let t = parse_table(path)?;
    let iteration = t.iteration(path)?;
    let (line, inj) = t
        .meta
        .get("injection")
        .ok_or_else(|| FileError::new(path, 1, None, "missing `# injection = ...` line"))?;
    let injection = match inj.as_str() {
        "motor-reference" => InjectionPoint::MotorReference,
        "tool-reference" => InjectionPoint::ToolReference,
        other => {
            return Err(FileError::new(
                path,
                *line,
                None,
                format!("unknown injection `{other}`"),
            ));
        }
    };
    let (line, ts) = t
        .meta
        .get("sample_time_s")
        .ok_or_else(|| FileError::new(path, 1, None, "missing `# sample_time_s = ...` line"))?;
    let ts: f64 = ts
        .parse()
        .map_err(|e| FileError::new(path, *line, None, format!("sample_time_s `{ts}`: {e}")))?;
    let group = |prefix: &str| -> Vec<Channel> {
        t.columns
            .iter()
            .enumerate()
            .filter_map(|(i, (n, u))| {
                n.strip_prefix(prefix)
                    .map(|name| Channel::new(name, u.clone(), t.values(i)))
            })
            .collect()
    };
    let sig =
        |chs: Vec<Channel>| Signals::new(ts, chs).map_err(|e| FileError::new(path, t.header_line, None, e.to_string()));
    Ok(TrialCommand {
        iteration,
        reference: sig(group("r."))?,
        input: sig(group("u."))?,
        injection,
    })
}

/// Writes a log file (module docs) of trial `iteration`: the measured channels and, when given,
/// the truth as `truth.*` columns. What a lab's logger produces (plus the truth a simulation has).
pub fn write_log(path: &Path, iteration: usize, data: &TrialData) -> Result<(), FileError> {
    let ts = data.measured.sample_time_s();
    let mut s = String::new();
    let _ = writeln!(s, "# ilc log\n# iteration = {iteration}");
    let mut header = vec!["t_s".to_owned()];
    header.extend(
        data.measured
            .channels()
            .iter()
            .map(|c| format!("{} [{}]", c.name, c.unit)),
    );
    if let Some(t) = &data.truth {
        header.extend(t.channels().iter().map(|c| format!("truth.{} [{}]", c.name, c.unit)));
    }
    let _ = writeln!(s, "{}", header.join(","));
    for i in 0..data.measured.len() {
        let _ = write!(s, "{}", i as f64 * ts);
        for c in data.measured.channels() {
            let _ = write!(s, ",{}", c.values[i]);
        }
        if let Some(t) = &data.truth {
            for c in t.channels() {
                let _ = write!(s, ",{}", c.values[i]);
            }
        }
        s.push('\n');
    }
    write_atomically(path, &s)
}

impl FilePlant {
    /// Reads and checks the log of `cmd`'s trial: iteration, channels and units, sample count,
    /// time stamps, NaN (only in channels [`FilePlant::with_missing_allowed`] names), infinite
    /// values and saturated sensors. Errors name the file, the line and the column.
    pub fn read_log(&self, path: &Path, cmd: &TrialCommand) -> Result<TrialData, FileError> {
        let t = parse_table(path)?;
        let k = t.iteration(path)?;
        if k != cmd.iteration {
            return Err(FileError::new(
                path,
                t.meta.get("iteration").map_or(1, |(l, _)| *l),
                None,
                format!(
                    "this log is of iteration {k}, the run expects iteration {}: a repeated or out-of-order log",
                    cmd.iteration
                ),
            ));
        }
        let ts = cmd.reference.sample_time_s();
        t.check_timing(path, cmd.reference.len(), ts, self.time_tolerance)?;
        let read = |specs: &[ChannelSpec], prefix: &str, required: bool| -> Result<Option<Signals>, FileError> {
            let mut out = Vec::with_capacity(specs.len());
            for spec in specs {
                let name = format!("{prefix}{}", spec.name);
                let Some((c, unit)) = t.column(&name) else {
                    if required {
                        return Err(FileError::new(path, t.header_line, Some(&name), "missing column"));
                    }
                    return Ok(None);
                };
                if unit != spec.unit {
                    return Err(FileError::new(
                        path,
                        t.header_line,
                        Some(&name),
                        format!("unit `{unit}`, the robot measures it in `{}`", spec.unit),
                    ));
                }
                let values = t.values(c);
                if let Some(i) = values.iter().position(|v| v.is_infinite()) {
                    return Err(FileError::new(path, t.line(i), Some(&name), "infinite value"));
                }
                // Truth columns may hold NaN; measured ones only where a sensor may be out of range.
                let nan_ok = !prefix.is_empty() || self.may_be_missing.contains(&spec.name);
                if !nan_ok && let Some(i) = values.iter().position(|v| v.is_nan()) {
                    return Err(FileError::new(
                        path,
                        t.line(i),
                        Some(&name),
                        "NaN: a missing sample in a channel that must be complete",
                    ));
                }
                if let Some((_, limit)) = self.clip.iter().find(|(n, _)| *n == spec.name)
                    && let Some(i) = values.iter().position(|v| v.abs() >= *limit)
                {
                    return Err(FileError::new(
                        path,
                        t.line(i),
                        Some(&name),
                        format!("{} reaches the sensor's range ±{limit}: clipped", values[i]),
                    ));
                }
                out.push(Channel::new(spec.name.clone(), spec.unit.clone(), values));
            }
            Signals::new(ts, out)
                .map(Some)
                .map_err(|e| FileError::new(path, t.header_line, None, e.to_string()))
        };
        let measured = read(&self.info.measured, "", true)?.expect("required");
        let truth = if self.info.truth.is_empty() {
            None
        } else {
            read(&self.info.truth, "truth.", false)?
        };
        Ok(TrialData::new(measured, truth))
    }
}

impl Plant for FilePlant {
    fn describe(&self) -> PlantInfo {
        self.info.clone()
    }

    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        cmd.reference.check_finite()?;
        cmd.input.check_finite()?;
        if let Some(log) = self.logs.get(&cmd.iteration) {
            return Ok(self.read_log(log, cmd)?);
        }
        if let Some(check) = &mut self.check {
            check(cmd)?;
        }
        let play = cmd.play(self.motor_reference.as_ref())?;
        let path = self.command_path(cmd.iteration);
        write_command(&path, cmd, &play)?;
        Err(PlantError::AwaitingLog {
            iteration: cmd.iteration,
            command: path,
        })
    }
}
