//! `aar-hil fg-scene`: the aircraft models FlightGear draws for the rig.

use std::path::PathBuf;

use clap::Args;

use crate::cli_error::CliError;
use crate::load;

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

pub(crate) fn run_fg_scene(args: FgSceneArgs) -> Result<(), CliError> {
    use aar_hil::flightgear::scene::{self, ReceiverScene};
    use aar_hil::flightgear::tanker_scene::TankerScene;
    let cfg = load(&args.config)?;
    let layout = cfg.vision.layout(None).map_err(|e| CliError::bad(format!("marker layout: {e}")))?;
    let mut files = ReceiverScene::new(&layout, cfg.control.scenario.receptacle_in_receiver_m).files();
    if cfg.flightgear.tanker.model == TankerScene::model_path() {
        let tanker = TankerScene::for_boom(&cfg.control.boom)
            .map_err(|e| CliError::bad(format!("{}: {e}", args.config.display())))?;
        files.extend(tanker.files());
    }
    let files = scene::write_files(&args.out, files).map_err(CliError::failed)?;
    for f in &files {
        println!("{}", f.display());
    }
    Ok(())
}
