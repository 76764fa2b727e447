//! Monte Carlo with the vision pipeline in the loop (`montecarlo --vision
//! pipeline`): every frame rendered by the synthetic camera and measured by
//! the pipeline, in simulated time. The same seed gives the same rows bit
//! for bit (a run alone as a shard equals it in the whole campaign), runs
//! dock in light turbulence, and the rows carry what the vision did.

mod common;

use std::path::Path;

use serde_json::Value;

fn campaign(dir: &Path, name: &str, extra: &[&str]) -> (Vec<Value>, String) {
    let jsonl = dir.join(format!("{name}.jsonl"));
    let out = common::aar_hil()
        .args(["montecarlo", "--vision", "pipeline", "--runs", "2", "--turbulence", "light", "--seed", "11"])
        .arg("--config")
        .arg(common::fgfs::repo().join("config/sim.toml"))
        .arg("--jsonl")
        .arg(&jsonl)
        .arg("--csv")
        .arg(dir.join(format!("{name}.csv")))
        .args(extra)
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{err}");
    let text = std::fs::read_to_string(&jsonl).unwrap();
    let rows = text
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).unwrap())
        .filter_map(|v| v.get("run").cloned())
        .collect();
    (rows, err)
}

#[test]
fn pipeline_in_the_loop_is_deterministic_and_docks() {
    let dir = tempfile::tempdir().unwrap();
    let (a, err) = campaign(dir.path(), "a", &[]);
    // Run 1 again, alone, as the second shard of the same campaign.
    let (b, _) = campaign(dir.path(), "b", &["--shard", "1/2"]);
    assert_eq!(a.len(), 2);
    assert_eq!(b, a[1..], "the same seed must give the same run");
    for r in &a {
        let frames = r["frames"].as_u64().unwrap();
        let tracked = r["frames_tracked"].as_u64().unwrap();
        eprintln!(
            "run {}: docked {}, miss {:.3} m, {tracked}/{frames} frames tracked, first lock {}, worst error {:.3} m",
            r["run"],
            r["docked"],
            r["miss_m"].as_f64().unwrap(),
            r["first_lock_frame"],
            r["worst_error_m"].as_f64().unwrap()
        );
        assert_eq!(r["docked"], true, "{r}");
        assert!(frames > 300, "{r}");
        assert!(tracked as f64 >= 0.95 * frames as f64, "{r}");
        assert!(r["first_lock_frame"].as_u64().unwrap() <= 10, "{r}");
        // Near contact the boom hides LEDs (measured: 0.04-0.19 m at worst).
        assert!(r["worst_error_m"].as_f64().unwrap() < 0.3, "{r}");
        // The shipped config draws the plain camera, and the row says so.
        let look = &r["appearance"];
        assert_eq!(
            (look["exposure"].as_f64(), look["red_beacon"].as_bool()),
            (Some(1.0), Some(false)),
            "{r}"
        );
        assert!(look["sun_glint_at"].is_null(), "{r}");
    }
    assert!(err.contains("x real time per thread"), "{err}");
}
