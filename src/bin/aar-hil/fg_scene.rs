//! `aar-hil fg-scene`: the aircraft models FlightGear draws for the rig.

use super::*;

#[derive(Args)]
pub(crate) struct FgSceneArgs {
    /// Config file (TOML). The receiver model is always written; the tanker
    /// model (the KC-135 with its boom animated) when the config's
    /// flightgear.tanker.model is Aircraft/aar-tanker/Models/aar-tanker.xml.
    #[arg(long, default_value = "config/fg-loop.toml")]
    config: PathBuf,
    /// Aircraft directory to write into (FlightGear's --fg-aircraft).
    #[arg(long, value_name = "DIR", default_value = "flightgear/Aircraft")]
    out: PathBuf,
}

pub(crate) fn run_fg_scene(args: FgSceneArgs) -> ExitCode {
    use aar_hil::flightgear::scene::{self, ReceiverScene, SceneError};
    use aar_hil::flightgear::tanker_scene::TankerScene;
    let cfg = match load(&args.config) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let mut files = match ReceiverScene::from_config(&cfg) {
        Ok(s) => s.files(),
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(if matches!(e, SceneError::Markers(_)) { 2 } else { 1 });
        }
    };
    if cfg.flightgear.tanker.model == TankerScene::model_path() {
        match TankerScene::from_config(&cfg) {
            Ok(t) => files.extend(t.files()),
            Err(e) => {
                eprintln!("error: {}: {e}", args.config.display());
                return ExitCode::from(2);
            }
        }
    }
    match scene::write_files(&args.out, files) {
        Ok(files) => {
            for f in &files {
                println!("{}", f.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
