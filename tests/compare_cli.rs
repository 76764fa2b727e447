//! `aar-hil compare` and the `--marker-detector` choice as a user runs
//! them: an unknown detector name (on the command line or in the config) and
//! a template file that cannot be read exit 2 naming it; a short comparison
//! writes its table, its CSV and its plots with a row per detector, and the
//! table of each detector from varied starts.

mod common;

fn stderr_of(args: &[&str]) -> (Option<i32>, String) {
    let out = common::aar_hil().args(args).output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn an_unknown_detector_name_exits_2_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    for args in [
        vec!["compare", "--out", out, "--detectors", "leds,surf"],
        vec!["sim", "--out", out, "--marker-detector", "surf"],
        vec!["replay", out, "--telemetry", "x.csv", "--marker-detector", "surf"],
    ] {
        let (code, err) = stderr_of(&args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains("surf") && err.contains("sift"), "{args:?}: {err}");
    }
    let (_dir, cfg) =
        common::sim_config_with(&[("\n[vision]\n", "\n[vision]\nmarker_detector = \"surf\"\n")]);
    let (code, err) = stderr_of(&["compare", "--config", cfg.to_str().unwrap(), "--out", out]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("marker_detector") && err.contains("surf"), "{err}");
}

#[test]
fn a_template_that_cannot_be_read_exits_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    for (name, bytes) in [("missing.png", None), ("garbage.png", Some(&b"not a PNG"[..]))] {
        if let Some(b) = bytes {
            std::fs::write(dir.path().join(name), b).unwrap();
        }
        let path = dir.path().join(name);
        let shape = format!(
            "\n[vision]\nmarker_detector = \"sift\"\nshape.template = \"{}\"\nshape.template_corners_px = [[1.0, 1.0], [9.0, 1.0], [9.0, 9.0], [1.0, 9.0]]\n",
            path.display()
        );
        let (_cfg_dir, cfg) = common::sim_config_with(&[("\n[vision]\n", &shape)]);
        let (code, err) =
            stderr_of(&["compare", "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        assert_eq!(code, Some(2), "{name}: {err}");
        assert!(err.contains(&path.display().to_string()), "{name}: {err}");
    }
}

#[test]
fn a_short_comparison_writes_a_row_and_a_curve_per_detector() {
    let dir = tempfile::tempdir().unwrap();
    // 8 s of the approach: enough for every detector to measure, short for the test.
    let (_cfg_dir, cfg) = common::sim_config_with(&[("timeout_s = 90.0", "timeout_s = 8.0")]);
    let out = common::aar_hil()
        .args(["-q", "compare", "--config", cfg.to_str().unwrap(), "--out", dir.path().to_str().unwrap()])
        .args(["--detectors", "leds,orb,snake"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    for f in
        ["compare.md", "frames.csv", "fig11_marker_error.png", "pose_error_glsdc_lhm.png", "template.png"]
    {
        let meta = std::fs::metadata(dir.path().join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(meta.len() > 100, "{f} is empty");
    }
    let md = std::fs::read_to_string(dir.path().join("compare.md")).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("frames.csv")).unwrap();
    // The start-dependence table: every detector from the true pose, the
    // snake also from an outline twice too large, a value per range.
    assert!(md.contains("### Where each detector starts from"), "{md}");
    for (d, start) in [("leds", "true pose"), ("orb", "prior 20 cm sideways"), ("snake", "outline x2.0")] {
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {d} | {start} |")))
            .unwrap_or_else(|| panic!("no start row for {d} from {start}:\n{md}"));
        assert_eq!(row.matches('|').count(), 6, "{row}");
    }
    for d in ["leds", "orb", "snake"] {
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {d} |")))
            .unwrap_or_else(|| panic!("no row for {d}:\n{md}"));
        assert!(row.contains("| no |") || row.contains("| yes |"), "{row}");
        // Each detector measured ε on some frames.
        let eps: Vec<f64> = csv
            .lines()
            .filter(|l| l.starts_with(&format!("{d},")))
            .filter_map(|l| l.split(',').nth(4)?.parse().ok())
            .collect();
        assert!(!eps.is_empty(), "{d} measured no frame");
    }
}
