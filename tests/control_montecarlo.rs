//! Monte Carlo: reproducible from the seed, a small campaign in-process, and
//! the `aar-hil montecarlo` and `aar-hil sim` commands end to end (CSV rows,
//! last-line JSON keys).

use std::path::{Path, PathBuf};
use std::process::Command;

use aar_hil::config::Config;
use aar_hil::control::turbulence::TurbulenceLevel;
use aar_hil::montecarlo::{self, MonteCarloOptions};

fn shipped_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml")
}

/// A scratch file path unique to this process and test.
fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("aar-hil-{}-{name}", std::process::id()))
}

/// The numeric value of `"key":` in a flat JSON object.
fn json_number(line: &str, key: &str) -> f64 {
    let pat = format!("\"{key}\":");
    let start = line.find(&pat).unwrap_or_else(|| panic!("{key} missing in {line}")) + pat.len();
    let rest = &line[start..];
    let end = rest.find([',', '}']).unwrap();
    rest[..end].trim_matches('"').parse().unwrap_or_else(|_| panic!("{key}: {}", &rest[..end]))
}

#[test]
fn campaign_is_reproducible_and_mostly_docks_in_light_turbulence() {
    let cfg = Config::load(&shipped_path()).unwrap();
    let opts = MonteCarloOptions { runs: 24, level: TurbulenceLevel::Light, seed: 7 };
    let (a, sa) = montecarlo::run(&cfg, &opts, |_, _| {}).unwrap();
    let (b, _) = montecarlo::run(&cfg, &opts, |_, _| {}).unwrap();
    assert_eq!(a, b, "same seed, same campaign");
    assert!(sa.success_rate >= 0.9, "{sa:?}");
    assert!(sa.ci95_low <= sa.success_rate && sa.success_rate <= sa.ci95_high);
    let (c, _) = montecarlo::run(&cfg, &MonteCarloOptions { seed: 8, ..opts }, |_, _| {}).unwrap();
    assert_ne!(a[0].initial_offset_m, c[0].initial_offset_m);
}

#[test]
fn montecarlo_command_writes_rows_and_a_json_summary() {
    let csv = scratch("mc.csv");
    let out = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["montecarlo", "--runs", "12", "--turbulence", "moderate", "--seed", "3", "--csv"])
        .arg(&csv)
        .arg("--config")
        .arg(shipped_path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap();
    assert_eq!(json_number(last, "runs"), 12.0);
    for key in ["successes", "success_rate", "ci95_low", "ci95_high", "p95_miss_m"] {
        json_number(last, key);
    }
    assert!(String::from_utf8_lossy(&out.stderr).contains("12/12 runs"), "no progress on stderr");
    let rows = std::fs::read_to_string(&csv).unwrap();
    let _ = std::fs::remove_file(&csv);
    assert_eq!(rows.lines().count(), 13, "header + one row per run");
    let bad = Command::new(env!("CARGO_BIN_EXE_aar-hil"))
        .args(["montecarlo", "--runs", "1", "--turbulence", "stormy"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
}
