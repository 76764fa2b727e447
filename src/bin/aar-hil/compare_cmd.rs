//! `aar-hil compare`: the marker detectors compared in the closed loop.

use std::path::PathBuf;

use clap::Args;

use aar_hil::vision::MarkerDetector;

use crate::cli_error::CliError;
use crate::load;

/// A `--marker-detector` value: leds, sift, orb or snake.
pub(crate) fn parse_detector(s: &str) -> Result<MarkerDetector, String> {
    MarkerDetector::parse(s)
}

#[derive(Args)]
pub(crate) struct CompareArgs {
    /// Config file (its [vision], [control] and turbulence seed are used for every run).
    #[arg(long, default_value = "config/sim.toml")]
    config: PathBuf,
    /// Directory for compare.md, frames.csv and the PNG plots (created if missing).
    #[arg(long, default_value = "out/compare")]
    out: PathBuf,
    /// The detectors to run, comma-separated.
    #[arg(long, value_delimiter = ',', value_parser = parse_detector, default_value = "leds,sift,orb,snake")]
    detectors: Vec<MarkerDetector>,
    /// Seed of the synthetic camera's noise, the same for every run.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

pub(crate) fn run_compare(args: CompareArgs) -> Result<(), CliError> {
    let cfg = load(&args.config)?;
    let opts = aar_hil::report::compare::CompareOptions {
        detectors: args.detectors,
        out_dir: args.out,
        seed: args.seed,
    };
    let c = aar_hil::report::compare::run(&cfg, &opts).map_err(|e| CliError::bad_if(e.is_bad_input(), e))?;
    print!("{}", c.markdown);
    for f in &c.files {
        println!("{}", f.display());
    }
    Ok(())
}
