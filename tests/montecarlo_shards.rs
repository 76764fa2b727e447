//! A Monte Carlo campaign cut into shards and merged: the merged summary is
//! the single-machine one, and a shard that is missing, cut short or from
//! another campaign is named instead of being summarised. Then the same
//! through a one-node Slurm: an array job of shards and a dependent merge
//! job (`slurm/campaign.sh`).

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

fn montecarlo(args: &[&str]) -> Output {
    let config = common::fgfs::repo().join("config/sim.toml");
    common::aar_hil().arg("montecarlo").arg("--config").arg(config).args(args).output().unwrap()
}

/// A campaign of 24 runs in moderate turbulence (seed 5), or shard `k/n` of it.
fn campaign(dir: &Path, shard: Option<&str>) -> (PathBuf, Output) {
    let name = shard.map_or("whole".to_string(), |s| s.replace('/', "-of-"));
    let jsonl = dir.join(format!("{name}.jsonl"));
    let csv = dir.join(format!("{name}.csv"));
    let mut args = vec!["--runs", "24", "--turbulence", "moderate", "--seed", "5"];
    if let Some(s) = shard {
        args.extend(["--shard", s]);
    }
    let (j, c) = (jsonl.to_str().unwrap().to_string(), csv.to_str().unwrap().to_string());
    args.extend(["--jsonl", &j, "--csv", &c]);
    let out = montecarlo(&args);
    (jsonl, out)
}

/// The last line of stdout as JSON, without the wall time (the one field a
/// merge cannot reproduce: it is the shards' sum).
fn summary(out: &Output) -> Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut v: Value = serde_json::from_str(text.trim_end().lines().last().unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_time_s").expect("wall_time_s");
    v
}

fn merge(files: &[&Path]) -> Output {
    let mut c = common::aar_hil();
    c.args(["montecarlo", "merge"]).args(files);
    c.output().unwrap()
}

#[test]
fn three_shards_merge_into_the_single_machine_summary_and_bad_shards_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let (_, whole) = campaign(dir.path(), None);
    let whole = summary(&whole);
    assert_eq!(whole["runs"], 24);
    let shards: Vec<PathBuf> = (0..3)
        .map(|k| {
            let (path, out) = campaign(dir.path(), Some(&format!("{k}/3")));
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            path
        })
        .collect();
    // In any order.
    let merged = summary(&merge(&[&shards[2], &shards[0], &shards[1]]));
    assert_eq!(merged, whole, "merged shards differ from the single-machine campaign");

    // A missing shard is named with its runs, and nothing is summarised.
    let out = merge(&[&shards[0], &shards[2]]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("1/3 (runs 8..16)"), "{err}");
    assert!(out.stdout.is_empty());

    // A shard killed while writing: no end line, the last line cut.
    let text = std::fs::read_to_string(&shards[1]).unwrap();
    let cut = dir.path().join("killed.jsonl");
    std::fs::write(&cut, &text[..text.len() * 2 / 3]).unwrap();
    let out = merge(&[&shards[0], &cut, &shards[2]]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("killed.jsonl") && err.contains("shard 1/3 is incomplete"), "{err}");

    // A shard whose config is refused writes no file: the merge names it.
    let bad_cfg = dir.path().join("bad.toml");
    std::fs::write(&bad_cfg, "[world]\nnonsense = 1\n").unwrap();
    let lost = dir.path().join("lost.jsonl");
    let out = common::aar_hil()
        .args(["montecarlo", "--runs", "24", "--turbulence", "moderate", "--seed", "5", "--shard", "1/3"])
        .arg("--config")
        .arg(&bad_cfg)
        .arg("--jsonl")
        .arg(&lost)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(!lost.exists());

    // A shard of another campaign (another seed) does not merge.
    let other = dir.path().join("other.jsonl");
    let out = montecarlo(&[
        "--runs",
        "24",
        "--turbulence",
        "moderate",
        "--seed",
        "6",
        "--shard",
        "1/3",
        "--jsonl",
        other.to_str().unwrap(),
        "--csv",
        dir.path().join("other.csv").to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let out = merge(&[&shards[0], &other, &shards[2]]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("other.jsonl") && err.contains("seed 6"), "{err}");
}

#[test]
fn a_two_shard_campaign_on_slurm_merges_to_the_single_machine_summary() {
    let slurm = common::slurm::Slurm::start();
    let dir = tempfile::tempdir().unwrap();
    let (_, whole) = campaign(dir.path(), None);
    let whole = summary(&whole);
    let out_dir = dir.path().join("campaign");
    let out = slurm
        .command("bash")
        .arg(common::fgfs::repo().join("slurm/campaign.sh"))
        .args(["--shards", "2", "--runs", "24", "--turbulence", "moderate", "--seed", "5", "--wait"])
        .arg("--out")
        .arg(&out_dir)
        .arg("--aar-hil")
        .arg(env!("CARGO_BIN_EXE_aar-hil"))
        .arg("--config")
        .arg(common::fgfs::repo().join("config/sim.toml"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "campaign: {err}\nSlurm logs in {}", slurm.dir().display());
    assert!(err.contains("shards: job") && err.contains("merge: job"), "{err}");
    assert_eq!(summary(&out), whole, "the Slurm campaign's summary differs from one machine's");
    for k in 0..2 {
        assert!(out_dir.join(format!("shard-{k}.jsonl")).exists(), "shard {k} wrote no file");
    }
    assert!(out_dir.join("summary.json").exists());
}
