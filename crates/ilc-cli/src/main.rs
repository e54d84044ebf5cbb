//! `ilc`: the command line with the shipped robots registered by their plugin types, and the
//! simulated EGM controller around the simulated Gantry-Tau (`ilc serve`).

mod serve;

use clap::{Parser, Subcommand};
use flexible_link::FlexibleLinkPlugin;
use gantry_tau::GantryTauPlugin;
use ilc_cli::Registry;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "ilc",
    version,
    about = "Estimation-based iterative learning control for robots",
    after_help = "Examples:\n  ilc run robots/gantry-tau/experiments/case2.toml --out /tmp/case2\n  ilc check robots/gantry-tau/experiments/case1.toml\n  ilc report /tmp/case2\n  ilc compare-estimators --out /tmp/estimators\n  ilc robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Top,
}

#[derive(Subcommand)]
enum Top {
    #[command(flatten)]
    Workbench(ilc_cli::Command),
    /// A simulated ABB EGM controller around the simulated Gantry-Tau, on real UDP: it sends
    /// first, every 4 ms, one session per trial, with fault injection.
    #[command(
        after_help = "Example:\n  ilc serve --egm --to 127.0.0.1:6510 --sensor-stream 127.0.0.1:6511 --loss 0.02\n\nIt binds 127.0.0.1 unless --bind names another address and --allow-remote is given."
    )]
    Serve(serve::Serve),
}

fn main() -> ExitCode {
    // The first registered robot is the default of `ilc compare-estimators`.
    let registry = Registry::new().with(GantryTauPlugin).with(FlexibleLinkPlugin);
    ilc_cli::finish(match Cli::parse().command {
        Top::Workbench(command) => ilc_cli::run(&registry, command),
        Top::Serve(args) => serve::serve(args),
    })
}
