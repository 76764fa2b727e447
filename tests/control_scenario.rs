//! The docking scenario end to end in fast time: on shipped defaults it
//! docks through every phase; with no measurement it neither moves the tanker
//! nor advances to docking; the true-pose switch docks too; APF
//! stationkeeping from offset starts; a discrete gust during the run.

use std::path::Path;

use aar_hil::config::Config;
use aar_hil::control::PoseSource;
use aar_hil::control::episode::Episode;
use aar_hil::control::scenario::Phase;
use aar_hil::control::turbulence::TurbulenceLevel;
use aar_hil::control::world::{ControlWorld, RunSetup};
use nalgebra::Vector3;

fn shipped() -> Config {
    Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml")).unwrap()
}

fn run(cfg: &Config, setup: &RunSetup) -> Episode {
    let mut ep = Episode::new(&cfg.control, &cfg.world, setup, 1).unwrap();
    ep.run_to_end(cfg.control.scenario.timeout_s);
    ep
}

#[test]
fn docks_on_shipped_defaults_through_every_phase() {
    let cfg = shipped();
    let ep = run(&cfg, &RunSetup { turbulence_seed: cfg.control.turbulence.seed, ..RunSetup::default() });
    let o = ep.outcome();
    let phases: Vec<Phase> = ep.world.scenario().transitions.iter().map(|t| t.to).collect();
    for t in &ep.world.scenario().transitions {
        eprintln!("{:7.2} s  {:>14} -> {:<14} {}", t.t_s, t.from.name(), t.to.name(), t.reason);
    }
    assert!(o.docked, "{o:?}");
    assert_eq!(
        &phases[..4],
        &[Phase::Stationkeeping, Phase::BoomRelease, Phase::Docking, Phase::Contact][..]
    );
    assert!(o.sim_time_s < 60.0, "took {} s", o.sim_time_s);
    assert!(o.miss_m <= cfg.control.scenario.contact_radius_m);
    assert!(o.closure_at_contact_mps.unwrap() <= cfg.control.scenario.max_closure_mps);
    // Boom released only below the release distance.
    let release = ep.world.scenario().transitions.iter().find(|t| t.to == Phase::BoomRelease).unwrap();
    assert!(release.reason.contains("< 29.50 m"), "{}", release.reason);
}

#[test]
fn without_measurement_nothing_advances_and_the_tanker_holds() {
    let mut cfg = shipped();
    cfg.control.turbulence.level = TurbulenceLevel::None;
    let mut w = ControlWorld::new(&cfg.control, &cfg.world, &RunSetup::default()).unwrap();
    let start = w.truth().receptacle_m;
    for _ in 0..3000 {
        w.step(None);
    }
    assert_eq!(w.scenario().phase(), Phase::Approach);
    assert!((w.truth().receptacle_m - start).norm() < 1e-9, "the tanker moved without a pose");
    assert!((w.boom_pose().elevation_rad - 30f64.to_radians()).abs() < 1e-3, "boom left trail");
}

#[test]
fn losing_the_measurement_stops_docking_and_aborts() {
    let mut cfg = shipped();
    cfg.control.turbulence.level = TurbulenceLevel::None;
    let mut ep = Episode::new(&cfg.control, &cfg.world, &RunSetup::default(), 1).unwrap();
    while ep.world.scenario().phase() != Phase::BoomRelease {
        ep.step();
    }
    let cut_at = ep.world.t_s();
    while !ep.world.scenario().finished {
        ep.world.step(None);
    }
    let sc = ep.world.scenario();
    assert!(sc.transitions.iter().all(|t| t.to != Phase::Docking), "docked without a pose");
    assert_eq!(sc.phase(), Phase::Abort);
    let abort = sc.transitions.last().unwrap();
    assert!(abort.reason.starts_with("no pose"), "{}", abort.reason);
    assert!(abort.t_s - cut_at >= cfg.control.scenario.lost_measurement_abort_s - 0.1);
}

#[test]
fn true_pose_switch_docks_too() {
    let mut cfg = shipped();
    cfg.control.pose_source = PoseSource::True;
    let o = run(&cfg, &RunSetup { turbulence_seed: 3, ..RunSetup::default() }).outcome();
    assert!(o.docked, "{o:?}");
    assert_eq!(o.frames, 0, "the vision model must not be used");
}

#[test]
fn apf_stationkeeping_from_offset_starts() {
    let mut cfg = shipped();
    cfg.control.turbulence.level = TurbulenceLevel::None;
    cfg.control.pose_source = PoseSource::True;
    // Keep the boom out of it: release only when impossibly close.
    cfg.control.scenario.boom_release_distance_m = 1.0;
    for offset in [Vector3::new(-5.0, 5.0, 5.0), Vector3::new(5.0, -5.0, -5.0), Vector3::new(-4.0, 0.0, -5.0)]
    {
        let mut ep = Episode::new(
            &cfg.control,
            &cfg.world,
            &RunSetup { turbulence_seed: 0, initial_offset_m: offset },
            1,
        )
        .unwrap();
        let station = cfg.control.docking_point_m();
        let mut closest_along = f64::INFINITY;
        while ep.world.t_s() < 60.0 {
            ep.step();
            closest_along = closest_along.min(-ep.world.truth().receptacle_m.x);
        }
        let err = (ep.world.truth().receptacle_m - station).norm();
        eprintln!("offset {offset:?}: error after 60 s {err:.3} m, closest along-track {closest_along:.2} m");
        assert!(err < 0.5, "offset {offset:?}: {err} m off station");
        // Overdamped: never closer than 1 m inside the standoff.
        assert!(closest_along > cfg.control.scenario.docking_behind_m - 1.0, "{closest_along}");
    }
}

#[test]
fn docks_through_a_discrete_gust() {
    let mut cfg = shipped();
    cfg.control.turbulence.level = TurbulenceLevel::None;
    cfg.control.gust.enabled = true;
    cfg.control.gust.start_s = 8.0;
    let ep = run(&cfg, &RunSetup::default());
    let o = ep.outcome();
    assert!(o.docked, "{o:?}");
}
