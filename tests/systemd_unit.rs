//! The service unit: hardened to an exposure of at most 3.0 by systemd's own
//! assessment, and wired for sd_notify (Type=notify, a watchdog).

use std::process::Command;

fn unit() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("systemd/aar-hil.service")
}

#[test]
fn exposure_is_at_most_3() {
    let out = Command::new("systemd-analyze")
        .args(["security", "--offline=true"])
        .arg(unit())
        .output()
        .expect("systemd-analyze (Debian package systemd) is installed by make test");
    let text = String::from_utf8_lossy(&out.stdout);
    let line =
        text.lines().find(|l| l.contains("Overall exposure level")).unwrap_or_else(|| panic!("{text}"));
    let score: f64 = line
        .split(':')
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    eprintln!("{line}");
    assert!(score <= 3.0, "{line}");
}

#[test]
fn unit_uses_notify_watchdog_and_only_net_raw() {
    let text = std::fs::read_to_string(unit()).unwrap();
    for needle in [
        "Type=notify",
        "WatchdogSec=",
        "Restart=on-failure",
        "RestartPreventExitStatus=2",
        "DynamicUser=yes",
        "NoNewPrivileges=yes",
        "ProtectSystem=strict",
        "ProtectHome=yes",
        "PrivateTmp=yes",
        "CapabilityBoundingSet=CAP_NET_RAW",
        "RestrictAddressFamilies=",
        "ExecStart=/usr/local/bin/aar-hil run ",
    ] {
        assert!(text.contains(needle), "unit lacks {needle}");
    }
}
