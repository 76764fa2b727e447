//! The live thread: the Foxglove WebSocket server (on a tokio runtime of its
//! own, so its sockets never share the loop's) and the work of turning the
//! loop's samples into messages.
//!
//! The thread takes images and states from the two bounded hand-overs of
//! [`super`]; the JPEG is only encoded when a client subscribes to the image
//! (or its annotations, drawn on it), and every message's log time is the
//! wall clock at the arrival of the frame it comes from, so the image, its
//! annotations and the state computed from that frame line up in a bag tool.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError, sync_channel};
use std::time::Duration;

use foxglove::messages::{
    CameraCalibration, CompressedImage, FrameTransforms, ImageAnnotations, PoseInFrame,
};
use foxglove::{Channel, Context, PartialMetadata, RawChannel, Schema};
use tracing::{info, warn};

use super::topics::{
    ANNOTATIONS_TOPIC, CALIBRATION_TOPIC, IMAGE_TOPIC, POSE_MEASURED_TOPIC, POSE_TRUE_TOPIC, STATE_TOPIC,
    TF_TOPIC,
};
use super::{
    CLIENT_BACKLOG, IMAGE_QUEUE, ImageTap, LiveCounts, LiveImage, LiveOptions, LiveState, STATE_QUEUE,
    StateTap, jpeg, messages,
};
use crate::calibration::CameraModel;
use crate::camera::recorder::wall_clock_ns_at;
use crate::stage::Stage;
use crate::telemetry::{RECORD_SCHEMA_NAME, record_schema};

/// How long the end of a run waits for the server to close its clients.
/// A client that stopped reading never lets its connection drain, so the
/// wait is bounded and such a connection is left to the process's exit.
const SHUTDOWN_WAIT: Duration = Duration::from_secs(1);

/// Stops the server, waiting at most `wait` for its connections to close.
fn stop_within(server: foxglove::WebSocketServerHandle, wait: Duration) {
    let shutdown = server.stop();
    let (done_tx, done_rx) = sync_channel::<()>(1);
    let waiter = crate::stage::spawn("live-stop", move || {
        shutdown.wait_blocking();
        let _ = done_tx.send(());
    });
    if waiter.is_ok() && done_rx.recv_timeout(wait).is_err() {
        warn!(wait_s = wait.as_secs_f64(), "live view: a client did not close in time; left to exit");
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LiveServerError {
    #[error("--foxglove {host}:{port}: cannot serve: {message}")]
    Start { host: String, port: u16, message: String },
    #[error("cannot start the live thread: {0}")]
    Thread(#[from] std::io::Error),
}

/// The running server; [`LiveServer::finish`] stops it.
pub struct LiveServer {
    thread: Stage<(u64, u64)>,
    dropped: Arc<AtomicU64>,
    port: u16,
}

/// The channels of the live view, on a context of their own.
struct Channels {
    image: Channel<CompressedImage>,
    calibration: Channel<CameraCalibration>,
    annotations: Channel<ImageAnnotations>,
    tf: Channel<FrameTransforms>,
    pose_measured: Channel<PoseInFrame>,
    pose_true: Channel<PoseInFrame>,
    state: Arc<RawChannel>,
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Result<Self, foxglove::FoxgloveError> {
        Ok(Self {
            image: ctx.channel_builder(IMAGE_TOPIC).build(),
            calibration: ctx.channel_builder(CALIBRATION_TOPIC).build(),
            annotations: ctx.channel_builder(ANNOTATIONS_TOPIC).build(),
            tf: ctx.channel_builder(TF_TOPIC).build(),
            pose_measured: ctx.channel_builder(POSE_MEASURED_TOPIC).build(),
            pose_true: ctx.channel_builder(POSE_TRUE_TOPIC).build(),
            state: ctx
                .channel_builder(STATE_TOPIC)
                .message_encoding("json")
                .schema(Schema::new(RECORD_SCHEMA_NAME, "jsonschema", record_schema().into_bytes()))
                .build_raw()?,
        })
    }
}

impl LiveServer {
    /// Starts the server on `opts.host:opts.port` and returns it with the
    /// vision's and control's ends. `model` is published as the camera's
    /// calibration with each image. Fails when the address cannot be bound.
    pub fn start(
        opts: &LiveOptions,
        model: CameraModel,
    ) -> Result<(Self, ImageTap, StateTap), LiveServerError> {
        let (image_tx, image_rx) = sync_channel::<LiveImage>(IMAGE_QUEUE);
        let (state_tx, state_rx) = sync_channel::<LiveState>(STATE_QUEUE);
        let (started_tx, started_rx) = sync_channel::<Result<u16, String>>(1);
        let opts = opts.clone();
        let (host, port) = (opts.host.clone(), opts.port);
        let thread = crate::stage::spawn("live", move || {
            let ctx = Context::new();
            let channels = Channels::new(&ctx);
            let server = ctx
                .websocket_server()
                .name("aar-hil")
                .bind(opts.host.clone(), opts.port)
                .message_backlog_size(CLIENT_BACKLOG)
                .start_blocking();
            let (server, channels) = match (server, channels) {
                (Ok(s), Ok(c)) => (s, c),
                (Err(e), _) => {
                    let _ = started_tx.send(Err(e.to_string()));
                    return (0, 0);
                }
                (_, Err(e)) => {
                    let _ = started_tx.send(Err(e.to_string()));
                    return (0, 0);
                }
            };
            let _ = started_tx.send(Ok(server.port()));
            let counts = publish(&channels, &model, opts.jpeg_quality, &image_rx, &state_rx);
            stop_within(server, SHUTDOWN_WAIT);
            counts
        })?;
        let port = match started_rx.recv() {
            Ok(Ok(port)) => port,
            Ok(Err(message)) => {
                let _ = thread.join();
                return Err(LiveServerError::Start { host, port, message });
            }
            Err(_) => {
                let _ = thread.join();
                return Err(LiveServerError::Start { host, port, message: "the live thread ended".into() });
            }
        };
        info!(addr = format!("ws://{host}:{port}"), "foxglove live view serving");
        let dropped = Arc::new(AtomicU64::new(0));
        let every = Duration::from_secs_f64(1.0 / opts.image_rate_hz.max(1e-3));
        let images = ImageTap { tx: image_tx, every, next_at: None, dropped: dropped.clone() };
        let states = StateTap { tx: state_tx, dropped: dropped.clone() };
        Ok((Self { thread, dropped, port }, images, states))
    }

    /// The port the server listens on.
    #[must_use]
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Waits for the live thread to drain (once every tap has been dropped),
    /// stops the server and returns what it published.
    pub fn finish(self) -> LiveCounts {
        let (images, states) = self.thread.join().unwrap_or_else(|_| {
            warn!("the live thread panicked");
            (0, 0)
        });
        LiveCounts { images, states, dropped: self.dropped.load(Ordering::Relaxed), port: self.port }
    }
}

/// Publishes until both hand-overs are closed; returns (images, states) sent.
fn publish(
    ch: &Channels,
    model: &CameraModel,
    quality: i32,
    images: &Receiver<LiveImage>,
    states: &Receiver<LiveState>,
) -> (u64, u64) {
    let (mut n_images, mut n_states) = (0u64, 0u64);
    let (mut states_open, mut images_open) = (true, true);
    let mut json = Vec::with_capacity(1024);
    while states_open || images_open {
        // States arrive at the camera rate; wait on them, then take the images queued.
        if states_open {
            match states.recv_timeout(Duration::from_millis(20)) {
                Ok(s) => {
                    publish_state(ch, &s, &mut json);
                    n_states += 1;
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => states_open = false,
            }
        } else {
            // Only images left (a replay has no control): wait on them.
            match images.recv_timeout(Duration::from_millis(20)) {
                Ok(i) => n_images += u64::from(publish_image(ch, model, quality, &i)),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => images_open = false,
            }
            continue;
        }
        loop {
            match images.try_recv() {
                Ok(i) => n_images += u64::from(publish_image(ch, model, quality, &i)),
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    images_open = false;
                    break;
                }
            }
        }
    }
    (n_images, n_states)
}

/// Publishes one image with its calibration and annotations; false when no
/// client wanted any of them.
fn publish_image(ch: &Channels, model: &CameraModel, quality: i32, image: &LiveImage) -> bool {
    let t_ns = wall_clock_ns_at(image.frame.received_at);
    let meta = PartialMetadata::with_log_time(t_ns);
    let wanted = ch.image.has_sinks() || ch.annotations.has_sinks() || ch.calibration.has_sinks();
    if ch.image.has_sinks() {
        match jpeg::encode(&image.frame, quality) {
            Ok(data) => ch.image.log_with_meta(
                &CompressedImage {
                    timestamp: Some(messages::timestamp(t_ns)),
                    frame_id: messages::CAMERA_FRAME.into(),
                    data: data.into(),
                    format: "jpeg".into(),
                },
                meta,
            ),
            Err(e) => warn!(frame_seq = image.frame.seq, err = e, "live view: frame not encoded"),
        }
    }
    if ch.calibration.has_sinks() {
        ch.calibration.log_with_meta(&messages::calibration(model, t_ns), meta);
    }
    if ch.annotations.has_sinks() {
        ch.annotations.log_with_meta(&messages::annotations(image, t_ns), meta);
    }
    wanted
}

fn publish_state(ch: &Channels, s: &LiveState, json: &mut Vec<u8>) {
    let t_ns = wall_clock_ns_at(s.received_at);
    let meta = PartialMetadata::with_log_time(t_ns);
    if ch.tf.has_sinks() {
        ch.tf.log_with_meta(&messages::transforms(s, t_ns), meta);
    }
    if let (Some(p), true) = (&s.measured, ch.pose_measured.has_sinks()) {
        ch.pose_measured.log_with_meta(&messages::pose_in_camera(p, t_ns), meta);
    }
    if let (Some(p), true) = (&s.truth, ch.pose_true.has_sinks()) {
        ch.pose_true.log_with_meta(&messages::pose_in_camera(p, t_ns), meta);
    }
    if ch.state.has_sinks() {
        json.clear();
        if serde_json::to_writer(&mut *json, &s.record).is_ok() {
            ch.state.log_with_meta(json, meta);
        }
    }
}
