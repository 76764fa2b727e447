//! `aar-hil fg-scene`: the receiver model FlightGear draws.

use super::*;

#[derive(Args)]
pub(crate) struct FgSceneArgs {
    /// Config file (TOML).
    #[arg(long, default_value = "config/sim.toml")]
    config: PathBuf,
    /// Aircraft directory to write into (FlightGear's --fg-aircraft).
    #[arg(long, value_name = "DIR", default_value = "flightgear/Aircraft")]
    out: PathBuf,
}

pub(crate) fn run_fg_scene(args: FgSceneArgs) -> ExitCode {
    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    use aar_hil::flightgear::scene::{ReceiverScene, SceneError};
    match ReceiverScene::from_config(&cfg).and_then(|scene| scene.write_dir(&args.out)) {
        Ok(files) => {
            for f in &files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if matches!(e, SceneError::Markers(_)) { 2 } else { 1 })
        }
    }
}
