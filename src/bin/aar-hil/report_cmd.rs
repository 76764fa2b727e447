//! `aar-hil report`: plots from telemetry.

use super::*;

#[derive(Args)]
pub(crate) struct ReportArgs {
    /// Telemetry CSV file.
    telemetry: PathBuf,
    /// Directory for the PNG files (created if missing).
    #[arg(long, default_value = "out")]
    out: PathBuf,
}

pub(crate) fn run_report(args: ReportArgs) -> ExitCode {
    match aar_hil::report::run(&args.telemetry, &args.out) {
        Ok(files) => {
            for f in &files {
                println!("{}", f.display());
            }
            if files.is_empty() {
                eprintln!("warning: {}: no column held data to plot", args.telemetry.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            // A file the user named that cannot be read or parsed is bad input.
            let bad_input = matches!(
                e,
                aar_hil::report::ReportError::Io { .. } | aar_hil::report::ReportError::Table { .. }
            );
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}
