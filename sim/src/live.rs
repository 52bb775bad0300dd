//! The closed loop with the real stage processes (`pipetrack sim`): the
//! simulator is the world, the camera and the leg controller; capture,
//! vision, tracker and motion are the same `pipetrack-<stage>` binaries that
//! run on the robot, supervised by a [`Fleet`] (a stage that dies is
//! restarted as on the robot).
//!
//! ```text
//!  simulator ──sim_camera──▶ capture ──frames──▶ vision ──▶ tracker ──▶ motion
//!   ▲  │ (renders frame k at the robot's pose)                           │ serial
//!   │  └──sim_truth──▶ observers                                         ▼
//!   └──────────── setpoints ◀── fake leg controller (pseudo terminal) ◀──┘
//! ```
//!
//! # One frame
//! 1. The robot's dynamics are integrated to t = k / fps; the run completes
//!    at the pipe's far end or stops at the duration (as in [`crate::run`]).
//! 2. The camera renders frame k; it is published on `sim_camera` with
//!    sequence k and its capture time, and its truth on `sim_truth`.
//! 3. The simulator collects the frame's detection, track state and motion
//!    command (all carry the capture time) from `detections`, `track` and
//!    `commands`; the command's setpoints reach the robot through the fake
//!    leg controller: whatever setpoints it decoded last act on the robot
//!    (after the robot's actuator delay); none while the fake controller is
//!    in its own fail-safe.
//!
//! # Pacing
//! - [`Pacing::Fast`] (lockstep): frame k+1 is rendered only once frame k's
//!   command has come back through the serial port, so a run does not
//!   depend on the machine's speed and is reproducible from the scenario's
//!   seed. Capture times are *simulated* time on the `CLOCK_MONOTONIC`
//!   axis (start + t), so the tracker and the controller see the camera's
//!   exact frame interval; since that clock runs ahead of or behind the
//!   wall clock, motion's staleness check (`motion.link.track_timeout_ms`)
//!   is set to 1 h and the fake leg controller's own fail-safe timeout
//!   (250 ms on the robot) to 60 s; lockstep itself guarantees freshness.
//!   The setpoints act at t + [`LiveOptions::processing_latency_s`]
//!   (simulated time, as in the in-process loop), once the fake controller
//!   has decoded them (waited for up to [`SETPOINT_WAIT`]; a wait that runs
//!   out is counted in [`LiveStats::setpoint_waits_timed_out`]). A frame
//!   whose command does not come back within [`LiveOptions::frame_timeout`]
//!   (a stage restarting) is counted in
//!   [`LiveStats::frames_without_command`] and the world moves on.
//! - Both pacings: the first frame is rendered once the stages are up *and*
//!   motion reports its leg link up (the fake controller's first status
//!   answer). Before that answer motion holds the legs in its safe state,
//!   so without the wait the first frames' setpoints would depend on how
//!   soon it came (measured: seabed seed 8 ended 166.2 or 15.5 cm
//!   cross-track RMS depending on whether the answer came before frame 0
//!   or at frame 2).
//! - [`Pacing::Realtime`]: frames at the camera's rate on the wall clock,
//!   capture time = render time, every timeout as on the robot; setpoints
//!   act from the moment the fake controller decoded them.
//!
//! Every run gets a fresh topic prefix (`pipetrack-sim-<pid>-<n>`), so a run
//! never meets a running `pipetrack up`, another run or a test. The stages'
//! configuration is written to `<work_dir>/sim.toml` (their logs to
//! `<work_dir>/logs/`) and shows exactly what they ran with. With
//! [`LiveOptions::record`] the run is recorded by `pipetrack record`, a
//! separate process on the same topics, started before the first frame;
//! with [`LiveOptions::view`] it is shown live on a web page by `pipetrack
//! view`, started and stopped the same way.

use std::collections::VecDeque;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use pipetrack_common::iceoryx2::prelude::*;
use pipetrack_common::ipc::{monotonic_ns, open_node, FrameOutlet, Inlet, Ipc, Outlet};
use pipetrack_common::stage::TopicsConfig;
use pipetrack_common::topics::{
    node_name, FrameHeader, LegStatus, SimTruth, COMMANDS, DETECTIONS, LEGS, SIM_CAMERA, SIM_TRUTH, TRACK,
};
use pipetrack_common::track::LEG_COUNT;
use pipetrack_common::{Detection, LegSetpoint, MotionCommand, MotionMode, PixelFormat, TrackState, TrackStatus};
use pipetrack_fakelegs::FakeLegsConfig;
use pipetrack_supervisor::{Fleet, SupervisorConfig};
use serde::Serialize;

use crate::camera::{ImageTruth, SimCamera};
use crate::robot::{Robot, RobotState};
use crate::run::{default_motion, start_state, track_errors, walls, world_frame, FrameOutcome, RunReport, Scorer};
use crate::scenario::Scenario;
use crate::world::World;

/// How the simulator paces frames (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Pacing {
    /// Lockstep: the next frame once the last one's command is back.
    #[default]
    Fast,
    /// The camera's rate on the wall clock.
    Realtime,
}

/// How to run a scenario with the stage processes.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// Overrides the scenario's `duration_s`.
    pub duration_s: Option<f64>,
    /// Lockstep or real time.
    pub pacing: Pacing,
    /// Directory of the `pipetrack-<stage>` binaries; `None`: beside the
    /// running executable.
    pub bin_dir: Option<PathBuf>,
    /// Where the stages' configuration (`sim.toml`) and logs (`logs/`) go;
    /// one run at a time per directory.
    pub work_dir: PathBuf,
    /// The detector (`robust` or `paper`).
    pub method: String,
    /// Lockstep: how long to wait for a frame's command. Default 3 s.
    pub frame_timeout: Duration,
    /// How long the stages may take to come up. Default 30 s.
    pub startup_timeout: Duration,
    /// Lockstep: simulated time from a frame's capture to its setpoints
    /// acting (before the robot's own actuator delay), seconds. Default 0.01.
    pub processing_latency_s: f64,
    /// Keep the per-frame trace (for plots). Default true.
    pub keep_trace: bool,
    /// Record the run to this MCAP file with `pipetrack record` (a separate
    /// process, started before the first frame, stopped with SIGTERM after
    /// the last). Default none.
    pub record: Option<PathBuf>,
    /// Record the frames' exact pixels (`pipetrack record --raw`) instead of
    /// JPEG. Default false.
    pub record_raw: bool,
    /// Serve the live web page on this address (`HOST:PORT`) with `pipetrack
    /// view` (a separate process, started before the first frame, stopped
    /// with SIGTERM after the last). Default none.
    pub view: Option<String>,
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions {
            duration_s: None,
            pacing: Pacing::Fast,
            bin_dir: None,
            work_dir: std::env::temp_dir().join(format!("pipetrack-sim-{}", std::process::id())),
            method: "robust".into(),
            frame_timeout: Duration::from_secs(3),
            startup_timeout: Duration::from_secs(30),
            processing_latency_s: 0.01,
            keep_trace: true,
            record: None,
            record_raw: false,
            view: None,
        }
    }
}

/// What the multi-process run adds to the [`RunReport`].
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LiveStats {
    /// `fast` or `realtime`.
    pub pacing: Pacing,
    /// Frames rendered and published.
    pub frames_published: u64,
    /// Frames whose command never came back (lockstep: within the frame
    /// timeout; real time: before a later frame's).
    pub frames_without_command: u64,
    /// Stage restarts by the supervisor during the run.
    pub stage_restarts: u32,
    /// Setpoints frames the fake leg controller decoded.
    pub setpoints_received: u64,
    /// Lockstep frames whose command came back but whose setpoints the fake
    /// controller had not decoded within [`SETPOINT_WAIT`] (the robot then
    /// acted on the previous ones); 0 in a reproducible run.
    pub setpoint_waits_timed_out: u64,
    /// Frames the fake leg controller could not decode.
    pub leg_link_bad_frames: u64,
    /// Median time from a frame's publication to its command on
    /// `commands`, wall-clock milliseconds.
    pub loop_ms_p50: f64,
    /// 99th percentile of the same.
    pub loop_ms_p99: f64,
    /// The run was stopped by a termination request (Ctrl-C, SIGTERM)
    /// before its end; the figures cover the frames so far.
    pub interrupted: bool,
}

/// A multi-process run's report: the figures and the run's own counters.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LiveReport {
    /// The figures (module docs of [`crate::run`]).
    #[serde(flatten)]
    pub run: RunReport,
    /// The processes' side.
    #[serde(flatten)]
    pub live: LiveStats,
}

impl LiveReport {
    /// The report as one JSON object (every field but the trace).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a report always serialises")
    }
}

/// The stages' configuration for a run of `sc`: a fresh topic prefix, the
/// simulator as capture's source, the scenario's camera, the controller of
/// [`default_motion`], the fake controller's port. Returned as TOML text.
///
/// Errors: a setting does not serialise (not expected).
pub fn stage_config(sc: &Scenario, prefix: &str, port: &str, opts: &LiveOptions) -> Result<String, String> {
    use toml::{Table, Value};
    fn table_of<T: Serialize>(v: &T) -> Result<Value, String> {
        Value::try_from(v).map_err(|e| e.to_string())
    }
    let model = sc.camera_model();
    let mut t = Table::new();
    let mut topics = Table::new();
    topics.insert("prefix".into(), Value::from(prefix));
    topics.insert("heartbeat_ms".into(), Value::from(200));
    t.insert("topics".into(), Value::Table(topics));

    let mut capture = Table::new();
    capture.insert("source".into(), Value::from("simulator"));
    capture.insert("fps".into(), Value::from(sc.fps));
    let mut simcam = Table::new();
    simcam.insert("width".into(), Value::from(model.width as i64));
    simcam.insert("height".into(), Value::from(model.height as i64));
    capture.insert("simulator".into(), Value::Table(simcam));
    t.insert("capture".into(), Value::Table(capture));

    let mut vision = Table::new();
    vision.insert("method".into(), Value::from(opts.method.as_str()));
    t.insert("vision".into(), Value::Table(vision));
    t.insert("camera".into(), table_of(&model)?);

    let mut motion = match table_of(&default_motion(sc))? {
        Value::Table(m) => m,
        _ => return Err("the motion settings are not a table".into()),
    };
    let mut link = Table::new();
    link.insert("port".into(), Value::from(port));
    if opts.pacing == Pacing::Fast {
        // Simulated capture times run off the wall clock (module docs).
        link.insert("track_timeout_ms".into(), Value::from(LOCKSTEP_TRACK_TIMEOUT_MS as i64));
    }
    motion.insert("link".into(), Value::Table(link));
    t.insert("motion".into(), Value::Table(motion));
    Ok(format!(
        "# Written by `pipetrack sim` for scenario {:?}: what the stages ran with.\n{}",
        sc.name,
        toml::to_string(&t).map_err(|e| e.to_string())?
    ))
}

/// A frame on its way through the stages.
struct Pending {
    stamp: u64,
    published: Instant,
    t: f64,
    pose: RobotState,
    truth: ImageTruth,
}

/// The simulator's subscriptions to what the stages publish.
struct Observers {
    dets: Inlet<Detection>,
    tracks: Inlet<TrackState>,
    cmds: Inlet<MotionCommand>,
}

/// The frames published and not yet scored, and what came back for them.
struct InFlight {
    pending: VecDeque<Pending>,
    dets: VecDeque<Detection>,
    tracks: VecDeque<TrackState>,
    /// Publication → command, wall-clock ms, per answered frame.
    loop_ms: Vec<f64>,
    /// The last frame's outcome (for frames that got no command).
    last: FrameOutcome,
}

impl Default for InFlight {
    fn default() -> Self {
        InFlight {
            pending: VecDeque::new(),
            dets: VecDeque::new(),
            tracks: VecDeque::new(),
            loop_ms: Vec::new(),
            last: FrameOutcome {
                found: false,
                angle_deg: 0.0,
                offset_px: 0.0,
                status: TrackStatus::Lost,
                mode: MotionMode::Stop,
            },
        }
    }
}

impl InFlight {
    /// Takes everything queued on the three topics and scores the pending
    /// frames the commands answer; returns whether one answered the frame
    /// captured at `stamp`.
    fn collect(
        &mut self,
        obs: &Observers,
        world: &World,
        score: &mut Scorer,
        stats: &mut LiveStats,
        stamp: u64,
    ) -> bool {
        while let Ok(Some(d)) = obs.dets.receive() {
            self.dets.push_back(d);
        }
        while let Ok(Some(t)) = obs.tracks.receive() {
            self.tracks.push_back(t);
        }
        let mut answered = false;
        while let Ok(Some(cmd)) = obs.cmds.receive() {
            answered |= cmd.timestamp_ns == stamp;
            self.settle(&cmd, world, score, stats);
        }
        answered
    }

    /// Scores the pending frames up to the one `cmd` answers (older ones
    /// got no command: scored with the last outcome).
    fn settle(&mut self, cmd: &MotionCommand, world: &World, score: &mut Scorer, stats: &mut LiveStats) {
        while let Some(p) = self.pending.front() {
            if p.stamp > cmd.timestamp_ns {
                break;
            }
            let p = self.pending.pop_front().expect("front exists");
            if p.stamp < cmd.timestamp_ns {
                stats.frames_without_command += 1;
                score.frame(world, p.t, &p.pose, &p.truth, &self.last);
                continue;
            }
            while self.dets.front().is_some_and(|d| d.timestamp_ns < p.stamp) {
                self.dets.pop_front();
            }
            while self.tracks.front().is_some_and(|t| t.timestamp_ns < p.stamp) {
                self.tracks.pop_front();
            }
            let det = self.dets.front().filter(|d| d.timestamp_ns == p.stamp);
            let status = self
                .tracks
                .front()
                .filter(|t| t.timestamp_ns == p.stamp)
                .map_or(self.last.status, |t| t.status);
            self.last = FrameOutcome {
                found: det.is_some_and(|d| d.found),
                angle_deg: det.map_or(0.0, |d| d.angle_deg as f64),
                offset_px: det.map_or(0.0, |d| d.offset_px as f64),
                status,
                mode: cmd.mode,
            };
            self.loop_ms.push(p.published.elapsed().as_secs_f64() * 1e3);
            score.frame(world, p.t, &p.pose, &p.truth, &self.last);
        }
    }

    /// Scores every pending frame as unanswered.
    fn abandon(&mut self, world: &World, score: &mut Scorer, stats: &mut LiveStats) {
        while let Some(p) = self.pending.pop_front() {
            stats.frames_without_command += 1;
            score.frame(world, p.t, &p.pose, &p.truth, &self.last);
        }
    }
}

/// Motion's `track_timeout_ms` in lockstep: 1 h, beyond how far the
/// simulated capture times can fall behind the wall clock in any run (on a
/// loaded machine lockstep runs slower than real time; with 60 s, seabed
/// seed 8 fell that far behind after about three minutes under load, and
/// motion then refused every track as stale).
const LOCKSTEP_TRACK_TIMEOUT_MS: u64 = 3_600_000;

/// The fake leg controller's own fail-safe timeout in lockstep, ms
/// (lockstep guarantees fresh setpoints; a frame's wall time does not).
const LOCKSTEP_FAILSAFE_MS: u64 = 60_000;

/// How long lockstep waits for the fake controller to decode a frame's
/// setpoints once its command is back.
pub const SETPOINT_WAIT: Duration = Duration::from_secs(2);

/// Waits until motion reports its leg link up (the fake controller has
/// answered with a status), so that the first frames' setpoints do not
/// depend on how soon that first answer came on the wall clock: before it,
/// motion holds the legs in its safe state. Errors on `up_by` or an
/// interruption, naming the stages' state and logs.
fn wait_for_leg_link(
    node: &Node<Ipc>,
    topics: &TopicsConfig,
    fleet: &mut Fleet,
    up_by: Instant,
    log: &mut dyn Write,
    log_dir: &std::path::Path,
) -> Result<(), String> {
    let status = Inlet::<LegStatus>::create(node, &topics.service(&LEGS), &LEGS).map_err(|e| e.to_string())?;
    loop {
        fleet.poll(log);
        while let Ok(Some(s)) = status.receive() {
            if s.link_up {
                return Ok(());
            }
        }
        if node.wait(Duration::from_millis(10)).is_err() {
            return Err(format!(
                "interrupted while waiting for motion's leg link; the stages' logs are in {}",
                log_dir.display()
            ));
        }
        if Instant::now() >= up_by {
            return Err(format!(
                "motion's leg link did not come up before the start-up timeout ({}); the stages' logs are in {}",
                fleet.status_line(),
                log_dir.display()
            ));
        }
    }
}

/// The fake controller's setpoints as the robot's legs, with its fail-safe.
fn legs_of(legs: &pipetrack_fakelegs::FakeLegs) -> Option<(Instant, [LegSetpoint; LEG_COUNT])> {
    let last = legs.log().last()?;
    let mut sp = last.setpoints.legs;
    if legs.failsafe() {
        for l in sp.iter_mut() {
            l.thrust_n = 0.0;
        }
    }
    Some((last.at, sp))
}

/// Starts `pipetrack record` (beside the stage binaries) on the run's
/// topics and waits until it has subscribed (its first stdout line).
fn start_recorder(
    sup: &SupervisorConfig,
    config: &std::path::Path,
    out: &std::path::Path,
    raw: bool,
) -> Result<Child, String> {
    let mut args = vec![
        "record".into(),
        "--config".into(),
        config.as_os_str().to_owned(),
        "--out".into(),
        out.as_os_str().to_owned(),
    ];
    if raw {
        args.push("--raw".into());
    }
    start_observer(sup, &args, "pipetrack record: recording", "recorder").map(|(child, _)| child)
}

/// Starts `pipetrack view` on the run's topics, serving on `bind`, and waits
/// until it serves (its first stdout line, which is also shown on `log`).
fn start_viewer(
    sup: &SupervisorConfig,
    config: &std::path::Path,
    bind: &str,
    log: &mut dyn Write,
) -> Result<Child, String> {
    let args = [
        "view".into(),
        "--config".into(),
        config.as_os_str().to_owned(),
        "--bind".into(),
        bind.into(),
    ];
    let (child, line) = start_observer(sup, &args, "pipetrack view: serving", "viewer")?;
    let _ = writeln!(
        log,
        "pipetrack sim: {}",
        line.trim_end().trim_start_matches("pipetrack ")
    );
    Ok(child)
}

/// Starts `pipetrack ARGS` (beside the stage binaries) and waits until its
/// first stdout line, which must start with `ready`; returns the child and
/// that line. The child gets SIGTERM when this process dies.
fn start_observer(
    sup: &SupervisorConfig,
    args: &[std::ffi::OsString],
    ready: &str,
    what: &str,
) -> Result<(Child, String), String> {
    use std::io::BufRead;
    use std::os::unix::process::CommandExt;
    let bin = sup.bin_dir()?.join("pipetrack");
    let mut cmd = Command::new(&bin);
    cmd.args(args).stdin(Stdio::null()).stdout(Stdio::piped());
    // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            // Stop with the simulator, whatever kills it.
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd
        .spawn()
        .map_err(|e| format!("cannot start the {what} {}: {e}", bin.display()))?;
    let stdout = child.stdout.take().expect("piped");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = std::io::BufReader::new(stdout).read_line(&mut line);
        let _ = tx.send(line);
    });
    match rx.recv_timeout(Duration::from_secs(20)) {
        Ok(line) if line.starts_with(ready) => Ok((child, line)),
        other => {
            let _ = child.kill();
            let _ = child.wait();
            Err(format!("the {what} did not start ({other:?})"))
        }
    }
}

/// Stops the recorder (or the viewer) with SIGTERM so that it writes the
/// file's summary; SIGKILL after 20 s.
fn stop_observer(mut child: Child, what: &str, log: &mut dyn Write) {
    // SAFETY: kill has no memory-safety preconditions; the pid is our child's.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
    }
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        match child.try_wait() {
            Ok(Some(status)) if status.success() => return,
            Ok(Some(status)) => {
                let _ = writeln!(log, "pipetrack sim: the {what} exited with {status}");
                return;
            }
            Ok(None) if Instant::now() < until => std::thread::sleep(Duration::from_millis(10)),
            _ => {
                let _ = writeln!(log, "pipetrack sim: the {what} did not stop; killed");
                let _ = child.kill();
                let _ = child.wait();
                return;
            }
        }
    }
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i]
}

/// Runs `sc` with the four stage processes (module docs). Progress goes to
/// `progress(t, duration)` once per frame; stage restarts are reported on `log`.
///
/// Errors: the work directory cannot be written, a stage binary is missing
/// or rejects its configuration, the fake controller or an iceoryx2 port
/// cannot be created, the stages do not come up within the startup timeout,
/// or an invalid camera or physics setting.
pub fn run_live(
    sc: &Scenario,
    opts: &LiveOptions,
    log: &mut dyn Write,
    progress: &mut dyn FnMut(f64, f64),
) -> Result<LiveReport, String> {
    set_log_level(LogLevel::Error);
    let started = Instant::now();
    let world = World::from_scenario(sc);
    let model = sc.camera_model();
    let mut camera = SimCamera::new(&world, model).map_err(|e| e.to_string())?;
    let mut robot = Robot::new(sc.physics.clone(), start_state(sc), walls(sc)).map_err(|e| e.to_string())?;
    let duration = opts.duration_s.unwrap_or(sc.duration_s);
    let dt = 1.0 / sc.fps;

    // The fake leg controller, then the stages' configuration with its port.
    let legs_cfg = match opts.pacing {
        // Lockstep: a frame may take longer than the controller's 250 ms on
        // the wall clock (a loaded machine); its fail-safe would then cut
        // the jets for a frame depending on the machine's speed.
        Pacing::Fast => FakeLegsConfig {
            failsafe_timeout_ms: LOCKSTEP_FAILSAFE_MS,
            ..FakeLegsConfig::default()
        },
        Pacing::Realtime => FakeLegsConfig::default(),
    };
    let (legs, port) = pipetrack_fakelegs::spawn_on_pty(legs_cfg).map_err(|e| e.to_string())?;
    static RUNS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let run_no = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let prefix = format!("pipetrack-sim-{}-{run_no}", std::process::id());
    std::fs::create_dir_all(&opts.work_dir).map_err(|e| format!("cannot create {}: {e}", opts.work_dir.display()))?;
    let config_path = opts.work_dir.join("sim.toml");
    let config_text = stage_config(sc, &prefix, &port, opts)?;
    std::fs::write(&config_path, &config_text).map_err(|e| format!("cannot write {}: {e}", config_path.display()))?;
    let topics = TopicsConfig {
        prefix: prefix.clone(),
        ..TopicsConfig::default()
    };
    let (node, _) = open_node(&node_name(&prefix, "simulator"), None).map_err(|e| e.to_string())?;
    let sup = SupervisorConfig {
        bin_dir: opts.bin_dir.clone().unwrap_or_default(),
        log_dir: opts.work_dir.join("logs"),
        show_every_ms: 0,
        fake_legs: false,
        stop_timeout_ms: 2000,
        ..SupervisorConfig::default()
    };
    sup.validate()?;

    let e = |e: pipetrack_common::ipc::IpcError| e.to_string();
    let frame_bytes = model.width as usize * model.height as usize * PixelFormat::Rgb8.bytes_per_pixel();
    let frames_out = FrameOutlet::create(&node, &topics.service(&SIM_CAMERA), &SIM_CAMERA, frame_bytes).map_err(e)?;
    let truth_out = Outlet::<SimTruth>::create(&node, &topics.service(&SIM_TRUTH), &SIM_TRUTH).map_err(e)?;
    let obs = Observers {
        dets: Inlet::create(&node, &topics.service(&DETECTIONS), &DETECTIONS).map_err(e)?,
        tracks: Inlet::create(&node, &topics.service(&TRACK), &TRACK).map_err(e)?,
        cmds: Inlet::create(&node, &topics.service(&COMMANDS), &COMMANDS).map_err(e)?,
    };

    let mut fleet = Fleet::new(&node, &topics, &sup, Some(config_path.clone()), |_| Vec::new())?;
    let up_by = Instant::now() + opts.startup_timeout;
    loop {
        fleet.poll(log);
        if fleet.all_up() {
            break;
        }
        if node.wait(Duration::from_millis(10)).is_err() {
            return Err(format!(
                "interrupted while the stages came up ({}); their logs are in {}",
                fleet.status_line(),
                sup.log_dir.display()
            ));
        }
        if Instant::now() >= up_by {
            return Err(format!(
                "the stages did not come up within {:.0} s ({}); their logs are in {}",
                opts.startup_timeout.as_secs_f64(),
                fleet.status_line(),
                sup.log_dir.display()
            ));
        }
    }
    wait_for_leg_link(&node, &topics, &mut fleet, up_by, log, &sup.log_dir)?;
    let restarts_at_start = fleet.restarts();
    let mut recorder = match &opts.record {
        Some(out) => Some(start_recorder(&sup, &config_path, out, opts.record_raw)?),
        None => None,
    };
    let mut viewer = match &opts.view {
        Some(bind) => match start_viewer(&sup, &config_path, bind, log) {
            Ok(child) => Some(child),
            Err(e) => {
                if let Some(rec) = recorder.take() {
                    stop_observer(rec, "recorder", log);
                }
                return Err(e);
            }
        },
        None => None,
    };

    let mut score = Scorer::new(sc, &world, robot.state(), opts.keep_trace);
    let mut stats = LiveStats {
        pacing: opts.pacing,
        ..LiveStats::default()
    };
    let mut flight = InFlight::default();
    let mut last_legs_at: Option<Instant> = None;
    let wall0 = Instant::now();
    let t0_ns = monotonic_ns();
    let mut completed = false;
    let mut interrupted = false;

    for k in 0u64.. {
        let t = k as f64 * dt;
        if t > duration + 1e-9 {
            score.at(&world, robot.state(), duration);
            break;
        }
        if opts.pacing == Pacing::Realtime {
            // Sleep to the frame's slot, collecting what comes back (so the
            // loop time is measured to within 2 ms) and applying setpoints
            // as they arrive.
            let due = wall0 + Duration::from_secs_f64(t);
            while Instant::now() < due {
                std::thread::sleep(
                    due.saturating_duration_since(Instant::now())
                        .min(Duration::from_millis(2)),
                );
                flight.collect(&obs, &world, &mut score, &mut stats, 0);
                if let Some((at, sp)) = legs.with(|l| legs_of(l)) {
                    if last_legs_at != Some(at) {
                        last_legs_at = Some(at);
                        robot.command(sp, at.saturating_duration_since(wall0).as_secs_f64());
                    }
                }
            }
        }
        let Some((pose, truth)) = world_frame(&world, &mut robot, &mut camera, &mut score, t, k) else {
            completed = true;
            break;
        };
        let stamp = match opts.pacing {
            Pacing::Fast => t0_ns + (t * 1e9).round() as u64,
            Pacing::Realtime => monotonic_ns(),
        };
        let header = FrameHeader::from_meta(&pipetrack_common::FrameMeta {
            seq: k,
            timestamp_ns: stamp,
            ..camera.frame().meta
        });
        let data = &camera.frame().data;
        // Counted before the frame leaves: on a loaded machine the whole
        // pipeline can answer before this thread runs again.
        let before = legs.with(|l| l.counters().setpoints_received);
        frames_out
            .publish(header, |buf: &mut [u8]| -> Result<(), ()> {
                buf.copy_from_slice(&data[..buf.len()]);
                Ok(())
            })
            .map_err(e)?
            .map_err(|_| "cannot fill a frame sample".to_string())?;
        stats.frames_published += 1;
        let (ct, ideal) = track_errors(&world, &pose);
        let _ = truth_out.send(&SimTruth {
            seq: k,
            timestamp_ns: stamp,
            sim_time_s: t,
            robot_x_m: pose.x,
            robot_y_m: pose.y,
            robot_heading_deg: pose.heading_rad.to_degrees(),
            cross_track_m: ct,
            ideal_heading_deg: ideal,
            angle_deg: truth.angle_deg,
            offset_px: truth.offset_px,
            visible: truth.visible,
            reserved: [0; 7],
        });
        flight.pending.push_back(Pending {
            stamp,
            published: Instant::now(),
            t,
            pose,
            truth,
        });
        progress(t, duration);

        // Collect what came back; in lockstep, until this frame's command.
        let wait_until = Instant::now() + opts.frame_timeout;
        loop {
            fleet.poll(log);
            let answered = flight.collect(&obs, &world, &mut score, &mut stats, stamp);
            if opts.pacing == Pacing::Realtime {
                break;
            }
            if answered {
                // The setpoints were written before the command was
                // published; give the fake controller's thread a moment to
                // decode them.
                let until = Instant::now() + SETPOINT_WAIT;
                while legs.with(|l| l.counters().setpoints_received) == before && Instant::now() < until {
                    std::thread::sleep(Duration::from_micros(200));
                }
                if legs.with(|l| l.counters().setpoints_received) == before {
                    stats.setpoint_waits_timed_out += 1;
                }
                if let Some((_, sp)) = legs.with(|l| legs_of(l)) {
                    robot.command(sp, t + opts.processing_latency_s);
                }
                break;
            }
            if Instant::now() >= wait_until {
                // Lost in a restarting stage: score it with the last outcome.
                flight.abandon(&world, &mut score, &mut stats);
                break;
            }
            if node.wait(Duration::ZERO).is_err() {
                interrupted = true;
                break;
            }
            let _ = obs.cmds.listener().timed_wait(|_| {}, Duration::from_millis(2));
        }
        if interrupted {
            break;
        }
    }
    // Frames still in flight at the end.
    let settle_until = Instant::now() + Duration::from_millis(500);
    while !flight.pending.is_empty() && Instant::now() < settle_until {
        flight.collect(&obs, &world, &mut score, &mut stats, 0);
        std::thread::sleep(Duration::from_millis(2));
    }
    stats.frames_without_command += flight.pending.len() as u64;
    if let Some(rec) = recorder.take() {
        stop_observer(rec, "recorder", log);
    }
    if let Some(v) = viewer.take() {
        stop_observer(v, "viewer", log);
    }
    stats.stage_restarts = fleet.restarts() - restarts_at_start;
    fleet.stop();
    drop(fleet);
    let _ = node.try_cleanup_dead_nodes();
    let fake = legs.stop();
    let c = fake.counters();
    stats.setpoints_received = c.setpoints_received;
    stats.leg_link_bad_frames = c.decoder.errors();
    flight.loop_ms.sort_by(f64::total_cmp);
    stats.loop_ms_p50 = percentile(&flight.loop_ms, 0.5);
    stats.loop_ms_p99 = percentile(&flight.loop_ms, 0.99);
    stats.interrupted = interrupted;
    if interrupted {
        let _ = writeln!(log, "pipetrack sim: interrupted; the figures cover the frames so far");
    }
    Ok(LiveReport {
        run: score.finish(completed, started.elapsed().as_secs_f64()),
        live: stats,
    })
}
