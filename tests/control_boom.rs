//! The boom loops as shipped: LQR-tuned PID gains, gain and phase margins
//! with the actuator lag and the one-sample delay, step responses on the
//! implemented boom, and the envelope check at config load.

use std::path::Path;

use aar_hil::config::{Config, ConfigError};
use aar_hil::control::margins::{boom_margins, step_response};

fn shipped() -> Config {
    Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml")).unwrap()
}

#[test]
fn margins_meet_mil_f_9490d() {
    let cfg = shipped();
    let (design, margins) = boom_margins(&cfg.control.boom, cfg.control.dt_s).unwrap();
    for (i, m) in margins.iter().enumerate() {
        let g = design.gains[i];
        eprintln!(
            "channel {i}: Ki {:.4} Kp {:.4} Kd {:.4}; GM {:.2} dB at {:.2} rad/s, PM {:.2} deg at {:.2} rad/s, |z|max {:.4}",
            g.ki,
            g.kp,
            g.kd,
            m.gain_margin_db,
            m.phase_crossover_rps,
            m.phase_margin_deg,
            m.gain_crossover_rps,
            m.closed_loop_radius
        );
        assert!(m.gain_margin_db >= 6.0, "channel {i}: GM {} dB", m.gain_margin_db);
        assert!(m.phase_margin_deg >= 45.0, "channel {i}: PM {} deg", m.phase_margin_deg);
        assert!(m.closed_loop_radius < 1.0, "channel {i}: unstable");
        // Bandwidth separation from the turbulence break (0.45 rad/s).
        assert!(m.gain_crossover_rps >= 2.0, "channel {i}: crossover {} rad/s", m.gain_crossover_rps);
    }
}

#[test]
fn margin_analysis_sees_a_destabilising_gain() {
    // The same loop with 10x the gains must lose its margins: the analysis can fail.
    let cfg = shipped();
    let (design, _) = boom_margins(&cfg.control.boom, cfg.control.dt_s).unwrap();
    let mut g = design.gains[0];
    g.ki *= 10.0;
    g.kp *= 10.0;
    g.kd *= 10.0;
    let m = aar_hil::control::margins::channel_margins(
        design.channels[0],
        g,
        cfg.control.boom.actuator_lag_s,
        cfg.control.dt_s,
    )
    .unwrap();
    assert!(m.phase_margin_deg < 45.0 || m.closed_loop_radius >= 1.0, "{m:?}");
}

#[test]
fn step_responses_settle_without_saturation() {
    let cfg = shipped();
    let c = &cfg.control;
    let trim = c.boom.geometry().pose_to_reach(&c.docking_point_m());
    let limit = c.boom.ruddervator_limit_deg.to_radians();
    for (channel, step) in [(0, 1f64.to_radians()), (1, 1f64.to_radians()), (2, 0.3)] {
        let s = step_response(&c.boom, trim, cfg.world.airspeed_mps, c.dt_s, channel, step, 10.0).unwrap();
        eprintln!("channel {channel}: {s:?}");
        // docs/control-constants.md: overshoot <= 10 %, 2 % settling
        // <= 3 s for the angles and <= 2 s for the telescope.
        assert!(s.overshoot_pct <= 10.0, "channel {channel}: overshoot {} %", s.overshoot_pct);
        let settle_max = if channel < 2 { 3.0 } else { 2.0 };
        assert!(s.settling_s <= settle_max, "channel {channel}: settling {} s", s.settling_s);
        assert!(
            s.steady_state_error_pct <= 1.0,
            "channel {channel}: steady-state error {} %",
            s.steady_state_error_pct
        );
        if channel < 2 {
            assert!(s.peak_input < limit, "channel {channel}: ruddervator saturated");
        } else {
            assert!(s.peak_input < c.boom.telescope_accel_limit_mps2, "telescope saturated");
        }
    }
}

fn sim_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml")).unwrap()
}

fn invalid_keys(text: &str) -> Vec<String> {
    match Config::from_toml_str(text, Path::new("bad.toml")) {
        Err(ConfigError::Invalid { issues, .. }) => issues.into_iter().map(|i| i.key).collect(),
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn bad_parameters_are_refused_with_the_key_named() {
    let t = sim_text().replace("# sigma_mps = 1.5", "sigma_mps = -1.0");
    assert!(invalid_keys(&t).contains(&"control.turbulence.sigma_mps".to_string()));
    let t = sim_text().replace("dt_s = 0.01", "dt_s = 0.0");
    assert!(invalid_keys(&t).contains(&"control.dt_s".to_string()));
    let t = sim_text().replace("elevation_max_deg = 40.0", "elevation_max_deg = 25.0");
    let keys = invalid_keys(&t);
    assert!(keys.contains(&"control.boom.envelope".to_string()), "{keys:?}");
    let t = sim_text().replace("extension_min_m = 1.8", "extension_min_m = 4.0");
    assert!(invalid_keys(&t).contains(&"control.boom.envelope".to_string()));
}
