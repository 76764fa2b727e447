//! The service unit: hardened to an exposure of at most 3.0 by systemd's own
//! assessment, and wired for sd_notify (Type=notify, a watchdog).

mod common;

fn unit() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("systemd/aar-hil.service")
}

#[test]
fn exposure_is_at_most_3() {
    let (score, line) = common::systemd_exposure(&unit());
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
