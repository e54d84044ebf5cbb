//! `ilc`: run, check and report estimation-based ILC experiments from TOML files.

mod experiment;
mod png;
mod progress;
mod serve;
mod step;

use clap::{Parser, Subcommand};
use gantry_tau::cases::{self, Case, Design, EstimatorChoice, Setup};
use gantry_tau::compare;
use ilc_core::report::{Report, write_json};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "ilc",
    version,
    about = "Estimation-based iterative learning control for robots",
    after_help = "Examples:\n  ilc run robots/gantry-tau/experiments/case2.toml --out /tmp/case2\n  ilc check robots/gantry-tau/experiments/case1.toml\n  ilc report /tmp/case2\n  ilc compare-estimators --out /tmp/estimators"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run an experiment: identification, design check (eq. 8), ILC iterations, report, plots.
    #[command(
        after_help = "Examples:\n  ilc run robots/gantry-tau/experiments/case2.toml --out /tmp/x\n  ilc run case1.toml --out out/c1 --resume        # continue after a crash\n  ilc run case2.toml --json | jq .               # one JSON line per iteration"
    )]
    Run {
        /// The experiment file (TOML).
        experiment: PathBuf,
        /// Output folder (default: the file's `output`, or out/<label>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Seed of the simulation (overrides the file's).
        #[arg(long)]
        seed: Option<u64>,
        /// Continue the run from the checkpoint in the output folder.
        #[arg(long)]
        resume: bool,
        /// Replace a finished run in the output folder, and run a design that fails eq. 8.
        #[arg(long)]
        force: bool,
        /// No progress output.
        #[arg(long, conflicts_with = "json")]
        quiet: bool,
        /// Progress as JSON lines on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Check an experiment without running its iterations: the file, the path (reach, strokes,
    /// collisions, gauge range), the identification, eq. 8 and the lifted check of the design.
    #[command(after_help = "Example:\n  ilc check robots/gantry-tau/experiments/case3.toml")]
    Check {
        /// The experiment file (TOML).
        experiment: PathBuf,
        /// Seed (overrides the file's).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Compare the estimators on the simulated Gantry-Tau (paper Fig. 8).
    #[command(after_help = "Example:\n  ilc compare-estimators --out out/estimators --seed 1 --seeds 3")]
    CompareEstimators {
        /// Output folder.
        #[arg(long, default_value = "out/estimators")]
        out: PathBuf,
        /// First seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// How many seeds, from --seed on.
        #[arg(long, default_value_t = 3)]
        seeds: u64,
        /// Robot parameter file (default: the shipped one).
        #[arg(long)]
        robot_config: Option<PathBuf>,
    },
    /// Identify the loops of a case from PRBS trials (output-error models, cross-validated).
    #[command(after_help = "Example:\n  ilc ident --case case1 --out out/ident")]
    Ident {
        /// Which case's loops: case1 (motor references → motor angles), case2 (tool reference →
        /// estimate), case3 (tool reference → gauges).
        #[arg(long, default_value = "case1")]
        case: String,
        /// Estimator for case 2 (complementary, rts, eks).
        #[arg(long, default_value = "complementary")]
        estimator: String,
        /// Seed of the simulation.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder for ident.json.
        #[arg(long, default_value = "out/ident")]
        out: PathBuf,
    },
    /// One ILC step between trials run elsewhere: read the lab's log of trial k, compute
    /// u_{k+1}, run the safety checks and write STATE/command_{k+1}.csv (the file workflow).
    #[command(
        after_help = "Examples:\n  ilc step case1_lab.toml --state lab/ --init              # writes lab/command_0.csv\n  ilc step case1_lab.toml --state lab/ --trial log_0.csv   # reads it, writes lab/command_1.csv\n\nThe experiment must give `[law] model` (no identification trials are run) and, for the\ncomplementary filter, `complementary_cutoff_hz`."
    )]
    Step {
        /// The experiment file (TOML).
        experiment: PathBuf,
        /// Folder holding the whole state of the run (commands, logs, checkpoint, report).
        #[arg(long)]
        state: PathBuf,
        /// The log of the trial the last command asked for.
        #[arg(long, required_unless_present = "init", conflicts_with = "init")]
        trial: Option<PathBuf>,
        /// Start: write command_0.csv from the reference.
        #[arg(long)]
        init: bool,
        /// Start over in a folder that holds a run, or run a design that fails eq. 8.
        #[arg(long)]
        force: bool,
    },
    /// A simulated ABB EGM controller around the simulated Gantry-Tau, on real UDP: it sends
    /// first, every 4 ms, one session per trial, with fault injection.
    #[command(
        after_help = "Example:\n  ilc serve --egm --to 127.0.0.1:6510 --sensor-stream 127.0.0.1:6511 --loss 0.02\n\nIt binds 127.0.0.1 unless --bind names another address and --allow-remote is given."
    )]
    Serve(serve::Serve),
    /// Re-render the plots (SVG, PNG) and the summary of a finished run.
    #[command(after_help = "Example:\n  ilc report /tmp/case2")]
    Report {
        /// The run's output folder.
        dir: PathBuf,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

type Failure = Box<dyn std::error::Error>;

fn dispatch(command: Command) -> Result<ExitCode, Failure> {
    match command {
        Command::Run {
            experiment,
            out,
            seed,
            resume,
            force,
            quiet,
            json,
        } => {
            let mode = if json {
                progress::Mode::Json
            } else if quiet {
                progress::Mode::Quiet
            } else {
                progress::Mode::Bar
            };
            run(&experiment, out, seed, resume, force, mode)
        }
        Command::Check { experiment, seed } => check(&experiment, seed),
        Command::CompareEstimators {
            out,
            seed,
            seeds,
            robot_config,
        } => {
            let mut setup = Setup::default();
            if let Some(p) = robot_config {
                setup.config = gantry_tau::GantryTauConfig::from_file(&p)?;
            }
            let seeds: Vec<u64> = (0..seeds.max(1)).map(|i| seed + i).collect();
            let summary = compare::compare_estimators(&setup, &seeds, &out)?;
            print!("{}", compare::table(&summary));
            for axis in ["x", "y"] {
                png::render(&out.join(format!("estimation_error_{axis}.svg")))?;
            }
            println!("wrote {}", out.join("estimators.json").display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Ident {
            case,
            estimator,
            seed,
            out,
        } => ident(&case, &estimator, seed, &out),
        Command::Report { dir } => report(&dir),
        Command::Serve(args) => serve::serve(args),
        Command::Step {
            experiment,
            state,
            trial,
            init,
            force,
        } => step::step(&experiment, &state, trial.as_deref(), init, force),
    }
}

/// Files a run writes into its folder.
const RUN_FILES: [&str; 6] = [
    "report.json",
    "checkpoint.json",
    "iterations.csv",
    "design.json",
    "checkpoint.json.tmp",
    "report.json.tmp",
];

fn run(
    file: &Path,
    out: Option<PathBuf>,
    seed: Option<u64>,
    resume: bool,
    force: bool,
    mode: progress::Mode,
) -> Result<ExitCode, Failure> {
    let mut loaded = experiment::load(file)?;
    if loaded.model.is_some() {
        return Err(format!(
            "{}: law.model: used by `ilc step` only (`ilc run` identifies its own model)",
            file.display()
        )
        .into());
    }
    if let Some(s) = seed {
        loaded.spec.seed = s;
    }
    loaded.spec.force = force;
    let out = out.unwrap_or(loaded.output.clone());
    let has_run = RUN_FILES[..2].iter().any(|f| out.join(f).exists());
    if resume && !out.join("checkpoint.json").exists() {
        return Err(format!("{}: no checkpoint.json to resume from", out.display()).into());
    }
    if has_run && !resume {
        if !force {
            return Err(format!(
                "{} already holds a run: --resume continues it, --force replaces it",
                out.display()
            )
            .into());
        }
        for f in RUN_FILES {
            let p = out.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            }
        }
        let signals = out.join("signals");
        if signals.exists() {
            std::fs::remove_dir_all(&signals).map_err(|e| format!("{}: {e}", signals.display()))?;
        }
    }
    let mut progress = progress::Progress::new(mode);
    if loaded.robot == "flexible-link" {
        return run_flexible(file, &loaded, &out, resume, mode, &mut progress);
    }
    let run = cases::run_case_with(&loaded.spec, &loaded.setup, &out, resume, &mut progress).map_err(|e| {
        let key = match &e {
            cases::CaseError::Engine(ilc_core::EngineError::UnstableDesign { .. })
            | cases::CaseError::NoStableQ { .. } => "law: ",
            cases::CaseError::Plant(_) => "path: ",
            _ => "",
        };
        format!("{}: {key}{e}", file.display())
    })?;
    let plots = cases::write_plots(&run, &out)?;
    for p in &plots {
        png::render(p)?;
    }
    if mode != progress::Mode::Json {
        if mode == progress::Mode::Bar {
            println!("{}: {}", loaded.spec.label, run.design.learning);
            print!("{}", cases::table(&run));
        }
        println!("report: {}", out.join("report.json").display());
    }
    Ok(ExitCode::SUCCESS)
}

fn run_flexible(
    file: &Path,
    loaded: &experiment::Loaded,
    out: &Path,
    resume: bool,
    mode: progress::Mode,
    progress: &mut progress::Progress,
) -> Result<ExitCode, Failure> {
    let name = format!("{:?}", loaded.spec.case).to_lowercase();
    let (_, outcome) = flexible_link::cases::run_case(&name, loaded.spec.seed, out, resume, progress)
        .map_err(|e| format!("{}: {e}", file.display()))?;
    let recs = &outcome.result.records;
    let k: Vec<f64> = recs.iter().map(|r| r.k as f64).collect();
    let tip: Vec<f64> = recs.iter().map(|r| r.tool_error_percent["y"]).collect();
    let motor: Vec<f64> = recs
        .iter()
        .map(|r| r.motor_error_percent.first().copied().unwrap_or(f64::NAN))
        .collect();
    let svg = ilc_core::svg::line_plot(
        &format!("flexible link {name}: error in % of iteration 0"),
        "iteration k",
        "error 2-norm (% of k = 0)",
        &[
            ilc_core::svg::Series {
                label: "tip Y (eq. 18)",
                x: &k,
                y: &tip,
            },
            ilc_core::svg::Series {
                label: "motor angle (eq. 17)",
                x: &k,
                y: &motor,
            },
        ],
    );
    let plot = out.join("error_reduction.svg");
    std::fs::write(&plot, svg).map_err(|e| format!("{}: {e}", plot.display()))?;
    png::render(&plot)?;
    if mode != progress::Mode::Json {
        let t3 = ilc_core::report::table3(recs);
        println!(
            "flexible link {name}: tip Y {:.2} % of iteration 0 (mean 5-10); report: {}",
            t3.get("y").copied().unwrap_or(f64::NAN),
            out.join("report.json").display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn print_design(design: &Design) {
    println!("estimator: {}\nlearning:  {}", design.estimator, design.learning);
    let id = &design.identified;
    for (i, ch) in id.channels.iter().enumerate() {
        let m = &id.models[i];
        println!(
            "  {ch}: identified order {} delay {} (cross-validated fit {:.1} %)",
            m.a().len() - 1,
            -m.shift(),
            id.fit_percent[i]
        );
    }
    let s = &design.stability;
    println!(
        "eq. 8 on independent data: max |Q(1 - L T)| = {:.3} at {:.1} Hz (threshold {}): {}",
        s.max_magnitude,
        s.argmax_hz,
        s.threshold,
        if s.satisfied { "passes" } else { "FAILS" }
    );
}

fn check(file: &Path, seed: Option<u64>) -> Result<ExitCode, Failure> {
    let mut loaded = experiment::load(file)?;
    if loaded.robot == "flexible-link" {
        let chain = flexible_link::Chain::default_chain();
        println!(
            "{}: flexible-link {:?}: {} segments, {:.3} m; the case identifies its loop and checks eq. 8 on independent data when it runs",
            file.display(),
            loaded.spec.case,
            chain.segments().len(),
            chain.length()
        );
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(s) = seed {
        loaded.spec.seed = s;
    }
    let robot = loaded.setup.robot(loaded.spec.seed)?;
    let motion = robot.validate_path(&loaded.setup.path, loaded.spec.case == Case::Case3)?;
    println!(
        "{}: path of {} samples reachable, within strokes; closest links {:.1} mm, closest frame clearance {:.1} mm",
        file.display(),
        loaded.setup.path.len(),
        motion.min_link_distance_m * 1e3,
        motion.min_frame_clearance_m * 1e3
    );
    let design = cases::check_case(&loaded.spec, &loaded.setup)?;
    print_design(&design);
    let n = loaded.setup.path.len().min(500);
    if let Some(lifted) = cases::lifted_check(loaded.spec.law, &design, n)? {
        for (ch, c) in lifted {
            println!(
                "  {ch}: lifted ‖Q(I - L T)‖₂ over {n} samples = {:.3} ({})",
                c.spectral_norm,
                if c.monotone() {
                    "monotone"
                } else {
                    "not monotone from every start: a padded zero-phase Q is no contraction"
                }
            );
        }
    } else {
        println!("  norm-optimal ILC: monotone on its model by construction");
    }
    if design.stability.satisfied {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "error: {}: the design fails eq. 8 on independent data; `ilc run --force` runs it anyway",
            file.display()
        );
        Ok(ExitCode::FAILURE)
    }
}

fn parse_case(case: &str) -> Result<Case, Failure> {
    Ok(match case {
        "case1" => Case::Case1,
        "case2" => Case::Case2,
        "case3" => Case::Case3,
        other => return Err(format!("--case: unknown case `{other}` (case1, case2, case3)").into()),
    })
}

fn ident(case: &str, estimator: &str, seed: u64, out: &Path) -> Result<ExitCode, Failure> {
    let case = parse_case(case)?;
    let choice = match (case, estimator) {
        (Case::Case1, _) => EstimatorChoice::MotorAngles,
        (Case::Case3, _) => EstimatorChoice::Gauges,
        (Case::Case2, "complementary") => EstimatorChoice::Complementary,
        (Case::Case2, "rts") => EstimatorChoice::Rts,
        (Case::Case2, "eks") => EstimatorChoice::Eks,
        (_, other) => {
            return Err(format!("--estimator: unknown estimator `{other}` (complementary, rts, eks)").into());
        }
    };
    let setup = Setup::default();
    let mut robot = setup.robot(seed)?;
    let spec = cases::CaseSpec {
        estimator: choice,
        ..cases::CaseSpec::shipped(case, seed)
    };
    let mut est = cases::build_estimator(&spec, &setup)?;
    let id = cases::identify_case(&mut robot, case, est.as_mut())?;
    for (i, ch) in id.channels.iter().enumerate() {
        let m = &id.models[i];
        println!(
            "{ch}: q^-{} B/A, B = {:?}, A = {:?} (cross-validated fit {:.1} %)",
            -m.shift(),
            m.b(),
            m.a(),
            id.fit_percent[i]
        );
    }
    let file = out.join("ident.json");
    write_json(&file, &id)?;
    println!("wrote {}", file.display());
    Ok(ExitCode::SUCCESS)
}

fn report(dir: &Path) -> Result<ExitCode, Failure> {
    let read = |name: &str| -> Result<String, Failure> {
        let p = dir.join(name);
        std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()).into())
    };
    let report: Report = serde_json::from_str(&read("report.json")?)
        .map_err(|e| format!("{}: {e}", dir.join("report.json").display()))?;
    let design: Design = serde_json::from_str(&read("design.json")?)
        .map_err(|e| format!("{}: {e}", dir.join("design.json").display()))?;
    let plots = cases::plots_from(&report.case, &report.iterations, &design, dir)?;
    for p in &plots {
        png::render(p)?;
    }
    println!(
        "{} ({}): {} iterations, stop {:?}, best k = {}",
        report.case,
        report.robot,
        report.iterations.len(),
        report.stop,
        report.best_k
    );
    println!("estimator: {}\nlearning:  {}", report.estimator, report.learning);
    let g = |a: &str| report.table3.get(a).copied().unwrap_or(f64::NAN);
    println!(
        "Table 3 (mean of eq. 18 over iterations 5-10): X {:.2} %, Y {:.2} %",
        g("x"),
        g("y")
    );
    println!("plots: {} SVG + PNG in {}", plots.len(), dir.display());
    Ok(ExitCode::SUCCESS)
}
