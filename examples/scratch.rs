use aar_hil::config::Config;
use aar_hil::control::episode::Episode;
use aar_hil::control::world::RunSetup;
fn main() {
    let path = std::env::args().nth(1).unwrap_or("config/sim.toml".into());
    let cfg = Config::load(std::path::Path::new(&path)).unwrap();
    let run: usize = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(usize::MAX);
    let level = std::env::args().nth(3).unwrap_or("light".into());
    let mut cfg = cfg;
    cfg.control.turbulence.level = aar_hil::control::turbulence::TurbulenceLevel::parse(&level).unwrap();
    let mut ep = if run == usize::MAX {
        Episode::new(&cfg, &RunSetup::default(), 1).unwrap()
    } else {
        use aar_hil::control::noise::{sub_seed, Gaussian};
        let run_seed = sub_seed(0, run as u64);
        let mut g = Gaussian::new(sub_seed(run_seed, 11));
        let spread = nalgebra::Vector3::from(cfg.control.montecarlo.initial_offset_m);
        let initial_offset_m = nalgebra::Vector3::from_fn(|k, _| (2.0 * g.uniform() - 1.0) * spread[k]);
        let setup = RunSetup { turbulence_seed: sub_seed(run_seed, 10), initial_offset_m };
        Episode::new(&cfg, &setup, run_seed).unwrap()
    };
    let mut k = 0;
    while !ep.finished() && ep.world.t_s() < 95.0 {
        ep.step();
        k += 1;
        if k % 50 == 0 {
            let w = &ep.world;
            let tr = w.truth();
            let b = w.boom_pose();
            let est = w.estimate();
            println!("t {:.1} {} rcpt {:.2?} est {:?} boom {:.2} {:.2} {:.2} tipd {:.3} rad {:.3}", w.t_s(), w.scenario().phase().name(), tr.receptacle_m, est.map(|e| (e.1, e.2)), b.elevation_rad.to_degrees(), b.azimuth_rad.to_degrees(), b.extension_m, tr.tip_distance_m, tr.radial_miss_m);
        }
    }
    for t in &ep.world.scenario().transitions { println!("{t:?}"); }
    println!("{:?}", ep.outcome());
}
