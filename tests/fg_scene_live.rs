//! The rig's FlightGear scene against a real FlightGear 2020.3 under Xvfb:
//! the formation goes out as MP packets (the library's own packet builder and
//! encoder, from the control world's start snapshot of `config/fg-loop.toml`),
//! FlightGear's own aircraft is driven to the tanker camera's pose, its
//! window is captured with the X11 frame source, and the real vision
//! pipeline measures the receiver in those frames, at the scenario's start
//! and at the docking point. There the boom is put on the receptacle and
//! swung aside, and the pixels FlightGear changes are compared with the
//! boom's silhouettes the daemon tells the vision of; then it is put
//! beside each LED in turn, cutting it, and the cut frames are measured
//! with the vision told where the boom is and not. Then the receiver is
//! stepped sideways a few times and the time from the packet that moved it
//! to the first captured frame that shows it moved is measured.
//!
//! Figures are printed (`--no-capture` shows them). With
//! `AAR_HIL_DOCS_DIR=docs` the overlay of one measured frame is written
//! there as `fg-scene-overlay.png`; with `AAR_HIL_FG_FRAMES_DIR=DIR` the
//! first captured frame (PPM), the two frames of the boom
//! (`fg-boom-on.ppm`, `fg-boom-aside.ppm`) and the vision's debug images go
//! to DIR, and
//! the approach tests write every captured frame (`fg-corpus-NNN.ppm`) with
//! its true pose in FlightGear's camera (`truths.txt`: one line per frame,
//! translation in metres then the rotation's quaternion w, i, j, k), so a
//! run's pictures can be scored again offline.

mod common;

use std::net::UdpSocket;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use aar_hil::calibration::CameraModel;
use aar_hil::camera::Frame;
use aar_hil::camera::x11::{WindowSelect, X11Capture};
use aar_hil::config::Config;
use aar_hil::control::boom::BoomPose;
use aar_hil::control::episode::Episode;
use aar_hil::control::measurement::CameraMount;
use aar_hil::control::world::RunSetup;
use aar_hil::flightgear::camera_pose::{displayed_camera_pose, true_cam_from_rcv};
use aar_hil::flightgear::mp;
use aar_hil::flightgear::scene::ReceiverScene;
use aar_hil::flightgear::sender::MpClock;
use aar_hil::flightgear::tanker_scene::{MODEL_TELESCOPE_RADIUS_M, TankerScene, boom_occluders};
use aar_hil::flightgear::view::ViewDriver;
use aar_hil::flightgear::{FlightGearConfig, aircraft};
use aar_hil::geometry::{Attitude, Geodetic};
use aar_hil::report::scorecard::Score;
use aar_hil::vision::camera_chain::CameraChain;
use aar_hil::vision::occluder::{Occluder, Silhouette};
use aar_hil::vision::{self, Pipeline, TrackStatus, VisionConfig};
use aar_hil::world::WorldState;
use common::fgfs::{Fgfs, repo};
use nalgebra::{Isometry3, Point2, Point3, Vector3};

const CONFIG: &str = "config/fg-loop.toml";
/// The nominal camera of the vision (paper: 41° horizontal field of view).
const WIDTH: u32 = 700;
const HEIGHT: u32 = 540;
const HFOV_DEG: f64 = 41.0;

fn load_config() -> Config {
    Config::load(&repo().join(CONFIG)).unwrap()
}

/// The committed aircraft directories (receiver and tanker) are what
/// `aar-hil fg-scene` makes of the FlightGear-loop config: regenerate into a
/// temporary directory and compare.
#[test]
fn committed_receiver_aircraft_matches_the_config() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::aar_hil()
        .current_dir(repo())
        .args(["fg-scene", "--config", CONFIG, "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let cfg = load_config();
    let layout = cfg.vision.layout(None).unwrap();
    let mut files = ReceiverScene::new(&layout, cfg.control.scenario.receptacle_in_receiver_m).files();
    assert_eq!(cfg.flightgear.tanker.model, TankerScene::model_path());
    files.extend(TankerScene::for_boom(&cfg.control.boom).unwrap().files());
    assert_eq!(files.len(), 3);
    for (rel, _) in files {
        let fresh = std::fs::read_to_string(dir.path().join(&rel)).unwrap();
        let committed = std::fs::read_to_string(repo().join("flightgear/Aircraft").join(&rel))
            .unwrap_or_else(|e| panic!("flightgear/Aircraft/{}: {e}", rel.display()));
        assert!(
            fresh == committed,
            "flightgear/Aircraft/{} is stale: run `aar-hil fg-scene --config {CONFIG}`",
            rel.display()
        );
    }
}

/// Sends both MP entries of the shared world at the configured rate, and
/// notes when each new world (a generation) first went out.
struct MpFeed {
    shared: Arc<Mutex<(WorldState, u64)>>,
    first_sent: Arc<Mutex<Vec<(u64, Instant)>>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl MpFeed {
    fn start(cfg: &FlightGearConfig, world: WorldState, anchor: Geodetic, to: u16) -> MpFeed {
        let shared = Arc::new(Mutex::new((world, 0u64)));
        let first_sent = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (cfg, s, f, st) = (cfg.clone(), shared.clone(), first_sent.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
            let clock = MpClock::start();
            let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
            let mut last_gen = u64::MAX;
            let mut buf = Vec::new();
            // Bounded: the test stops it, and it ends by itself after 5 minutes.
            let end = Instant::now() + Duration::from_secs(300);
            while !st.load(Ordering::Relaxed) && Instant::now() < end {
                let (w, generation) = *s.lock().unwrap();
                for p in aircraft::packets(&cfg, &w, &anchor, clock.now_s()) {
                    mp::encode_position(&p, cfg.protocol, &mut buf).unwrap();
                    let _ = sock.send_to(&buf, ("127.0.0.1", to));
                }
                if generation != last_gen {
                    f.lock().unwrap().push((generation, Instant::now()));
                    last_gen = generation;
                }
                std::thread::sleep(period);
            }
        });
        MpFeed { shared, first_sent, stop, thread: Some(thread) }
    }

    /// Replaces the world; returns its generation.
    fn set(&self, world: WorldState) -> u64 {
        let mut g = self.shared.lock().unwrap();
        g.0 = world;
        g.1 += 1;
        g.1
    }

    /// Waits (bounded) until generation `g` went out; when it did.
    fn sent_at(&self, g: u64) -> Instant {
        for _ in 0..200 {
            if let Some((_, t)) = self.first_sent.lock().unwrap().iter().find(|(h, _)| *h == g) {
                return *t;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!("generation {g} never sent");
    }
}

impl Drop for MpFeed {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Mean pixel of the saturated red (LED) pixels within the box of half-size
/// `half_px` around `around` (the whole frame for `None`), and how many there
/// are. The box keeps the boom's red stripes out, and makes this cheap
/// enough to run on every grab.
fn red_centroid(frame: &Frame, around: Option<(Point2<f64>, f64)>) -> (Point2<f64>, usize) {
    let (w, h) = (frame.width as usize, frame.height as usize);
    let (x0, x1, y0, y1) = match around {
        None => (0, w, 0, h),
        Some((c, r)) => {
            let clamp = |v: f64, hi: usize| (v.max(0.0) as usize).min(hi);
            (clamp(c.x - r, w), clamp(c.x + r, w), clamp(c.y - r, h), clamp(c.y + r, h))
        }
    };
    let (mut sx, mut sy, mut n) = (0usize, 0usize, 0usize);
    for y in y0..y1 {
        let row = &frame.data[(y * w + x0) * 3..(y * w + x1) * 3];
        for (dx, px) in row.chunks_exact(3).enumerate() {
            if px[2] > 150 && px[1] < 80 && px[0] < 80 {
                sx += x0 + dx;
                sy += y;
                n += 1;
            }
        }
    }
    let n_f = n.max(1) as f64;
    (Point2::new(sx as f64 / n_f, sy as f64 / n_f), n)
}

/// Mean image position of the LEDs for a world, by the nominal camera model.
fn predicted_centroid(
    world: &WorldState,
    mount: &CameraMount,
    receptacle: &Vector3<f64>,
    leds: &[Point3<f64>],
    model: &CameraModel,
) -> Point2<f64> {
    let pose = true_cam_from_rcv(world, mount, receptacle);
    let pts: Vec<Point2<f64>> = leds.iter().filter_map(|p| model.project(&(pose * p))).collect();
    let n = pts.len() as f64;
    Point2::new(pts.iter().map(|p| p.x).sum::<f64>() / n, pts.iter().map(|p| p.y).sum::<f64>() / n)
}

/// Writes a BGR frame as a binary PPM (for looking at what FlightGear drew).
fn save_ppm(frame: &Frame, path: &Path) {
    let mut bytes = format!("P6\n{} {}\n255\n", frame.width, frame.height).into_bytes();
    bytes.extend(frame.data.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]));
    std::fs::write(path, bytes).unwrap();
}

/// Captured frames, each with the true pose FlightGear was sent for it.
type Approach = Vec<(Frame, Isometry3<f64>)>;

/// Positions of the receiver in a captured approach from 31 m to 9 m.
const FRAMES: usize = 120;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// FlightGear with the repository's aircraft, its window the nominal
/// camera's size, 30 frames/s.
fn start_flightgear() -> Fgfs {
    Fgfs::start_with_aircraft(WIDTH, HEIGHT)
}

/// The formation at the scenario's start, held still, and what places the
/// camera and the receptacle in it.
struct Formation {
    world: WorldState,
    anchor: Geodetic,
    mount: CameraMount,
    receptacle: Vector3<f64>,
}

impl Formation {
    fn at_start(cfg: &Config) -> Formation {
        let setup = RunSetup { turbulence_seed: 1, initial_offset_m: Vector3::zeros() };
        let world = Episode::new(&cfg.control, &cfg.world, &setup, 1).unwrap().world.snapshot(true);
        Formation {
            world,
            anchor: world.tanker.position,
            mount: CameraMount::new(&cfg.control.camera),
            receptacle: Vector3::from(cfg.control.scenario.receptacle_in_receiver_m),
        }
    }
}

/// FlightGear's view at the tanker camera, and its window captured.
struct TankerCamera {
    view: ViewDriver,
    capture: X11Capture,
    eye: Geodetic,
    attitude: Attitude,
}

impl TankerCamera {
    /// Puts FlightGear's view at the camera of `formation` and captures the
    /// window once at least `min_px` LED pixels show (MP models load in the
    /// background: the view is put back meanwhile, bounded), then lets the
    /// picture settle for half a second.
    fn attach(fg: &Fgfs, cfg: &Config, formation: &Formation, min_px: usize) -> TankerCamera {
        let Formation { world, anchor, mount, .. } = formation;
        let mut view = ViewDriver::connect(&format!("127.0.0.1:{}", fg.telnet), HFOV_DEG).unwrap();
        let (eye, attitude) = displayed_camera_pose(&cfg.flightgear, world, anchor, mount);
        view.set_pose(&eye, &attitude).unwrap();
        let mut capture = X11Capture::open(Some(&fg.display), &WindowSelect::Root, None, 200.0).unwrap();
        let t0 = Instant::now();
        while red_centroid(&capture.grab().unwrap(), None).1 < min_px {
            assert!(t0.elapsed() < Duration::from_secs(45), "no LEDs drawn after 45 s; log {:?}", fg.log);
            view.set_pose(&eye, &attitude).unwrap();
            std::thread::sleep(Duration::from_millis(200));
        }
        eprintln!("LEDs drawn {:.1} s after the first packet", t0.elapsed().as_secs_f64());
        std::thread::sleep(Duration::from_millis(500));
        TankerCamera { view, capture, eye, attitude }
    }
}

#[test]
fn flightgear_draws_what_the_vision_measures() {
    let cfg = load_config();
    let fg = start_flightgear();

    let formation = Formation::at_start(&cfg);
    let feed = MpFeed::start(&cfg.flightgear, formation.world, formation.anchor, fg.mp_in);
    let TankerCamera { mut capture, .. } = TankerCamera::attach(&fg, &cfg, &formation, 50);
    let Formation { world, mount, receptacle, .. } = formation;
    let frames_dir = std::env::var("AAR_HIL_FG_FRAMES_DIR").ok();
    if let Some(dir) = &frames_dir {
        save_ppm(&capture.grab().unwrap(), &Path::new(dir).join("fg-scene-first.ppm"));
    }

    // The vision on captured frames, from the config's rough initial pose.
    let model = CameraModel::from_hfov(WIDTH, HEIGHT, HFOV_DEG);
    let truth = true_cam_from_rcv(&world, &mount, &receptacle);
    let true_range_m = truth.translation.vector.norm();
    let (t, r) = (truth.translation.vector, truth.rotation.scaled_axis());
    eprintln!(
        "true cam_from_rcv at the start: t = [{:.3}, {:.3}, {:.3}] m, rodrigues [{:.4}, {:.4}, {:.4}]",
        t.x, t.y, t.z, r.x, r.y, r.z
    );
    let layout = cfg.vision.layout(None).unwrap();
    let mut pipeline = Pipeline::new(&cfg.vision, &model, layout.clone(), None).unwrap();
    pipeline.set_keep_debug(true);
    let frames: usize = 12;
    let (mut tracked, mut all_seven) = (0, 0);
    let mut range_err = Vec::new();
    let mut rot_err_deg = Vec::new();
    let truth_px: Vec<String> = layout
        .leds_m
        .iter()
        .filter_map(|p| model.project(&(truth * p)))
        .map(|p| format!("({:.0}, {:.0})", p.x, p.y))
        .collect();
    eprintln!("LEDs where the true pose puts them: {}", truth_px.join(" "));
    let t_vision = Instant::now();
    let mut overlay_written = false;
    let debug_dir = tempfile::tempdir().unwrap();
    for _ in 0..frames {
        let frame = capture.grab().unwrap();
        let m = pipeline.process(&frame).unwrap();
        eprintln!(
            "frame {}: {} blobs, {:?}, {} LEDs, rms {:.2} px, range {:?}",
            frame.seq,
            m.blobs,
            m.status,
            m.markers,
            m.rms_px,
            m.cam_from_rcv.map(|p| p.translation.vector.norm())
        );
        if m.status == TrackStatus::Tracking {
            tracked += 1;
            all_seven += usize::from(m.markers == 7);
            let pose = m.cam_from_rcv.unwrap();
            let range_m = pose.translation.vector.norm();
            rot_err_deg.push(pose.rotation.angle_to(&truth.rotation).to_degrees());
            range_err.push((range_m - true_range_m) / true_range_m);
            if !overlay_written && (m.markers == 7 || frames_dir.is_some()) {
                let dd = frames_dir.as_deref().map_or(debug_dir.path(), Path::new);
                vision::debug::write_debug(dd, &frame, pipeline.debug_view()).unwrap();
                let overlay = dd.join(format!("{:06}_overlay.png", frame.seq));
                if let Ok(docs) = std::env::var("AAR_HIL_DOCS_DIR") {
                    let dst = Path::new(&docs).join("fg-scene-overlay.png");
                    std::fs::copy(&overlay, &dst).unwrap();
                    eprintln!("overlay written to {}", dst.display());
                }
                overlay_written = true;
            }
        }
    }
    let vision_hz = frames as f64 / t_vision.elapsed().as_secs_f64();
    let fg_fps = fg.telnet().get_f64("/sim/frame-rate");
    let mean_err = range_err.iter().sum::<f64>() / range_err.len().max(1) as f64;
    eprintln!("attitude error against the true pose, deg: {rot_err_deg:.2?}");
    eprintln!(
        "true range {true_range_m:.3} m; tracked {tracked}/{frames}, all 7 LEDs in {all_seven}; \
         mean range error {:+.2} % (max |{:.2}| %); capture+vision {vision_hz:.1} Hz; FlightGear {fg_fps} fps",
        mean_err * 100.0,
        range_err.iter().fold(0.0f64, |a, e| a.max(e.abs())) * 100.0
    );
    assert!(tracked >= frames - 2, "tracked only {tracked} of {frames} frames");
    assert!(all_seven >= frames / 2, "all 7 LEDs matched in only {all_seven} frames");
    assert!(range_err.iter().all(|e| e.abs() < 0.05), "range errors {range_err:?}");
    assert!(rot_err_deg.iter().all(|e| *e < 2.0), "attitude errors {rot_err_deg:?} deg");

    // The docking point (the end of the approach) is in view too, past the
    // boom: a fresh pipeline from that pose with its range 10 % long.
    let sc = &cfg.control.scenario;
    let forward_m = sc.receiver_behind_m - sc.docking_behind_m;
    let up_m = sc.receiver_below_m - sc.docking_below_m;
    let mut docked = world;
    let ned = world.tanker.attitude.ned_from_body() * Vector3::new(forward_m, 0.0, -up_m);
    docked.receiver.position = world.receiver.position.offset_ned(&ned);
    let dock_truth = true_cam_from_rcv(&docked, &mount, &receptacle);
    let dock_range_m = dock_truth.translation.vector.norm();
    let mut dock_prior = dock_truth;
    dock_prior.translation.vector *= 1.1;
    let g = feed.set(docked);
    feed.sent_at(g);
    std::thread::sleep(Duration::from_millis(800));
    let mut dock_pipeline = Pipeline::new(&cfg.vision, &model, layout.clone(), Some(dock_prior)).unwrap();
    let mut dock_err = Vec::new();
    let mut dock_leds = Vec::new();
    // Six frames once the first lock is confirmed.
    for _ in 0..cfg.vision.lock_confirm_frames + 5 {
        let m = dock_pipeline.process(&capture.grab().unwrap()).unwrap();
        if let (TrackStatus::Tracking, Some(p)) = (m.status, m.cam_from_rcv) {
            dock_err.push((p.translation.vector.norm() - dock_range_m) / dock_range_m * 100.0);
            dock_leds.push(m.markers);
        }
    }
    eprintln!(
        "docking point: true range {dock_range_m:.3} m; range errors {dock_err:.2?} %, LEDs {dock_leds:?}"
    );
    assert!(dock_err.len() >= 5 && dock_err.iter().all(|e| e.abs() < 5.0), "{dock_err:?}");
    assert!(dock_leds.iter().all(|n| *n >= 6), "LEDs matched at the docking point: {dock_leds:?}");

    // The boom FlightGear draws is where the daemon tells the vision it is
    // (`tanker_scene::boom_occluders`): the nozzle put on the receptacle,
    // then the boom swung 6° to the side; the pixels that change between
    // the two frames near the nozzle are those the two silhouettes cover.
    let geometry = cfg.control.boom.geometry();
    let receptacle_tanker = mount.tanker_from_cam * Point3::from(dock_truth.translation.vector);
    let on = geometry.pose_to_reach(&receptacle_tanker.coords);
    let aside = BoomPose { azimuth_rad: on.azimuth_rad + 6f64.to_radians(), ..on };
    let mut drawn_at = |pose: &BoomPose| {
        let mut w = docked;
        w.boom.elevation_rad = pose.elevation_rad;
        w.boom.azimuth_rad = pose.azimuth_rad;
        w.boom.extension_m = pose.extension_m;
        let g = feed.set(w);
        feed.sent_at(g);
        std::thread::sleep(Duration::from_millis(800));
        capture.grab().unwrap()
    };
    let (frame_on, frame_aside) = (drawn_at(&on), drawn_at(&aside));
    if let Some(dir) = &frames_dir {
        save_ppm(&frame_on, &Path::new(dir).join("fg-boom-on.ppm"));
        save_ppm(&frame_aside, &Path::new(dir).join("fg-boom-aside.ppm"));
    }
    let chain = CameraChain::direct(&model);
    let told: Vec<Silhouette> = [&on, &aside]
        .into_iter()
        .flat_map(|p| boom_occluders(p, &geometry, &mount))
        .filter_map(|o| o.silhouette(&chain))
        .collect();
    // The telescope as drawn: its radius without the margin for latency,
    // its ends drawn in by a radius so that the silhouette's round caps
    // stay on the flat-ended tube.
    let [_, telescope] = boom_occluders(&on, &geometry, &mount);
    let r = MODEL_TELESCOPE_RADIUS_M;
    let along = (telescope.b_cam - telescope.a_cam).normalize() * r;
    let drawn = Occluder { a_cam: telescope.a_cam + along, b_cam: telescope.b_cam - along, radius_m: r }
        .silhouette(&chain)
        .unwrap();
    let fit = boom_fit(&frame_on, &frame_aside, &drawn, &told);
    eprintln!(
        "the boom FlightGear draws against the one the vision is told: {:.1} % of the drawn telescope's \
         pixels changed when it swung aside, {:.1} % of the {} changed pixels near it outside the told \
         silhouettes",
        100.0 * fit.inside_changed,
        100.0 * fit.changed_outside,
        fit.changed
    );
    // Measured 69 %: the telescope's grey bands over the grey fuselage
    // change by less than the threshold; the silhouette moved by up to 8 px
    // either way gave at most 72 %, 2 px down its axis.
    assert!(fit.inside_changed > 0.6 && fit.changed > 200, "{fit:?}");
    assert!(fit.changed_outside < 0.05, "{fit:?}");

    // The boom FlightGear draws cutting an LED: the nozzle put beside each
    // LED in turn, its edge across the LED's centre, either side. A
    // pipeline tracking from the frame with the boom aside measures the
    // cut frame, told where the boom is and not.
    let clear = drawn_at(&aside);
    let led_cut = |told: bool, cut: &Frame, pose: &BoomPose| {
        let mut p = Pipeline::new(&cfg.vision, &model, layout.clone(), Some(dock_prior)).unwrap();
        let mut m = p.process(&clear).unwrap();
        for _ in 0..cfg.vision.lock_confirm_frames + 2 {
            m = p.process(&clear).unwrap();
        }
        assert_eq!(m.status, TrackStatus::Tracking, "no track from the clear frame");
        if told {
            p.set_occluders(&boom_occluders(pose, &geometry, &mount));
        }
        let m = p.process(cut).unwrap();
        let e = m.cam_from_rcv.map(|q| (q.translation.vector - dock_truth.translation.vector).norm());
        (e, m.markers, m.occluded)
    };
    let pivot_cam = mount.to_cam(&geometry.pivot_m);
    let mut rows = Vec::new();
    for (k, led) in layout.leds_m.iter().enumerate() {
        let led_cam = (dock_truth * led).coords;
        let across = (led_cam - pivot_cam).cross(&led_cam).normalize();
        for side in [-1.0, 1.0] {
            let aim_cam = led_cam + across * (side * MODEL_TELESCOPE_RADIUS_M);
            let aim = mount.tanker_from_cam * Point3::from(aim_cam);
            let pose = geometry.pose_to_reach(&aim.coords);
            let cut = drawn_at(&pose);
            let (not_told, n0, _) = led_cut(false, &cut, &pose);
            let (told, n1, occluded) = led_cut(true, &cut, &pose);
            eprintln!(
                "LED {k} cut from side {side:+}: position error not told {:?} mm ({n0} LEDs), told {:?} mm \
                 ({n1} LEDs, {occluded} blobs on the boom)",
                not_told.map(|e| (e * 1e3).round()),
                told.map(|e| (e * 1e3).round())
            );
            rows.push((not_told, told));
        }
    }
    let errors = |told: bool| -> Vec<f64> {
        rows.iter()
            .map(|r| if told { r.1 } else { r.0 })
            .map(|e| e.expect("a pose in every cut frame"))
            .collect()
    };
    let rms = |e: &[f64]| (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt();
    let worst = |e: &[f64]| e.iter().copied().fold(0.0, f64::max);
    let (not_told, told) = (errors(false), errors(true));
    eprintln!(
        "the boom cutting each LED: position error RMS not told {:.1} mm (worst {:.1}), told {:.1} mm (worst {:.1})",
        1e3 * rms(&not_told),
        1e3 * worst(&not_told),
        1e3 * rms(&told),
        1e3 * worst(&told)
    );
    // Measured 23.6 mm (worst 48.2) not told, 10.1 mm (worst 25.8) told.
    assert!(rms(&told) < 0.7 * rms(&not_told), "told {told:?} against {not_told:?}");
    assert!(worst(&told) < worst(&not_told), "told {told:?} against {not_told:?}");
    let g = feed.set(world);
    feed.sent_at(g);

    // Packet-to-frame latency: step the receiver 1 m sideways and back.
    let step = |d_m: f64| {
        let mut w = world;
        let ned = w.tanker.attitude.ned_from_body() * Vector3::new(0.0, d_m, 0.0);
        w.receiver.position = world.receiver.position.offset_ned(&ned);
        w
    };
    let leds = &layout.leds_m;
    let mut latencies_ms = Vec::new();
    let mut grabs = 0u32;
    let mut polling = Duration::ZERO;
    let mut grab_time = Duration::ZERO;
    for trial in 0..4 {
        let (from, to) = if trial % 2 == 0 { (step(0.0), step(1.0)) } else { (step(1.0), step(0.0)) };
        let c_from = predicted_centroid(&from, &mount, &receptacle, leds, &model);
        let c_to = predicted_centroid(&to, &mount, &receptacle, leds, &model);
        std::thread::sleep(Duration::from_millis(600)); // settle at `from`
        let g = feed.set(to);
        let sent = feed.sent_at(g);
        let half = (c_to - c_from).norm() / 2.0;
        let window = Some((nalgebra::center(&c_from, &c_to), 4.0 * half + 40.0));
        // FlightGear's software renderer can stall for seconds on a busy
        // machine (seen in CI: no new picture for over 3 s). A trial waits up
        // to 15 s and says when it took longer than 3 s; the median below
        // still bounds the latency.
        let poll_start = Instant::now();
        let deadline = poll_start + Duration::from_secs(15);
        let mut told = false;
        let seen = loop {
            let t_grab = Instant::now();
            let frame = capture.grab().unwrap();
            grab_time += t_grab.elapsed();
            grabs += 1;
            let (c, n) = red_centroid(&frame, window);
            if n > 0 && (c - c_from).norm() > half && (c - c_to).norm() < half {
                break frame.received_at;
            }
            if !told && poll_start.elapsed() > Duration::from_secs(3) {
                eprintln!(
                    "trial {trial}: the move has not shown after 3 s (FlightGear stalled?); waiting up to 15 s"
                );
                told = true;
            }
            assert!(Instant::now() < deadline, "trial {trial}: the move never showed in 15 s (centroid {c})");
        };
        polling += poll_start.elapsed();
        latencies_ms.push(seen.saturating_duration_since(sent).as_secs_f64() * 1e3);
    }
    let grab_hz = f64::from(grabs) / polling.as_secs_f64();
    let mut sorted = latencies_ms.clone();
    eprintln!(
        "packet-to-frame latency (half of a 1 m step shown): median {:.0} ms, all {latencies_ms:.0?} ms; \
         window grabs while polling {grab_hz:.0} Hz ({:.1} ms per grab)",
        median(&mut sorted),
        grab_time.as_secs_f64() * 1e3 / f64::from(grabs)
    );
    assert!(median(&mut sorted) < 1000.0);
}

/// How the boom FlightGear drew matches the silhouettes the vision is told.
#[derive(Debug)]
struct BoomFit {
    /// Of the pixels well inside the drawn telescope's silhouette (1 px
    /// in), the share that changed when the boom swung aside.
    inside_changed: f64,
    /// Pixels that changed, in the box round the drawn telescope grown by
    /// 40 px.
    changed: usize,
    /// Of those, the share more than 2 px outside every told silhouette.
    changed_outside: f64,
}

fn boom_fit(on: &Frame, aside: &Frame, drawn: &Silhouette, told: &[Silhouette]) -> BoomFit {
    let (w, h) = (on.width as usize, on.height as usize);
    let points = drawn.runs.iter().flatten();
    let (mut x0, mut y0, mut x1, mut y1) =
        (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for (p, r) in points {
        (x0, y0, x1, y1) = (x0.min(p.x - r), y0.min(p.y - r), x1.max(p.x + r), y1.max(p.y + r));
    }
    let clamp = |v: f64, n: usize| (v.max(0.0) as usize).min(n - 1);
    let (mut inside, mut inside_changed, mut changed, mut outside) = (0usize, 0usize, 0usize, 0usize);
    for y in clamp(y0 - 40.0, h)..=clamp(y1 + 40.0, h) {
        for x in clamp(x0 - 40.0, w)..=clamp(x1 + 40.0, w) {
            let i = 3 * (y * w + x);
            let diff: u32 = (0..3).map(|c| u32::from(on.data[i + c].abs_diff(aside.data[i + c]))).sum();
            let moved = diff > 40;
            let p = Point2::new(x as f64, y as f64);
            if drawn.clearance_px(p) < -1.0 {
                inside += 1;
                inside_changed += usize::from(moved);
            }
            if moved {
                changed += 1;
                outside += usize::from(told.iter().all(|s| s.clearance_px(p) > 2.0));
            }
        }
    }
    BoomFit {
        inside_changed: inside_changed as f64 / inside.max(1) as f64,
        changed,
        changed_outside: outside as f64 / changed.max(1) as f64,
    }
}

/// Flies the receiver from 31 m to 9 m in 120 positions along the line
/// through the scenario's start and the docking point, one captured window
/// frame per position, each with the true pose in FlightGear's camera.
fn fly_approach(fg: &Fgfs, cfg: &Config) -> Approach {
    let formation = Formation::at_start(cfg);
    let Formation { world: start, anchor, mount, receptacle } = formation;

    // The approach's line: from the docking point through the start, in the
    // tanker's body axes; `along` 0 is the docking point, 1 the start, and
    // the line goes on past both (9 m is nearer than the docking point).
    let sc = &cfg.control.scenario;
    let to_dock_body = Vector3::new(
        sc.receiver_behind_m - sc.docking_behind_m,
        0.0,
        -(sc.receiver_below_m - sc.docking_below_m),
    );
    let ned_from_body = start.tanker.attitude.ned_from_body();
    let at = |along: f64| {
        let mut w = start;
        let ned = ned_from_body * (to_dock_body * (1.0 - along));
        w.receiver.position = start.receiver.position.offset_ned(&ned);
        w
    };
    let range_at = |along: f64| true_cam_from_rcv(&at(along), &mount, &receptacle).translation.vector.norm();
    // The `along` of a range, by bisection (the range grows along the line).
    let along_of = |range_m: f64| {
        let (mut lo, mut hi) = (-2.0, 4.0);
        assert!(range_at(lo) < range_m && range_at(hi) > range_m, "the line does not span {range_m} m");
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if range_at(mid) < range_m { lo = mid } else { hi = mid }
        }
        0.5 * (lo + hi)
    };

    let feed = MpFeed::start(&cfg.flightgear, at(along_of(31.0)), anchor, fg.mp_in);
    // At 31 m the seven LEDs are a few pixels each.
    let TankerCamera { mut view, mut capture, eye, attitude } = TankerCamera::attach(fg, cfg, &formation, 10);

    // One frame per position: set, wait until FlightGear's property tree
    // shows the receiver where it was sent (FlightGear draws a multiplayer
    // entry `lag` behind its newest packet and adapts that lag as it goes,
    // so a fixed wait can pair a picture with a position or two before: a
    // run with every row 0.38 m off in range looked like that), give it two frames to
    // draw that, then grab. A frame no different from the last one means
    // FlightGear has not drawn the move yet (it can stall: with
    // multisampling on the software renderer it drew one picture for 20
    // positions in a row): wait for a new one rather than pair a stale
    // picture with new truth.
    let mut shown = ShownReceiver::find(fg, &feed_receiver_packet(cfg, &at(along_of(31.0)), &anchor));
    let fps = fg.telnet().get_f64("/sim/frame-rate");
    let two_frames = Duration::from_secs_f64((2.0 / fps.max(5.0)).max(0.07));
    let mut captured: Approach = Vec::with_capacity(FRAMES);
    let (mut waits_s, mut worst_off_m) = (Vec::with_capacity(FRAMES), 0.0f64);
    let t_fly = Instant::now();
    for i in 0..FRAMES {
        let range_m = 31.0 - 22.0 * i as f64 / (FRAMES - 1) as f64;
        let w = at(along_of(range_m));
        let g = feed.set(w);
        let sent_at = feed.sent_at(g);
        let sent = feed_receiver_packet(cfg, &w, &anchor);
        let off_m = shown.wait_until_at(&sent, i);
        waits_s.push(sent_at.elapsed().as_secs_f64());
        worst_off_m = worst_off_m.max(off_m);
        std::thread::sleep(two_frames);
        view.set_pose(&eye, &attitude).unwrap();
        let mut frame = capture.grab().unwrap();
        // A stall of a few seconds happens when the machine is busy (CI ran
        // other tests beside this one and FlightGear drew nothing new for
        // 3 s): say so with FlightGear's own frame rate, and wait up to 15 s.
        let t_wait = Instant::now();
        let mut said = false;
        while captured.last().is_some_and(|(last, _)| last.data == frame.data) {
            let waited = t_wait.elapsed();
            if waited > Duration::from_secs(2) && !said {
                let fps = fg.telnet().get("/sim/frame-rate");
                eprintln!("position {i}: no new picture for 2 s; FlightGear's frame rate {fps}");
                said = true;
            }
            assert!(waited < Duration::from_secs(15), "position {i}: FlightGear drew nothing new in 15 s");
            std::thread::sleep(Duration::from_millis(100));
            frame = capture.grab().unwrap();
        }
        captured.push((frame, true_cam_from_rcv(&w, &mount, &receptacle)));
    }
    waits_s.sort_by(f64::total_cmp);
    eprintln!(
        "FlightGear ({fps} frames/s) showed each position {:.0} ms (median; longest {:.0} ms) after it \
         went out, within {:.1} mm of it",
        1e3 * waits_s[FRAMES / 2],
        1e3 * waits_s[FRAMES - 1],
        1e3 * worst_off_m
    );
    eprintln!("{FRAMES} positions from 31 m to 9 m captured in {:.1} s", t_fly.elapsed().as_secs_f64());
    if let Ok(dir) = std::env::var("AAR_HIL_FG_FRAMES_DIR") {
        let mut truths = String::new();
        for (k, (f, t)) in captured.iter().enumerate() {
            save_ppm(f, &Path::new(&dir).join(format!("fg-corpus-{k:03}.ppm")));
            let q = t.rotation.quaternion();
            let v = t.translation.vector;
            truths += &format!("{} {} {} {} {} {} {}\n", v.x, v.y, v.z, q.w, q.i, q.j, q.k);
        }
        std::fs::write(Path::new(&dir).join("truths.txt"), truths).unwrap();
    }

    captured
}

/// The receiver's packet the feed sends for `world`.
fn feed_receiver_packet(cfg: &Config, world: &WorldState, anchor: &Geodetic) -> mp::PositionPacket {
    let [_, receiver] = aircraft::packets(&cfg.flightgear, world, anchor, 0.0);
    receiver
}

/// Where FlightGear shows the receiver's multiplayer entry, read from its
/// property tree: the position its multiplayer code computed for this
/// frame, which the frames drawn after it show.
struct ShownReceiver {
    telnet: common::fgfs::Telnet,
    node: String,
}

/// How close the shown receiver must be to the one sent, m: FlightGear
/// prints doubles to 10 significant digits (a millimetre of latitude), and
/// the corpus bounds are centimetres.
const SHOWN_WITHIN_M: f64 = 0.005;

impl ShownReceiver {
    /// The property node of `packet`'s callsign (bounded wait: the entry
    /// exists once its models are drawn, which the caller has waited for).
    fn find(fg: &Fgfs, packet: &mp::PositionPacket) -> ShownReceiver {
        let mut telnet = fg.telnet();
        let cs = &packet.callsign;
        let t0 = Instant::now();
        loop {
            let i = telnet.get(&format!("/ai/models/callsigns/{cs}"));
            let node = format!("/ai/models/multiplayer[{i}]");
            if !i.is_empty() && telnet.get(&format!("{node}/valid")) == "true" {
                return ShownReceiver { telnet, node };
            }
            assert!(t0.elapsed() < Duration::from_secs(30), "no valid multiplayer entry for {cs}");
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    /// The distance from the shown receiver to `packet`'s position, m.
    fn offset_m(&mut self, packet: &mp::PositionPacket) -> f64 {
        let node = &self.node;
        let shown = self.telnet.geodetic(node).unwrap_or_else(|| panic!("{node}/position is not a number"));
        let e = packet.position.position_ecef_m;
        (shown.to_ecef() - Vector3::new(e[0], e[1], e[2])).norm()
    }

    /// Waits (at most 10 s) until the shown receiver is within
    /// [`SHOWN_WITHIN_M`] of `packet`; the distance then.
    fn wait_until_at(&mut self, packet: &mp::PositionPacket, position: usize) -> f64 {
        let t0 = Instant::now();
        loop {
            let off_m = self.offset_m(packet);
            if off_m < SHOWN_WITHIN_M {
                return off_m;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "position {position}: FlightGear still shows the receiver {off_m:.3} m from where it was \
                 sent, 10 s after ({}/valid = {})",
                self.node,
                self.telnet.get(&format!("{}/valid", self.node))
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// The corpus's scorecard on pictures FlightGear drew, as captured and as a
/// camera would film them (`Appearance::film`: Bayer mosaic, defocus and
/// noise, and the monitor's colour crosstalk): the receiver flown from 31 m
/// to 9 m along the line from the scenario's start through the docking
/// point, one captured frame per position (after FlightGear has drawn it),
/// scored like a corpus condition (`report::scorecard`) from three rough
/// first guesses (20° and 25 % of range off), with the default detector and
/// the paper's HSI thresholds. The default detector must track (≥ 95 %,
/// first lock within 10 frames) over the whole approach and meet the
/// corpus bounds on its near third, on all three conditions. The rows are
/// printed in the README's table format.
#[test]
fn flightgear_frames_as_captured_and_as_filmed_track_and_meet_the_corpus_bounds_near_the_tanker() {
    use aar_hil::report::scorecard::score_frames;
    use aar_hil::synthetic::appearance::Appearance;
    use aar_hil::vision::block_grid;
    use aar_hil::vision::leds::BgrView;

    let cfg = load_config();
    let fg = start_flightgear();
    let captured = fly_approach(&fg, &cfg);

    // FlightGear's window is a pinhole of the window's size and field of view.
    let model = CameraModel::from_hfov(WIDTH, HEIGHT, HFOV_DEG);
    // Every tenth frame's measured range beside the true one, from the true
    // first pose: what a failing row is made of.
    let mut pipe =
        Pipeline::new(&cfg.vision, &model, aar_hil::vision::MarkerLayout::default(), Some(captured[0].1))
            .unwrap();
    for (k, (f, truth)) in captured.iter().enumerate() {
        let m = pipe.process(f).unwrap();
        if k % 10 == 0 || k + 1 == captured.len() {
            let r = m.cam_from_rcv.map(|p| p.translation.vector);
            eprintln!(
                "frame {k:2}: true t [{:.2}, {:.2}, {:.2}] m, {:?} with {} LEDs: t {:.2?}",
                truth.translation.x, truth.translation.y, truth.translation.z, m.status, m.markers, r
            );
        }
    }
    // The noise of position k is seeded by k: the filmed frames repeat
    // from run to run as FlightGear's do.
    let filmed = |a: &Appearance| -> Approach {
        let film = |k: usize, f: &Frame| a.film(f, 2.0, 0x5eed + k as u64).unwrap();
        captured.iter().enumerate().map(|(k, (f, truth))| (film(k, f), *truth)).collect()
    };
    let bayer_blur_noise = Appearance { bayer: true, defocus_sigma_px: 0.8, ..Appearance::default() };
    let monitor = Appearance { crosstalk: 0.3, bayer: true, defocus_sigma_px: 0.8, ..Appearance::default() };
    let conditions: [(&str, Approach); 3] = [
        ("FlightGear window", captured.clone()),
        ("FlightGear + bayer + blur 0.8 + noise 2 DN", filmed(&bayer_blur_noise)),
        ("FlightGear + monitor crosstalk + bayer + blur", filmed(&monitor)),
    ];
    // None of them is JPEG-coded, and none may look it: the default
    // `luminance_centroid = "auto"` would average their centroids.
    for (name, frames) in &conditions {
        let grids: Vec<_> = frames
            .iter()
            .filter_map(|(f, _)| {
                let view = BgrView { data: &f.data, width: f.width as usize, height: f.height as usize };
                block_grid::measure(&view)
            })
            .collect();
        let largest = grids.iter().map(|g| g.ratio_x.max(g.ratio_y)).fold(0.0f64, f64::max);
        let coded = grids.iter().filter(|g| g.is_block_coded()).count();
        let agree = grids.iter().filter(|g| g.quadrants_agree).count();
        eprintln!(
            "{name}: largest block-grid ratio {largest:.2}, quadrants agree in {agree}/{}, \
             taken for JPEG {coded}",
            grids.len()
        );
        assert_eq!(grids.len(), frames.len());
        assert_eq!(coded, 0, "{name}: {coded} frames look JPEG-coded");
    }
    // Through JPEG with no noise added, how many look it (measured, not
    // asserted: a noise-free render hides the grid of a light coding in
    // its own texture; a source that decodes JPEG says so instead).
    for q in [85, 50] {
        let jpeg = Appearance { jpeg_quality: Some(q), ..Appearance::default() };
        let coded = captured
            .iter()
            .filter(|(f, _)| {
                let j = jpeg.film(f, 0.0, 1).unwrap();
                assert_eq!(j.coding, aar_hil::camera::FrameCoding::Jpeg);
                let view = BgrView { data: &j.data, width: j.width as usize, height: j.height as usize };
                block_grid::measure(&view).is_some_and(|g| g.is_block_coded())
            })
            .count();
        eprintln!("FlightGear window through JPEG {q}, no noise: taken for JPEG {coded}/{}", captured.len());
    }
    let named: Vec<_> = conditions.iter().map(|(name, frames)| (*name, frames)).collect();
    let (table, misses, _) =
        score_rows(&cfg, &named, |vcfg, priors, frames| score_frames(vcfg, &model, priors, frames).unwrap());
    eprintln!("{}", table.join("\n"));
    assert!(misses.is_empty(), "the default detector missed its bounds on: {misses:#?}");
}

/// The rig as its shipped files describe it: FlightGear full screen at
/// 1920x1080 (`config/hil.toml`'s `[camera.screen] size_px`, 41°) on a
/// 24-inch 16:9 monitor, filmed by the emulated Manta G-125C of
/// `aar-hil screen-camera` (its barrel lens, sensor noise and 0.8 px
/// defocus, `config/emulator/screen-camera.toml`) square-on from 1.0 m as
/// `calibration/rig-screen-nominal.yml` places it, and from the emulator's
/// own oblique placement (22° right, 8° up), and square-on again on a
/// panel whose pixels are RGB stripes (`[monitor] pixel_layout`); the
/// physical frames are demosaiced as the daemon does and measured through
/// the camera chain (lens model and true screen homography) in
/// FlightGear's camera. The LEDs' mean shift on the screen is printed for
/// each (the stripes move them along the row, docs/rig-chain.md, "The
/// monitor's pixels").
#[test]
fn flightgear_full_screen_filmed_by_the_rig_camera_meets_the_corpus_bounds_near_the_tanker() {
    use aar_hil::emulator::render::PixelLayout;
    use aar_hil::emulator::scene::StandOff;
    use aar_hil::emulator::settings::Settings;
    use aar_hil::report::filmed_panel::{self, RigCamera};
    use aar_hil::report::scorecard::score_frames_through;

    const SCREEN: (u32, u32) = filmed_panel::SCREEN_PX;
    let cfg = load_config();
    let settings_path = repo().join("config/emulator/screen-camera.toml");
    let settings = Settings::load(&settings_path).unwrap();
    let rig = RigCamera::load(&settings_path).unwrap();
    let square_on = StandOff::square_on(1.0);
    let placements = [
        ("square-on at 1.0 m", square_on, PixelLayout::Uniform),
        ("22° right, 8° up", settings.standoff(), PixelLayout::Uniform),
        ("square-on at 1.0 m, RGB-striped panel", square_on, PixelLayout::RgbStripes),
    ];

    let fg = Fgfs::start_with_aircraft(SCREEN.0, SCREEN.1);
    let captured = fly_approach(&fg, &cfg);
    drop(fg);
    let mut conditions = Vec::new();
    let mut chains = Vec::new();
    for (k, (name, standoff, layout)) in placements.iter().enumerate() {
        let panel = rig.shipped_panel(name, *layout);
        let t = Instant::now();
        let (filmed, chain) = rig.film(&captured, &panel, *standoff).unwrap();
        eprintln!("{name}: {} frames filmed in {:.1} s", filmed.len(), t.elapsed().as_secs_f64());
        if k == 0
            && let Ok(dir) = std::env::var("AAR_HIL_FG_FRAMES_DIR")
        {
            save_ppm(&filmed[0].0, &Path::new(&dir).join("fg-rig-filmed-00.ppm"));
        }
        conditions.push((format!("FlightGear 1920x1080 filmed by the rig camera, {name}"), filmed));
        chains.push(chain);
    }
    let mut table = Vec::new();
    let mut misses = Vec::new();
    for ((name, frames), chain) in conditions.iter().zip(&chains) {
        let (rows, missed, whole) = score_rows(&cfg, &[(name.as_str(), frames)], |vcfg, priors, frames| {
            score_frames_through(vcfg, chain, priors, frames).unwrap()
        });
        table.extend(rows.into_iter().skip(usize::from(!table.is_empty())));
        misses.extend(missed);
        // Unlike the 700x540 window's, this chain meets the bounds over the
        // whole approach (measured 19.2-19.8 mm range RMS, worst 80 mm; its
        // far third alone 30.3-30.9 mm, not asserted).
        misses.extend(
            whole.iter().filter(|s| !s.meets_bounds()).map(|s| format!("{name}, whole approach: {s:?}")),
        );
        let b = filmed_panel::bias(&cfg.vision, chain, frames).unwrap();
        eprintln!(
            "{name}: LEDs seen {:+.3}, {:+.3} screen px from where FlightGear drew them, position {:+.1}, \
             {:+.1} mm (means over {} tracked frames)",
            b.image_px.0,
            b.image_px.1,
            b.position_m.0 * 1e3,
            b.position_m.1 * 1e3,
            b.tracked
        );
    }
    eprintln!("{}", table.join("\n"));
    assert!(misses.is_empty(), "the default detector missed its bounds on: {misses:#?}");
}

/// Scores each condition's frames with both detectors over the whole
/// approach and, from fresh rough guesses at each third's start, in thirds:
/// the table's rows, for the default detector what missed (tracking or
/// the first lock over the whole approach, the corpus bounds on the near
/// third), and its whole-approach scores. FlightGear draws the LEDs without antialiasing, so far away
/// (1-2 px in a 700x540 window) their centroids move in steps of a pixel;
/// the bounds are asserted on the near third, where the docking happens.
/// (Filmed, a fresh acquisition there once locked on noise blobs, 3.8 m off
/// for two frames, before a first lock had to be found in three frames in
/// a row.)
fn score_rows(
    cfg: &Config,
    conditions: &[(&str, &Approach)],
    score: impl Fn(&VisionConfig, &[Isometry3<f64>], &[(Frame, Isometry3<f64>)]) -> Score,
) -> (Vec<String>, Vec<String>, Vec<Score>) {
    use aar_hil::report::scorecard::{TABLE_HEADER, rough_prior};
    use aar_hil::vision::config::DetectorMode;

    let mut table = vec![TABLE_HEADER.to_string()];
    let mut misses = Vec::new();
    let mut whole = Vec::new();
    for (name, frames) in conditions {
        for (mode, label) in [(DetectorMode::Chroma, "chroma"), (DetectorMode::Hsi, "hsi")] {
            let mut vcfg = cfg.vision.clone();
            vcfg.detector = mode;
            let priors: Vec<_> = (1..=3).map(|seed| rough_prior(&frames[0].1, seed)).collect();
            let s = score(&vcfg, &priors, frames);
            table.push(s.row(name, label));
            if mode != DetectorMode::Chroma {
                continue;
            }
            if s.tracking_rate() < 0.95 || s.first_lock.is_none_or(|f| f >= 10) {
                misses.push(format!("{name}, whole approach: {s:?}"));
            }
            whole.push(s);
            let thirds: Vec<_> = frames.chunks(FRAMES / 3).collect();
            for (k, third) in thirds.iter().enumerate() {
                let priors: Vec<_> = (1..=3).map(|seed| rough_prior(&third[0].1, seed)).collect();
                let s = score(&vcfg, &priors, third);
                let range = |f: &(Frame, Isometry3<f64>)| f.1.translation.vector.norm();
                let part =
                    format!("{name}, {:.0} to {:.0} m", range(&third[0]), range(&third[third.len() - 1]));
                table.push(s.row(&part, label));
                if k + 1 == thirds.len() && !s.meets_bounds() {
                    misses.push(format!("{part}: {s:?}"));
                }
            }
        }
    }
    (table, misses, whole)
}
