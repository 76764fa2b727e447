//! The batch simulation's speed: whole docking runs of the shipped scenario
//! (`config/sim.toml` with its `[control.montecarlo.appearance]` draws,
//! light turbulence, campaign seed 3) with the vision
//! pipeline in the loop, in simulated time on one thread, as
//! `aar-hil montecarlo --vision pipeline` runs them.
//!
//! Baseline in the same run: the same runs with the reference renderer
//! (`SyntheticCamera::render`: new buffers and fresh noise every frame),
//! against the batch renderer (`render_into`: the background made once,
//! buffers kept, noise from a bank). Prints, per renderer, the median of
//! each run's simulated seconds per wall second and the medians over all
//! frames of the render and the vision time.
//!
//! Run on one core: `taskset -c 0 cargo bench --bench batch_sim`
//! (`BATCH_SIM_RUNS`, default 3, runs per renderer; `BATCH_SIM_BASELINE=0`
//! skips the baseline, for profiling the batch renderer alone).

use std::path::Path;
use std::time::Instant;

use aar_hil::batch::{PipelineEpisode, RenderPath, scene_for_run};
use aar_hil::config::Config;
use aar_hil::control::turbulence::TurbulenceLevel;
use aar_hil::montecarlo::run_setup;
use aar_hil::synthetic::camera::Scene;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// This thread's time on a CPU, s (`/proc/thread-self/schedstat`, ns): the
/// wall clock counts the time other processes had the core too.
fn cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

struct Figures {
    realtime: f64,
    realtime_cpu: f64,
    render_ms: f64,
    vision_ms: f64,
    render_mean_ms: f64,
    vision_mean_ms: f64,
    frames: usize,
    docked: usize,
}

fn measure(cfg: &Config, path: RenderPath, runs: usize) -> Figures {
    let (mut realtime, mut realtime_cpu) = (Vec::new(), Vec::new());
    let (mut render, mut vision, mut docked) = (Vec::new(), Vec::new(), 0);
    for run in 0..runs {
        let (run_seed, setup) = run_setup(cfg, run, 3);
        let (start, start_cpu) = (Instant::now(), cpu_s());
        let (scene, _) = scene_for_run(cfg, &Scene::default(), run_seed);
        let mut ep = PipelineEpisode::new(cfg, &setup, run_seed, &scene)
            .expect("episode")
            .with_render_path(path)
            .time_frames();
        let outcome = ep.run_to_end(cfg.control.scenario.timeout_s);
        realtime.push(outcome.sim_time_s / start.elapsed().as_secs_f64());
        realtime_cpu.push(outcome.sim_time_s / (cpu_s() - start_cpu));
        docked += usize::from(outcome.docked);
        for t in ep.times.take().unwrap_or_default() {
            render.push(t.render.as_secs_f64() * 1e3);
            vision.push(t.vision.as_secs_f64() * 1e3);
        }
    }
    let frames = render.len();
    Figures {
        realtime: median(realtime),
        realtime_cpu: median(realtime_cpu),
        render_mean_ms: mean(&render),
        vision_mean_ms: mean(&vision),
        render_ms: median(render),
        vision_ms: median(vision),
        frames,
        docked,
    }
}

fn main() {
    // One OpenCV thread, as the campaign's runs use.
    opencv::core::set_num_threads(1).expect("OpenCV threads");
    let runs: usize = std::env::var("BATCH_SIM_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    let mut cfg =
        Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/sim.toml")).expect("config");
    cfg.control.turbulence.level = TurbulenceLevel::Light;
    cfg.control.turbulence.sigma_mps = None;
    println!("batch simulation, config/sim.toml, light turbulence, {runs} runs per renderer, one thread");
    println!(
        "{:<22} {:>13} {:>12} {:>22} {:>22} {:>7} {:>7}",
        "renderer", "sim s/wall s", "sim s/CPU s", "render ms (mean)", "vision ms (mean)", "frames", "docked"
    );
    let baseline = std::env::var("BATCH_SIM_BASELINE").map_or(true, |v| v != "0");
    let mut rows = Vec::new();
    for (name, path) in
        [("reference (render)", RenderPath::Reference), ("batch (render_into)", RenderPath::Batch)]
    {
        if path == RenderPath::Reference && !baseline {
            continue;
        }
        let f = measure(&cfg, path, runs);
        println!(
            "{name:<22} {:>13.1} {:>12.1} {:>13.3} ({:>6.3}) {:>13.3} ({:>6.3}) {:>7} {:>4}/{runs}",
            f.realtime,
            f.realtime_cpu,
            f.render_ms,
            f.render_mean_ms,
            f.vision_ms,
            f.vision_mean_ms,
            f.frames,
            f.docked
        );
        rows.push(f);
    }
    if rows.len() < 2 {
        return;
    }
    println!(
        "\nmedians: batch renderer {:.1}x real time ({:.1}x per CPU second) against {:.1}x ({:.1}x) for the reference ({:.2}x faster); render {:.3} ms against {:.3} ms per frame",
        rows[1].realtime,
        rows[1].realtime_cpu,
        rows[0].realtime,
        rows[0].realtime_cpu,
        rows[1].realtime / rows[0].realtime,
        rows[1].render_ms,
        rows[0].render_ms
    );
}
