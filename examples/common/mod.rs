//! What every example shares: `--out DIR` and `--seed N`.

use std::path::PathBuf;

/// Parses `--out DIR --seed N` (defaults: `default_out`, seed 1).
#[allow(dead_code)] // the measuring examples take other arguments
pub fn parse_args(default_out: &str) -> Result<(PathBuf, u64), String> {
    let mut out = PathBuf::from(default_out);
    let mut seed = 1;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--out" => out = PathBuf::from(value()?),
            "--seed" => seed = value()?.parse().map_err(|e| format!("--seed: {e}"))?,
            other => return Err(format!("unknown argument `{other}` (use --out DIR --seed N)")),
        }
    }
    Ok((out, seed))
}

/// Runs one Gantry-Tau case into `dir`, prints its design and table, writes its plots.
#[allow(dead_code)] // not every example runs a case
pub fn run_gantry_case(
    spec: &ilc::experiment::ExperimentSpec,
    dir: &std::path::Path,
) -> Result<ilc::experiment::RunOutcome, Box<dyn std::error::Error>> {
    use ilc::experiment::plots::table;
    let _folder = ilc::experiment::claim_run_folder(dir, &format!("example, {}", spec.label), spec.engine.iterations)?;
    let run = gantry_tau::cases::run_case(spec, dir, Default::default())?;
    let d = &run.design;
    println!("\n== {} ==", spec.label);
    println!("estimator: {}\nlearning:  {}", d.estimator, d.learning);
    for (i, ch) in d.identified.channels.iter().enumerate() {
        let m = &d.identified.models[i];
        println!(
            "  {ch}: identified order {} delay {} (cross-validated fit {:.1} %)",
            m.a().len() - 1,
            -m.shift(),
            d.identified.fit_percent[i]
        );
    }
    println!(
        "eq. 8 on independent data: max |Q(1 - L T)| = {:.3} at {:.1} Hz (< {}: {})",
        d.stability.max_magnitude, d.stability.argmax_hz, d.stability.threshold, d.stability.satisfied
    );
    print!("{}", table(&run.result.records, run.result.stop));
    let plots = figures(&run, dir)?;
    println!(
        "report: {}; figures: {} (SVG, PNG, PDF)",
        dir.join("report.html").display(),
        plots
    );
    Ok(run)
}

/// Writes the run's figures as SVG, PNG and PDF (vector, 3.5 or 7 in wide: for a paper as they
/// are) and its page again, now linking them; the number of figures.
#[allow(dead_code)] // not every example runs a case
pub fn figures(run: &ilc::experiment::RunOutcome, dir: &std::path::Path) -> Result<usize, Box<dyn std::error::Error>> {
    use ilc_plot::Format;
    let plots = ilc::experiment::plots::write_plots(run, dir)?;
    ilc_plot::render::write_all(&plots, &[Format::Png, Format::Pdf])?;
    ilc::experiment::page::write(&run.report, &run.design, dir, None)?;
    Ok(plots.len())
}

/// A field of `/proc/self/status` in MB (`VmRSS`: resident now, `VmHWM`: its peak; Linux).
#[allow(dead_code)] // only the measuring examples read it
pub fn status_mb(field: &str) -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| {
            l.strip_prefix(field)?
                .trim_start_matches(':')
                .trim()
                .strip_suffix("kB")?
                .trim()
                .parse::<f64>()
                .ok()
        })
        .map_or(f64::NAN, |kb| kb / 1e3)
}
