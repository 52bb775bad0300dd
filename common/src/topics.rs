//! Every iceoryx2 service of pipetrack: names, payload types, queue bounds
//! and the shared memory each one reserves. Nothing else in the workspace
//! names a service or sizes a queue.
//!
//! # The dataflow graph
//! ```text
//!            frames              detections             track
//! capture ──────────▶ vision ──────────────▶ tracker ──────────▶ motion ──▶ serial (legs)
//!                       ▲                       │                  │
//!                       └──────── hint ─────────┘                  ├──▶ commands (observers)
//!                                                                  └──▶ legs     (observers)
//! every stage ──▶ heartbeat/<stage> ──▶ supervisor, `pipetrack status`
//! ```
//! `deploy/pipetrack.toml` shows the same graph with rates (its `[topics.*]`
//! tables are checked against [`ALL_TOPICS`] by a test, so they cannot drift).
//!
//! # Topics
//! Each service is named `<prefix>/<topic>` (the prefix comes from the
//! `[topics]` section, default `pipetrack`; tests use a unique one each so
//! they can run in parallel). Beside every publish-subscribe service there is
//! an event service of the same name: the publisher notifies after each
//! send, so subscribers sleep in a `WaitSet` instead of polling.
//!
//! | topic | publisher → subscribers | payload | queue per subscriber |
//! |---|---|---|---|
//! | `frames` | capture → vision, 2 observers | `[u8]` + [`FrameHeader`] | 1, newest wins |
//! | `detections` | vision → tracker, 3 observers | [`Detection`] | 4 |
//! | `hint` | tracker → vision, 1 observer | [`SearchHint`] | 1, newest wins, history 1 |
//! | `track` | tracker → motion, 3 observers | [`TrackState`] | 4 |
//! | `commands` | motion → 4 observers | [`MotionCommand`] | 4 |
//! | `legs` | motion → 3 observers | [`LegStatus`] | 4, history 1 |
//! | `heartbeat/<stage>` | each stage → supervisor, status, 2 observers | [`Heartbeat`] | 2, history 1 |
//! | `sim_camera` | simulator → capture, 1 observer | `[u8]` + [`FrameHeader`] | 1, newest wins |
//! | `sim_truth` | simulator → 4 observers | [`SimTruth`] | 4 |
//!
//! The observers are the simulator (`pipetrack sim` reads detections, track
//! states and commands), the recorder (`pipetrack record`: every topic but
//! `hint` and `sim_camera`), the live viewer (`pipetrack view`: frames,
//! detections, track, commands, heartbeats, truth) and the benchmark or a
//! test; each holds one subscriber slot on the topics it reads.
//!
//! The two `sim_*` topics exist only in simulation (`pipetrack sim`): the
//! simulated camera's frames, which the capture stage's `simulator` source
//! publishes on `frames` as it would a camera's, and the geometric truth of
//! each frame for recorders and reports.
//!
//! All services overflow safely: a full subscriber queue loses its *oldest*
//! sample, so a slow subscriber always gets the newest frame, never a
//! backlog, and the publisher never blocks.
//!
//! # Memory
//! iceoryx2 gives every publisher one data segment of
//! `max_subscribers × (queue + borrowed) + history + publisher loans`
//! samples ([`TopicSpec::samples_per_publisher`]), each sample being
//! iceoryx2's header + the user header + the payload
//! ([`TopicSpec::reserved_bytes`]). The defaults of iceoryx2 (many
//! subscribers, deep queues) would reserve tens of MB per frame publisher;
//! here the frame topic at 640×480 RGB8 reserves 7 samples ≈ 6.5 MB (vision,
//! the recorder and the viewer, 2 samples each, and the publisher's loan) and
//! every other topic a few kB (the full table, from these constants, is printed by
//! the `topics_memory_table` test and quoted in `deploy/README.md`).

use std::fmt;

use iceoryx2::prelude::ZeroCopySend;

use crate::frame::{FrameError, FrameMeta, PixelFormat};
use crate::track::LEG_COUNT;

pub use crate::detection::{Detection, SearchHint};
pub use crate::track::{MotionCommand, TrackState};

/// The prefix used when the configuration names none.
pub const DEFAULT_PREFIX: &str = "pipetrack";

/// Longest accepted prefix, bytes (keeps every service name well inside
/// iceoryx2's limit).
pub const MAX_PREFIX_LEN: usize = 64;

/// Frame size the frame topic's memory figure is quoted for: 640×480 RGB8.
pub const DEFAULT_FRAME_BYTES: usize = 640 * 480 * 3;

/// The user header of every frame sample: what a [`FrameMeta`] holds, in a
/// layout fixed across processes.
///
/// The pixels are the sample's `[u8]` payload: `height` rows `stride` bytes
/// apart, each `width × bytes per pixel` long, in `format`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("pipetrack.FrameHeader.v1")]
pub struct FrameHeader {
    /// Frame counter of the source, from 0; a gap means frames were lost
    /// before publication (the capture stage counts them).
    pub seq: u64,
    /// Capture time, nanoseconds of `CLOCK_MONOTONIC`.
    pub timestamp_ns: u64,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Bytes from one row's start to the next.
    pub stride: u32,
    /// [`PixelFormat`] code ([`PixelFormat::from_code`]).
    pub format: u8,
    /// Zero.
    pub reserved: [u8; 3],
}

impl FrameHeader {
    /// The header describing `meta`.
    pub fn from_meta(meta: &FrameMeta) -> Self {
        FrameHeader {
            seq: meta.seq,
            timestamp_ns: meta.timestamp_ns,
            width: meta.width,
            height: meta.height,
            stride: meta.stride,
            format: meta.format as u8,
            reserved: [0; 3],
        }
    }

    /// The frame description, checked against a payload of `len` bytes.
    ///
    /// Errors: [`HeaderError::Format`] for an unknown format code,
    /// [`HeaderError::Frame`] when the size, stride and `len` do not fit
    /// ([`FrameMeta::check`]).
    pub fn meta(&self, len: usize) -> Result<FrameMeta, HeaderError> {
        let format = PixelFormat::from_code(self.format).ok_or(HeaderError::Format(self.format))?;
        let meta = FrameMeta {
            seq: self.seq,
            timestamp_ns: self.timestamp_ns,
            width: self.width,
            height: self.height,
            stride: self.stride,
            format,
        };
        meta.check(len).map_err(HeaderError::Frame)?;
        Ok(meta)
    }
}

/// Why a frame sample's header does not describe its payload.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum HeaderError {
    /// Unknown pixel format code.
    Format(u8),
    /// Size, stride and payload length do not fit.
    Frame(FrameError),
}

impl fmt::Display for HeaderError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HeaderError::Format(c) => write!(f, "unknown pixel format code {c}"),
            HeaderError::Frame(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for HeaderError {}

/// The four stages (and what heartbeat topic each one owns).
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StageId {
    /// Camera → frames.
    Capture = 0,
    /// Frames → detections.
    Vision = 1,
    /// Detections → track states and hints.
    Tracker = 2,
    /// Track states → leg commands (serial).
    Motion = 3,
}

impl StageId {
    /// All stages in dataflow order.
    pub const ALL: [StageId; 4] = [StageId::Capture, StageId::Vision, StageId::Tracker, StageId::Motion];

    /// Lower-case name: `capture`, `vision`, `tracker`, `motion` (also the
    /// config section, the binary's suffix and the systemd unit's suffix).
    pub const fn name(self) -> &'static str {
        match self {
            StageId::Capture => "capture",
            StageId::Vision => "vision",
            StageId::Tracker => "tracker",
            StageId::Motion => "motion",
        }
    }

    /// The stage for a code, `None` for an unknown one.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(StageId::Capture),
            1 => Some(StageId::Vision),
            2 => Some(StageId::Tracker),
            3 => Some(StageId::Motion),
            _ => None,
        }
    }

    /// The stage for a name, `None` for an unknown one.
    pub fn from_name(name: &str) -> Option<Self> {
        StageId::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// What a stage is doing, as its heartbeat says.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StageState {
    /// Ports open, no input yet.
    Starting = 0,
    /// Input arriving and output published in the last heartbeat interval.
    Running = 1,
    /// Alive but no input in the last heartbeat interval.
    Idle = 2,
    /// Capture: the source is gone and being reopened. Motion: in fail-safe.
    Degraded = 3,
    /// Shutting down after a termination request.
    Stopping = 4,
}

impl StageState {
    /// Lower-case name for status output.
    pub const fn name(self) -> &'static str {
        match self {
            StageState::Starting => "starting",
            StageState::Running => "running",
            StageState::Idle => "idle",
            StageState::Degraded => "degraded",
            StageState::Stopping => "stopping",
        }
    }

    /// The state for a code, `None` for an unknown one.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(StageState::Starting),
            1 => Some(StageState::Running),
            2 => Some(StageState::Idle),
            3 => Some(StageState::Degraded),
            4 => Some(StageState::Stopping),
            _ => None,
        }
    }
}

/// Why a stage did not turn an input into an output (index into
/// [`Heartbeat::skipped`]). Nothing is dropped without being counted here.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SkipReason {
    /// Inputs the stage never saw: a gap in the input sequence numbers (the
    /// publisher's newer sample replaced them in the queue while the stage
    /// was busy, or the source lost them).
    Missed = 0,
    /// An input that does not describe itself correctly (a frame header
    /// that does not fit its payload, an unknown format).
    Invalid = 1,
    /// An input older than one already processed (sequence number not
    /// increasing), e.g. after an upstream restart until it catches up.
    OutOfOrder = 2,
    /// An output the stage could not publish (loan or send failed).
    SendFailed = 3,
    /// An input too old to act on (motion: a track state whose frame was
    /// captured longer ago than the fail-safe timeout).
    Stale = 4,
}

impl SkipReason {
    /// Number of reasons.
    pub const COUNT: usize = 5;
    /// All reasons in index order.
    pub const ALL: [SkipReason; SkipReason::COUNT] = [
        SkipReason::Missed,
        SkipReason::Invalid,
        SkipReason::OutOfOrder,
        SkipReason::SendFailed,
        SkipReason::Stale,
    ];

    /// Lower-case name for logs and status output.
    pub const fn name(self) -> &'static str {
        match self {
            SkipReason::Missed => "missed",
            SkipReason::Invalid => "invalid",
            SkipReason::OutOfOrder => "out_of_order",
            SkipReason::SendFailed => "send_failed",
            SkipReason::Stale => "stale",
        }
    }
}

/// Why the motion stage is in its safe state (jets off, legs neutral).
#[repr(u8)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum SafeReason {
    /// Not in the safe state.
    #[default]
    None = 0,
    /// No track state received yet since start.
    NoTrackYet = 1,
    /// No fresh track state within the configured timeout.
    StaleTrack = 2,
    /// The leg controller reports a leak.
    Leak = 3,
    /// The leg controller reports a fault.
    Fault = 4,
    /// The serial link to the leg controller is lost.
    LinkLost = 5,
    /// Stopping after a termination request.
    Shutdown = 6,
}

impl SafeReason {
    /// Lower-case name for logs and status output.
    pub const fn name(self) -> &'static str {
        match self {
            SafeReason::None => "none",
            SafeReason::NoTrackYet => "no_track_yet",
            SafeReason::StaleTrack => "stale_track",
            SafeReason::Leak => "leak",
            SafeReason::Fault => "fault",
            SafeReason::LinkLost => "link_lost",
            SafeReason::Shutdown => "shutdown",
        }
    }

    /// The reason for a code, `None` (the Rust option) for an unknown one.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(SafeReason::None),
            1 => Some(SafeReason::NoTrackYet),
            2 => Some(SafeReason::StaleTrack),
            3 => Some(SafeReason::Leak),
            4 => Some(SafeReason::Fault),
            5 => Some(SafeReason::LinkLost),
            6 => Some(SafeReason::Shutdown),
            _ => None,
        }
    }
}

/// A stage's liveness and counters, published every heartbeat interval
/// (default 200 ms) on `heartbeat/<stage>`.
///
/// Enumerations travel as their `u8` codes so a reader never has to trust a
/// byte to be a valid discriminant.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.Heartbeat.v1")]
pub struct Heartbeat {
    /// [`StageId`] code.
    pub stage: u8,
    /// [`StageState`] code.
    pub state: u8,
    /// Motion: [`SafeReason`] code (0 elsewhere).
    pub safe_reason: u8,
    /// Zero.
    pub reserved: u8,
    /// The stage's process id.
    pub pid: u32,
    /// Heartbeat counter, from 0.
    pub seq: u64,
    /// When this heartbeat was sent, `CLOCK_MONOTONIC` ns.
    pub timestamp_ns: u64,
    /// When the stage started, `CLOCK_MONOTONIC` ns.
    pub started_ns: u64,
    /// Inputs taken since start (frames from the source for capture).
    pub received: u64,
    /// Outputs published since start.
    pub published: u64,
    /// Inputs skipped since start, by [`SkipReason`].
    pub skipped: [u64; SkipReason::COUNT],
    /// Capture: times the source was lost and reopened. Motion: times the
    /// serial link was reopened.
    pub reconnects: u32,
    /// Outputs per second over the last heartbeat interval.
    pub rate_hz: f32,
    /// Sequence number of the frame of the last output (0 before any).
    pub last_seq: u64,
}

impl Heartbeat {
    /// The stage, if the code is known.
    pub fn stage_id(&self) -> Option<StageId> {
        StageId::from_code(self.stage)
    }

    /// The state, if the code is known.
    pub fn stage_state(&self) -> Option<StageState> {
        StageState::from_code(self.state)
    }
}

/// What the motion stage knows about the legs: the controller's last status
/// reply, the link, and the safe state. Published after every command
/// written to the port, on every status reply, on every change of the safe
/// state, and at least every heartbeat interval.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.LegStatus.v1")]
pub struct LegStatus {
    /// When this was published, `CLOCK_MONOTONIC` ns.
    pub timestamp_ns: u64,
    /// Whether the serial port is open and the controller answered recently.
    pub link_up: bool,
    /// Whether motion is in its safe state (jets off, legs neutral sent).
    pub safe: bool,
    /// [`SafeReason`] code (0 when not safe).
    pub safe_reason: u8,
    /// Leak sensor bits from the controller (0 = dry).
    pub leak: u8,
    /// Fault flags from the controller (see `wire::fault`).
    pub faults: u16,
    /// Zero.
    pub reserved: u16,
    /// Measured joint positions, rad: per leg [hip yaw, nozzle pitch].
    pub joints_rad: [[f32; 2]; LEG_COUNT],
    /// Battery voltage, volts (0 before the first status reply).
    pub battery_v: f32,
    /// Frames from the controller that failed their CRC, since start.
    pub crc_errors: u32,
    /// Other undecodable frames from the controller, since start.
    pub bad_frames: u32,
    /// Status replies received since start.
    pub status_replies: u32,
    /// Setpoint messages written to the serial port since start.
    pub commands_sent: u64,
    /// Frame sequence number of the last command written (0 before any).
    pub last_command_seq: u64,
    /// Capture time of that command's frame, `CLOCK_MONOTONIC` ns.
    pub last_command_capture_ns: u64,
    /// When that command was written to the serial port, `CLOCK_MONOTONIC` ns.
    pub last_command_write_ns: u64,
}

impl LegStatus {
    /// The safe-state reason, if the code is known.
    pub fn reason(&self) -> Option<SafeReason> {
        SafeReason::from_code(self.safe_reason)
    }
}

/// The simulator's truth for one frame (`sim_truth`): where the pipe really
/// is in the image (from the geometry, not from vision) and where the robot
/// is in the world. Angles and offsets follow `docs/CONVENTIONS.md`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.SimTruth.v1")]
pub struct SimTruth {
    /// The frame's sequence number on `sim_camera`.
    pub seq: u64,
    /// The frame's capture time, `CLOCK_MONOTONIC` ns (the key shared with
    /// its detection, track state and command).
    pub timestamp_ns: u64,
    /// Simulated time, seconds from the start of the run.
    pub sim_time_s: f64,
    /// Robot position, world frame, metres.
    pub robot_x_m: f64,
    /// Robot position, metres.
    pub robot_y_m: f64,
    /// Robot heading, degrees from +x.
    pub robot_heading_deg: f64,
    /// Signed distance to the pipe's centreline, metres (+ pipe to the right).
    pub cross_track_m: f64,
    /// The pipe's direction at the nearest point, degrees from +x.
    pub ideal_heading_deg: f64,
    /// True axis angle in the image, degrees (0 when not visible).
    pub angle_deg: f64,
    /// True axis offset in the image, pixels (0 when not visible).
    pub offset_px: f64,
    /// The pipe crosses the image's middle row.
    pub visible: bool,
    /// Zero.
    pub reserved: [u8; 7],
}

/// The payload of a topic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PayloadKind {
    /// A `[u8]` slice of up to the publisher's maximum length, with a
    /// [`FrameHeader`] user header.
    Frame,
    /// One fixed-size struct (named), no user header.
    Fixed {
        /// The struct's type name.
        type_name: &'static str,
        /// `size_of` the struct, bytes.
        size: usize,
    },
}

/// The bounds of one publish-subscribe topic (and of its event service).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicSpec {
    /// Name below the prefix (`frames`, ...; `heartbeat` stands for the four
    /// `heartbeat/<stage>` services, which share one spec).
    pub name: &'static str,
    /// Which stage publishes (`"every stage"` for heartbeats).
    pub publisher: &'static str,
    /// Which stages subscribe (observers not listed).
    pub subscribers: &'static [&'static str],
    /// Payload.
    pub payload: PayloadKind,
    /// Publishers at once.
    pub max_publishers: usize,
    /// Subscribers at once (the listed ones plus observers: bench, tests, status).
    pub max_subscribers: usize,
    /// Nodes that may open the service at once.
    pub max_nodes: usize,
    /// Queue length of each subscriber.
    pub queue: usize,
    /// Samples a subscriber may hold at once.
    pub borrowed: usize,
    /// Samples a late subscriber gets on connecting.
    pub history: usize,
    /// Samples the publisher may loan at once.
    pub publisher_loans: usize,
}

impl TopicSpec {
    /// Samples in each publisher's data segment, iceoryx2's rule:
    /// `max_subscribers × (queue + borrowed) + history + publisher_loans`.
    pub const fn samples_per_publisher(&self) -> usize {
        self.max_subscribers * (self.queue + self.borrowed) + self.history + self.publisher_loans
    }

    /// Payload bytes of one sample: the struct's size, or `frame_bytes` for
    /// the frame topic.
    pub const fn payload_bytes(&self, frame_bytes: usize) -> usize {
        match self.payload {
            PayloadKind::Frame => frame_bytes,
            PayloadKind::Fixed { size, .. } => size,
        }
    }

    /// Bytes of shared memory one publisher reserves for samples:
    /// samples × (iceoryx2's sample header + user header + payload), each
    /// part rounded up to 8 bytes. Control structures (queues, connection
    /// tables, the event service) are not counted; they are a few kB.
    pub fn reserved_bytes(&self, frame_bytes: usize) -> usize {
        let round = |n: usize| n.div_ceil(8) * 8;
        let iox_header = std::mem::size_of::<iceoryx2::service::header::publish_subscribe::Header>();
        let user_header = match self.payload {
            PayloadKind::Frame => std::mem::size_of::<FrameHeader>(),
            PayloadKind::Fixed { .. } => 0,
        };
        let chunk = round(iox_header) + round(user_header) + round(self.payload_bytes(frame_bytes));
        self.samples_per_publisher() * chunk
    }
}

const fn fixed<T>(type_name: &'static str) -> PayloadKind {
    PayloadKind::Fixed {
        type_name,
        size: std::mem::size_of::<T>(),
    }
}

/// `frames`: capture → vision. Vision takes the newest frame and holds it
/// (borrowed 1) while detecting; a frame published meanwhile waits in the
/// queue of 1 and a newer one replaces it. Two observers: the recorder and
/// the viewer (each slot costs 2 frame samples of shared memory).
pub const FRAMES: TopicSpec = TopicSpec {
    name: "frames",
    publisher: "capture",
    subscribers: &["vision"],
    payload: PayloadKind::Frame,
    max_publishers: 1,
    max_subscribers: 3,
    max_nodes: 6,
    queue: 1,
    borrowed: 1,
    history: 0,
    publisher_loans: 1,
};

/// `detections`: vision → tracker; every detection matters to the filter, so
/// a short queue absorbs scheduling jitter.
pub const DETECTIONS: TopicSpec = TopicSpec {
    name: "detections",
    publisher: "vision",
    subscribers: &["tracker"],
    payload: fixed::<Detection>("pipetrack.Detection.v2"),
    max_publishers: 1,
    max_subscribers: 4,
    max_nodes: 6,
    queue: 4,
    borrowed: 1,
    history: 0,
    publisher_loans: 1,
};

/// `hint`: tracker → vision, where to search next. Vision reads the newest
/// when a frame arrives (it does not wake on hints); history 1 gives a
/// restarted vision the current hint at once.
pub const HINT: TopicSpec = TopicSpec {
    name: "hint",
    publisher: "tracker",
    subscribers: &["vision"],
    payload: fixed::<SearchHint>("pipetrack.SearchHint.v1"),
    max_publishers: 1,
    max_subscribers: 2,
    max_nodes: 6,
    queue: 1,
    borrowed: 1,
    history: 1,
    publisher_loans: 1,
};

/// `track`: tracker → motion.
pub const TRACK: TopicSpec = TopicSpec {
    name: "track",
    publisher: "tracker",
    subscribers: &["motion"],
    payload: fixed::<TrackState>("pipetrack.TrackState.v1"),
    max_publishers: 1,
    max_subscribers: 4,
    max_nodes: 6,
    queue: 4,
    borrowed: 1,
    history: 0,
    publisher_loans: 1,
};

/// `commands`: motion → observers (simulator or bench, recorder, viewer,
/// tests): one per track state, what was sent to the legs.
pub const COMMANDS: TopicSpec = TopicSpec {
    name: "commands",
    publisher: "motion",
    subscribers: &[],
    payload: fixed::<MotionCommand>("pipetrack.MotionCommand.v1"),
    max_publishers: 1,
    max_subscribers: 4,
    max_nodes: 6,
    queue: 4,
    borrowed: 1,
    history: 0,
    publisher_loans: 1,
};

/// `legs`: motion → observers: link, leg controller status, safe state.
pub const LEGS: TopicSpec = TopicSpec {
    name: "legs",
    publisher: "motion",
    subscribers: &[],
    payload: fixed::<LegStatus>("pipetrack.LegStatus.v1"),
    max_publishers: 1,
    max_subscribers: 3,
    max_nodes: 6,
    queue: 4,
    borrowed: 1,
    history: 1,
    publisher_loans: 1,
};

/// `heartbeat/<stage>`: each stage → supervisor, `pipetrack status`, two
/// observers (recorder, viewer). History 1 lets `status` read the latest at
/// once.
pub const HEARTBEAT: TopicSpec = TopicSpec {
    name: "heartbeat",
    publisher: "every stage",
    subscribers: &["supervisor"],
    payload: fixed::<Heartbeat>("pipetrack.Heartbeat.v1"),
    max_publishers: 1,
    max_subscribers: 4,
    max_nodes: 6,
    queue: 2,
    borrowed: 1,
    history: 1,
    publisher_loans: 1,
};

/// `sim_camera`: the simulator → capture (its `simulator` source). The
/// bounds of [`FRAMES`] but one observer (no viewer reads it): the simulator
/// renders the next frame only after the last one's command came back
/// (lockstep) or at the camera's rate.
pub const SIM_CAMERA: TopicSpec = TopicSpec {
    name: "sim_camera",
    publisher: "simulator",
    subscribers: &["capture"],
    max_subscribers: 2,
    ..FRAMES
};

/// `sim_truth`: the simulator → observers (recorder, reports, tests): the
/// geometric truth of every simulated frame, keyed by its capture time.
/// The bounds of [`DETECTIONS`].
pub const SIM_TRUTH: TopicSpec = TopicSpec {
    name: "sim_truth",
    publisher: "simulator",
    subscribers: &[],
    payload: fixed::<SimTruth>("pipetrack.SimTruth.v1"),
    ..DETECTIONS
};

/// Every topic spec, in dataflow order (the simulator's last).
pub const ALL_TOPICS: [&TopicSpec; 9] = [
    &FRAMES,
    &DETECTIONS,
    &HINT,
    &TRACK,
    &COMMANDS,
    &LEGS,
    &HEARTBEAT,
    &SIM_CAMERA,
    &SIM_TRUTH,
];

/// Why a prefix is not usable.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PrefixError(pub String);

impl fmt::Display for PrefixError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PrefixError {}

/// Checks a service-name prefix: 1 to [`MAX_PREFIX_LEN`] bytes of ASCII
/// letters, digits, `_`, `-` and `.`.
pub fn check_prefix(prefix: &str) -> Result<(), PrefixError> {
    if prefix.is_empty() || prefix.len() > MAX_PREFIX_LEN {
        return Err(PrefixError(format!(
            "topic prefix must be 1 to {MAX_PREFIX_LEN} bytes, got {}",
            prefix.len()
        )));
    }
    if let Some(c) = prefix
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')))
    {
        return Err(PrefixError(format!(
            "topic prefix {prefix:?} contains {c:?}; use letters, digits, '_', '-', '.'"
        )));
    }
    Ok(())
}

/// The full service name of `spec` under `prefix`: `<prefix>/<name>`.
/// Not for [`HEARTBEAT`]; see [`heartbeat_service_name`].
pub fn service_name(prefix: &str, spec: &TopicSpec) -> String {
    format!("{prefix}/{}", spec.name)
}

/// The heartbeat service of `stage` under `prefix`: `<prefix>/heartbeat/<stage>`.
pub fn heartbeat_service_name(prefix: &str, stage: StageId) -> String {
    format!("{prefix}/{}/{}", HEARTBEAT.name, stage.name())
}

/// The iceoryx2 node name of `stage` under `prefix`: `<prefix>/<stage>`
/// (what `pipetrack status` looks for among the live and dead nodes).
pub fn node_name(prefix: &str, stage: &str) -> String {
    format!("{prefix}/{stage}")
}

/// One line per topic: name, payload size, samples per publisher and the
/// reserved bytes, for a frame payload of `frame_bytes` (the table in
/// `deploy/README.md` is this output for 640×480 RGB8); the total counts
/// the robot's topics, the simulator's follow it.
pub fn memory_table(frame_bytes: usize) -> String {
    let mut s = String::from("topic        payload_B  samples  reserved_B  (per publisher)\n");
    let mut total = 0;
    for t in ALL_TOPICS.iter().filter(|t| t.publisher != "simulator") {
        let publishers = if t.name == HEARTBEAT.name {
            StageId::ALL.len()
        } else {
            1
        };
        let bytes = t.reserved_bytes(frame_bytes);
        total += bytes * publishers;
        s.push_str(&format!(
            "{:<12} {:>9} {:>8} {:>11}{}\n",
            t.name,
            t.payload_bytes(frame_bytes),
            t.samples_per_publisher(),
            bytes,
            if publishers > 1 {
                format!("  ×{publishers} stages")
            } else {
                String::new()
            }
        ));
    }
    s.push_str(&format!("total reserved: {total} bytes\n"));
    for t in ALL_TOPICS.iter().filter(|t| t.publisher == "simulator") {
        s.push_str(&format!(
            "{:<12} {:>9} {:>8} {:>11}  (simulation only)\n",
            t.name,
            t.payload_bytes(frame_bytes),
            t.samples_per_publisher(),
            t.reserved_bytes(frame_bytes),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_round_trips_and_checks_its_payload() {
        let meta = FrameMeta {
            seq: 9,
            timestamp_ns: 123,
            width: 4,
            height: 3,
            stride: 13,
            format: PixelFormat::Rgb8,
        };
        let h = FrameHeader::from_meta(&meta);
        assert_eq!(h.meta(13 * 2 + 12).unwrap(), meta);
        assert!(matches!(
            h.meta(13 * 2 + 11),
            Err(HeaderError::Frame(FrameError::TooShort { .. }))
        ));
        let bad = FrameHeader { format: 7, ..h };
        assert_eq!(bad.meta(100), Err(HeaderError::Format(7)));
        let narrow = FrameHeader { stride: 11, ..h };
        assert!(matches!(
            narrow.meta(100),
            Err(HeaderError::Frame(FrameError::StrideTooSmall { .. }))
        ));
    }

    #[test]
    fn sample_counts_follow_iceoryx2s_rule() {
        // 3 subscribers × (queue 1 + borrowed 1) + history 0 + loans 1.
        assert_eq!(FRAMES.samples_per_publisher(), 7);
        assert_eq!(HEARTBEAT.samples_per_publisher(), 4 * 3 + 1 + 1);
        let frame = FRAMES.reserved_bytes(DEFAULT_FRAME_BYTES);
        assert!(
            (7 * DEFAULT_FRAME_BYTES..7 * (DEFAULT_FRAME_BYTES + 256)).contains(&frame),
            "{frame}"
        );
        assert_eq!(SIM_CAMERA.samples_per_publisher(), 5);
        // Every non-frame topic stays small.
        for t in ALL_TOPICS.iter().filter(|t| t.payload != PayloadKind::Frame) {
            assert!(t.reserved_bytes(DEFAULT_FRAME_BYTES) < 8 * 1024, "{}", t.name);
        }
    }

    #[test]
    fn topics_memory_table() {
        let table = memory_table(DEFAULT_FRAME_BYTES);
        println!("{table}");
        assert_eq!(table.lines().count(), ALL_TOPICS.len() + 2);
        assert!(table.lines().last().unwrap().ends_with("(simulation only)"));
    }

    #[test]
    fn names_and_prefixes() {
        assert_eq!(service_name("p", &TRACK), "p/track");
        assert_eq!(heartbeat_service_name("p", StageId::Vision), "p/heartbeat/vision");
        assert!(check_prefix("pipetrack").is_ok());
        assert!(check_prefix("t-1.x_2").is_ok());
        assert!(check_prefix("").is_err());
        assert!(check_prefix("a/b").is_err());
        assert!(check_prefix(&"x".repeat(MAX_PREFIX_LEN + 1)).is_err());
        for s in StageId::ALL {
            assert_eq!(StageId::from_name(s.name()), Some(s));
            assert_eq!(StageId::from_code(s as u8), Some(s));
        }
        for r in 0..7 {
            assert_eq!(SafeReason::from_code(r).map(|r| r as u8), Some(r));
        }
        assert_eq!(SafeReason::from_code(7), None);
    }

    #[test]
    fn fixed_payload_sizes_are_the_structs() {
        for (spec, size) in [
            (&DETECTIONS, std::mem::size_of::<Detection>()),
            (&TRACK, std::mem::size_of::<TrackState>()),
            (&HEARTBEAT, std::mem::size_of::<Heartbeat>()),
            (&LEGS, std::mem::size_of::<LegStatus>()),
            (&SIM_TRUTH, std::mem::size_of::<SimTruth>()),
        ] {
            assert_eq!(spec.payload_bytes(0), size, "{}", spec.name);
        }
        // The type names the services are keyed on are the structs' own.
        // SAFETY: type_name only returns a static string.
        unsafe {
            assert_eq!(<Detection as ZeroCopySend>::type_name(), "pipetrack.Detection.v2");
            assert_eq!(<FrameHeader as ZeroCopySend>::type_name(), "pipetrack.FrameHeader.v1");
        }
    }
}
