//! `ilc`: the command line with the shipped robots registered by their plugin types.

use flexible_link::FlexibleLinkPlugin;
use gantry_tau::GantryTauPlugin;
use ilc_cli::Registry;
use std::process::ExitCode;

fn main() -> ExitCode {
    // The first registered robot is the default of `ilc compare-estimators` and `ilc serve`.
    ilc_cli::main(Registry::new().with(GantryTauPlugin).with(FlexibleLinkPlugin))
}
