//! The acquisition thread: it alone owns the Aravis camera and stream
//! (they are `Send` but not `Sync`), pops buffers from a fixed pool, copies
//! the pixels out, pushes each buffer straight back, and hands the latest
//! frame over. When the camera is lost it drops stream and camera, reports
//! the loss, and reconnects with capped exponential backoff, forever.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use aravis::glib::prelude::Cast;
use aravis::prelude::*;
use aravis::{
    Auto, Buffer, BufferStatus, Camera, GvPacketSizeAdjustment, GvStream, GvStreamOption,
    GvStreamPacketResend, GvStreamSocketBuffer, Stream,
};
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};

use super::config::AravisConfig;
use super::counters::{Counters, FrameIds};
use super::{ReadBack, Shared};
use crate::camera::CameraError;
use crate::camera::Frame;

/// How long one pop waits, so that a stop request is seen promptly.
const POP_SLICE: Duration = Duration::from_millis(100);
/// How often stream statistics are folded into the counters.
const STATS_EVERY: Duration = Duration::from_secs(1);
/// How often the counters are logged while streaming.
const LOG_EVERY: Duration = Duration::from_secs(10);

/// Runs until `shared.stop` is set.
pub(super) fn run(cfg: AravisConfig, shared: Arc<Shared>) {
    let mut backoff = Duration::from_millis(cfg.reconnect_initial_ms);
    let max_backoff = Duration::from_millis(cfg.reconnect_max_ms);
    let mut ids = FrameIds::default();
    let mut last_error = String::new();
    while !shared.stop.is_cancelled() {
        match connect(&cfg) {
            Ok(session) => {
                Counters::add(&shared.counters.connects, 1);
                backoff = Duration::from_millis(cfg.reconnect_initial_ms);
                last_error.clear();
                info!(camera = %cfg.address, settings = ?session.read_back, "camera streaming");
                if let Ok(mut rb) = shared.read_back.lock() {
                    *rb = Some(session.read_back.clone());
                }
                ids.reset();
                stream(&cfg, &shared, session, &mut ids);
            }
            Err(e) => {
                // Report each new reason once; the same one again is a debug line.
                if e != last_error {
                    warn!(camera = %cfg.address, error = %e, retry_in = ?backoff, "cannot open camera");
                    shared.latest.report_lost(CameraError::Lost {
                        camera: cfg.address.clone(),
                        reason: format!("cannot open camera: {e}"),
                    });
                    last_error = e;
                } else {
                    debug!(camera = %cfg.address, error = %e, "still cannot open camera");
                }
                sleep_unless_stopped(&shared.stop, backoff);
                backoff = (backoff * 2).min(max_backoff);
            }
        }
    }
    shared.latest.close();
}

fn sleep_unless_stopped(stop: &CancellationToken, total: Duration) {
    let until = Instant::now() + total;
    while !stop.is_cancelled() {
        let now = Instant::now();
        if now >= until {
            break;
        }
        std::thread::sleep((until - now).min(POP_SLICE));
    }
}

/// An open camera with its stream and buffer pool.
struct Session {
    camera: Camera,
    stream: Stream,
    control_lost: Arc<AtomicBool>,
    read_back: ReadBack,
}

fn err(what: &str) -> impl Fn(aravis::glib::Error) -> String + '_ {
    move |e| format!("{what}: {e}")
}

fn connect(cfg: &AravisConfig) -> Result<Session, String> {
    let camera = super::open_camera(&cfg.address)?;
    apply_settings(&camera, cfg)?;
    let gv = camera.is_gv_device();
    if gv {
        match cfg.packet_size_bytes {
            Some(n) => {
                camera.gv_set_packet_size_adjustment(GvPacketSizeAdjustment::Never);
                camera.gv_set_packet_size(n as i32).map_err(err("GevSCPSPacketSize"))?;
            }
            None => {
                camera.gv_set_packet_size_adjustment(GvPacketSizeAdjustment::OnFailureOnce);
                if let Err(e) = camera.gv_auto_packet_size() {
                    warn!(camera = %cfg.address, error = %e, "automatic packet size failed; keeping the camera's");
                }
            }
        }
        let options =
            if cfg.packet_socket { GvStreamOption::NONE } else { GvStreamOption::PACKET_SOCKET_DISABLED };
        camera.gv_set_stream_options(options);
    }
    let payload = camera.payload().map_err(err("PayloadSize"))? as usize;
    let read_back = read_back(&camera, payload)?;
    let stream = camera.create_stream().map_err(err("create stream"))?;
    if let Some(gvs) = stream.downcast_ref::<GvStream>() {
        match cfg.socket_buffer_bytes {
            Some(n) => {
                gvs.set_socket_buffer(GvStreamSocketBuffer::Fixed);
                gvs.set_socket_buffer_size(n as i32);
            }
            None => gvs.set_socket_buffer(GvStreamSocketBuffer::Auto),
        }
        gvs.set_packet_resend(if cfg.packet_resend {
            GvStreamPacketResend::Always
        } else {
            GvStreamPacketResend::Never
        });
    }
    for _ in 0..cfg.buffer_count {
        stream.push_buffer(Buffer::new_allocate(payload));
    }
    let control_lost = Arc::new(AtomicBool::new(false));
    if let Some(device) = camera.device() {
        let flag = control_lost.clone();
        device.connect_control_lost(move |_| flag.store(true, Ordering::Relaxed));
    }
    camera.start_acquisition().map_err(err("AcquisitionStart"))?;
    Ok(Session { camera, stream, control_lost, read_back })
}

fn available(camera: &Camera, feature: &str) -> bool {
    camera.is_feature_available(feature).unwrap_or(false)
}

fn apply_settings(camera: &Camera, cfg: &AravisConfig) -> Result<(), String> {
    // Stop a stream a previous client (or a crashed run of ours) left running.
    let _ = camera.stop_acquisition();
    camera.set_pixel_format_from_string(&cfg.pixel_format).map_err(err("PixelFormat"))?;
    if let Some([h, v]) = cfg.binning {
        camera.set_binning(h as i32, v as i32).map_err(err("Binning"))?;
    }
    match cfg.region {
        Some(r) => camera
            .set_region(r.x as i32, r.y as i32, r.width as i32, r.height as i32)
            .map_err(err("region"))?,
        None => {
            let (_, wmax) = camera.width_bounds().map_err(err("Width bounds"))?;
            let (_, hmax) = camera.height_bounds().map_err(err("Height bounds"))?;
            camera.set_region(0, 0, wmax, hmax).map_err(err("region"))?;
        }
    }
    if available(camera, "ExposureAuto") {
        camera.set_exposure_time_auto(Auto::Off).map_err(err("ExposureAuto"))?;
    }
    camera.set_exposure_time(cfg.exposure_us).map_err(err("ExposureTime"))?;
    if available(camera, "GainAuto") {
        camera.set_gain_auto(Auto::Off).map_err(err("GainAuto"))?;
    }
    camera.set_gain(cfg.gain_db).map_err(err("Gain"))?;
    // AVT classic firmware runs at its maximum unless the frame start is
    // triggered at a fixed rate; other cameras free-run at AcquisitionFrameRate.
    let fixed_rate = available(camera, "TriggerSource")
        && camera
            .dup_available_enumerations_as_strings("TriggerSource")
            .is_ok_and(|v| v.iter().any(|s| s.as_str() == "FixedRate"));
    if available(camera, "TriggerSelector") {
        camera.set_string("TriggerSelector", "FrameStart").map_err(err("TriggerSelector"))?;
    }
    if fixed_rate {
        camera.set_string("TriggerMode", "On").map_err(err("TriggerMode"))?;
        camera.set_string("TriggerSource", "FixedRate").map_err(err("TriggerSource"))?;
    } else if available(camera, "TriggerMode") {
        camera.set_string("TriggerMode", "Off").map_err(err("TriggerMode"))?;
    }
    camera.set_frame_rate(cfg.frame_rate_hz).map_err(err("AcquisitionFrameRate"))?;
    if available(camera, "AcquisitionMode") {
        camera.set_string("AcquisitionMode", "Continuous").map_err(err("AcquisitionMode"))?;
    }
    Ok(())
}

fn read_back(camera: &Camera, payload: usize) -> Result<ReadBack, String> {
    let (x, y, width, height) = camera.region().map_err(err("region"))?;
    let trigger = if available(camera, "TriggerMode")
        && camera.string("TriggerMode").is_ok_and(|m| m.as_str() == "On")
    {
        camera.string("TriggerSource").map(|s| s.to_string()).unwrap_or_default()
    } else {
        "free run".into()
    };
    Ok(ReadBack {
        vendor: camera.vendor_name().map(|s| s.to_string()).unwrap_or_default(),
        model: camera.model_name().map(|s| s.to_string()).unwrap_or_default(),
        serial: camera.device_serial_number().map(|s| s.to_string()).unwrap_or_default(),
        pixel_format: camera.pixel_format_as_string().map_err(err("PixelFormat"))?.to_string(),
        exposure_us: camera.exposure_time().map_err(err("ExposureTime"))?,
        gain_db: camera.gain().map_err(err("Gain"))?,
        frame_rate_hz: camera.frame_rate().map_err(err("AcquisitionFrameRate"))?,
        trigger,
        region: [x as u32, y as u32, width as u32, height as u32],
        binning: camera.binning().ok().map(|(h, v)| [h as u32, v as u32]),
        packet_size_bytes: if camera.is_gv_device() { camera.gv_get_packet_size().ok() } else { None },
        payload_bytes: payload,
    })
}

/// Streams until the camera is lost (reported here) or a stop is requested.
fn stream(cfg: &AravisConfig, shared: &Shared, session: Session, ids: &mut FrameIds) {
    let Session { camera, stream, control_lost, .. } = session;
    let gv_stream = stream.downcast_ref::<GvStream>().cloned();
    let c = &shared.counters;
    let mut last_frame_at = Instant::now();
    let mut stats_at = Instant::now();
    let mut log_at = Instant::now();
    let (mut seen_underruns, mut seen_resent, mut seen_missing) = (0u64, 0u64, 0u64);
    let fold_stats = |seen_underruns: &mut u64, seen_resent: &mut u64, seen_missing: &mut u64| {
        let (_, _, underruns) = stream.statistics();
        Counters::add(&c.underruns, underruns.saturating_sub(*seen_underruns));
        *seen_underruns = underruns.max(*seen_underruns);
        if let Some(gvs) = &gv_stream {
            let (resent, missing) = gvs.statistics();
            Counters::add(&c.resent_packets, resent.saturating_sub(*seen_resent));
            Counters::add(&c.missing_packets, missing.saturating_sub(*seen_missing));
            *seen_resent = resent.max(*seen_resent);
            *seen_missing = missing.max(*seen_missing);
        }
    };
    let reason = loop {
        if shared.stop.is_cancelled() {
            break "stopped".to_string();
        }
        if control_lost.load(Ordering::Relaxed) {
            break "control lost (no heartbeat reply)".to_string();
        }
        if let Some(buf) = stream.timeout_pop_buffer(POP_SLICE.as_micros() as u64) {
            let (_, missing_ids) = ids.next(buf.frame_id());
            Counters::add(&c.missing_frame_ids, missing_ids);
            match buf.status() {
                BufferStatus::Success => match to_frame(&buf, ids) {
                    Ok(frame) => {
                        Counters::add(&c.completed, 1);
                        last_frame_at = Instant::now();
                        shared.latest.publish(frame);
                    }
                    Err(e) => {
                        Counters::add(&c.failed, 1);
                        Counters::add(&c.failed_other, 1);
                        debug!(camera = %cfg.address, error = %e, "unusable buffer");
                    }
                },
                status => {
                    Counters::add(&c.failed, 1);
                    let counter = match status {
                        BufferStatus::Timeout => &c.failed_timeout,
                        BufferStatus::MissingPackets => &c.failed_missing_packets,
                        _ => &c.failed_other,
                    };
                    Counters::add(counter, 1);
                    debug!(camera = %cfg.address, ?status, frame_id = buf.frame_id(), "failed buffer");
                }
            }
            stream.push_buffer(buf);
        }
        let now = Instant::now();
        if now - stats_at >= STATS_EVERY {
            fold_stats(&mut seen_underruns, &mut seen_resent, &mut seen_missing);
            stats_at = now;
        }
        if now - log_at >= LOG_EVERY {
            info!(camera = %cfg.address, counters = ?shared.counters.snapshot(shared.latest.dropped()), "camera counters");
            log_at = now;
        }
        if now - last_frame_at > cfg.frame_timeout() {
            break format!("no frame for {} ms", cfg.frame_timeout_ms);
        }
    };
    fold_stats(&mut seen_underruns, &mut seen_resent, &mut seen_missing);
    if shared.stop.is_cancelled() {
        if let Err(e) = camera.stop_acquisition() {
            debug!(camera = %cfg.address, error = %e, "AcquisitionStop failed");
        }
    } else {
        // Say so before any cleanup: on a vanished camera each control
        // request first runs into the GVCP retry timeouts (seconds). A camera
        // that is still there is stopped by the reconnect's settings pass.
        Counters::add(&shared.counters.losses, 1);
        warn!(camera = %cfg.address, %reason, "camera lost; reconnecting");
        shared.latest.report_lost(CameraError::Lost {
            camera: cfg.address.clone(),
            reason: format!("camera lost: {reason}"),
        });
    }
    let t = Instant::now();
    drop(stream);
    drop(camera);
    debug!(camera = %cfg.address, took = ?t.elapsed(), "stream and camera closed");
}

/// Copies a completed buffer into a frame; RGB8 is reordered to BGR.
fn to_frame(buf: &Buffer, ids: &FrameIds) -> Result<Frame, String> {
    let raw_format = buf.image_pixel_format();
    let (format, swap_rb) = super::pixel_format_from_aravis(raw_format)
        .ok_or_else(|| format!("pixel format {:#010x} is not supported", raw_format.raw()))?;
    let width = u32::try_from(buf.image_width()).map_err(|_| "negative width".to_string())?;
    let height = u32::try_from(buf.image_height()).map_err(|_| "negative height".to_string())?;
    let mut data = buf.image_data();
    if swap_rb {
        for px in data.chunks_exact_mut(3) {
            px.swap(0, 2);
        }
    }
    let stamp_ns = match buf.timestamp() {
        0 => buf.system_timestamp(),
        t => t,
    };
    Frame::new(ids.current(), width, height, format, data, stamp_ns).map_err(|e| e.to_string())
}
