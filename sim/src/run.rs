//! The closed loop in one process: world → rendered frame → detector →
//! tracker → controller → leg setpoints → (actuator delay) → robot dynamics,
//! in lockstep, with the figures of a run ([`RunReport`]).
//!
//! # One frame (k = 0, 1, …; t = k / fps)
//! 1. The robot's dynamics are integrated up to t under the current.
//! 2. If the robot's centre is within [`COMPLETE_RADIUS_M`] of the pipe's far
//!    end the run has completed and stops; if t exceeds the duration it stops.
//! 3. The camera renders frame k at the robot's pose; the detector runs on it
//!    with the tracker's last search hint; the tracker updates; the controller
//!    steps. The command's setpoints are issued to the robot at
//!    t + `processing_latency_s` (the stages' own latency) and act after the
//!    robot's actuator delay.
//!
//! # Figures
//! Truth per frame: the pipe point nearest the robot's centre
//! ([`PipePath::nearest`](crate::world::PipePath::nearest)) gives the
//! cross-track error (its distance, signed + when the pipe lies to the
//! robot's right) and the ideal heading (the pipe's direction there); the
//! heading error is the ideal heading minus the robot's, wrapped to ±180°.
//! *Acquisition* is the first frame on which the controller is in Follow.
//! The **end zone** is the last stretch of pipe, within the camera's
//! look-ahead (the distance from the robot's centre to the floor point at
//! the image centre) plus 0.3 m of the far end, where the pipe leaves the
//! view because it ends.
//! - `cross_track_rms_m`, `cross_track_max_m` (of |error|), `heading_rms_deg`:
//!   over the frames from acquisition on (every frame if never acquired).
//! - `tracking_fraction`: frames whose track status is Tracking / all frames.
//! - `distance_along_pipe_m`: arc length of the nearest point at the end
//!   minus at the start.
//! - `completed`: the robot reached the far end (within 0.3 m) before the
//!   duration ran out.
//! - `lost_events`: transitions of the track from confirmed (Tracking or
//!   Coasting) to Lost, except those that start in the end zone.
//!   `reacquire_s_max`: the longest time from such a loss to the next
//!   Tracking frame (0 if none); `losses_not_reacquired`: losses still
//!   open at the end.
//! - `longest_untracked_s`: after acquisition and outside the end zone, the
//!   longest stretch of frames whose track status is not Tracking.
//! - `detection_hit_rate`: of the frames whose truth says the pipe is
//!   visible on the middle row, the fraction where the detector found a pipe
//!   within [`HIT_ANGLE_DEG`] and [`HIT_OFFSET_PX`] of the true axis (1 if
//!   there was no such frame).

use std::time::Instant;

use pipetrack_common::config::InvalidConfig;
use pipetrack_common::geometry::angle_diff_deg;
use pipetrack_common::{MotionMode, SearchHint, TrackStatus};
use pipetrack_motion::{Controller, MotionConfig, PidConfig};
use pipetrack_tracker::{Tracker, TrackerConfig};
use pipetrack_vision::{PipeDetector, VisionParams};
use serde::Serialize;

use crate::camera::{ImageTruth, SimCamera};
use crate::robot::{Robot, RobotState};
use crate::scenario::{Scenario, WorldKind};
use crate::world::World;

/// The far end counts as reached within this distance of the robot's centre, metres.
pub const COMPLETE_RADIUS_M: f64 = 0.3;
/// A detection agrees with the truth within this many degrees of axis angle…
pub const HIT_ANGLE_DEG: f64 = 5.0;
/// …and this many pixels of offset.
pub const HIT_OFFSET_PX: f64 = 20.0;

/// How to run a scenario in process.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Overrides the scenario's `duration_s`.
    pub duration_s: Option<f64>,
    /// The controller's settings; `None`: [`default_motion`] for the scenario.
    pub motion: Option<MotionConfig>,
    /// The tracker's settings.
    pub tracker: TrackerConfig,
    /// The detector's settings.
    pub vision: VisionParams,
    /// Time from a frame's capture to its command leaving the motion stage,
    /// seconds. Default 0.01 (the stages' measured per-frame work is a few
    /// milliseconds; rounded up for the transport).
    pub processing_latency_s: f64,
    /// Keep the per-frame [`TraceSample`]s (for plots). Default true.
    pub keep_trace: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            duration_s: None,
            motion: None,
            tracker: TrackerConfig::default(),
            vision: VisionParams::default(),
            processing_latency_s: 0.01,
            keep_trace: true,
        }
    }
}

/// One frame of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TraceSample {
    /// Simulated time, seconds.
    pub t_s: f64,
    /// Robot position, world frame, metres.
    pub x_m: f64,
    /// Robot position, metres.
    pub y_m: f64,
    /// Robot heading, degrees (unwrapped).
    pub heading_deg: f64,
    /// Ideal heading (the pipe's direction at the nearest point), degrees,
    /// unwrapped to lie within ±180° of `heading_deg`.
    pub ideal_heading_deg: f64,
    /// Signed cross-track error, metres (+ pipe to the right).
    pub cross_track_m: f64,
    /// The controller's mode.
    pub mode: &'static str,
    /// The tracker's status.
    pub status: &'static str,
    /// The detector found a pipe.
    pub found: bool,
    /// The truth says the pipe is visible on the middle row.
    pub truth_visible: bool,
    /// True axis angle / offset (0 when not visible).
    pub truth_angle_deg: f64,
    /// True axis offset, pixels.
    pub truth_offset_px: f64,
    /// Detected axis angle / offset (0 when not found).
    pub det_angle_deg: f64,
    /// Detected offset, pixels.
    pub det_offset_px: f64,
    /// Turbidity at the robot.
    pub turbidity: f64,
}

/// The figures of a run (module docs); serialises to one JSON object
/// (without the trace).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunReport {
    /// Scenario name.
    pub scenario: String,
    /// Reached the far end before the duration ran out.
    pub completed: bool,
    /// RMS cross-track error from acquisition on, metres.
    pub cross_track_rms_m: f64,
    /// Largest |cross-track error| from acquisition on, metres.
    pub cross_track_max_m: f64,
    /// RMS heading error from acquisition on, degrees.
    pub heading_rms_deg: f64,
    /// Fraction of frames with the track status Tracking.
    pub tracking_fraction: f64,
    /// Progress along the pipe, metres.
    pub distance_along_pipe_m: f64,
    /// Losses of a confirmed track (outside the end zone).
    pub lost_events: u32,
    /// Longest time from a loss to the next Tracking frame, seconds.
    pub reacquire_s_max: f64,
    /// Losses not reacquired by the end.
    pub losses_not_reacquired: u32,
    /// Longest stretch without Tracking after acquisition (outside the end zone), seconds.
    pub longest_untracked_s: f64,
    /// Fraction of frames with the pipe visible in which the detector found it where it is.
    pub detection_hit_rate: f64,
    /// Time of acquisition, seconds (None if never).
    pub acquired_at_s: Option<f64>,
    /// Frames processed.
    pub frames: u64,
    /// Simulated time at the end, seconds.
    pub sim_time_s: f64,
    /// Wall-clock time of the run, seconds.
    pub wall_time_s: f64,
    /// Per-frame samples (empty unless `keep_trace`).
    #[serde(skip)]
    pub trace: Vec<TraceSample>,
}

impl RunReport {
    /// The report as one JSON object (every field but the trace).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a report always serialises")
    }
}

/// Why a run could not start.
#[derive(Debug)]
pub struct RunError(pub InvalidConfig);

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "cannot run the scenario: {}", self.0)
    }
}

impl std::error::Error for RunError {}

impl From<InvalidConfig> for RunError {
    fn from(e: InvalidConfig) -> Self {
        RunError(e)
    }
}

fn wrap_deg(a: f64) -> f64 {
    let w = (a + 180.0).rem_euclid(360.0) - 180.0;
    if w <= -180.0 {
        w + 360.0
    } else {
        w
    }
}

/// The controller settings [`RunOptions::motion`] = `None` stands for: the
/// motion stage's defaults with the follow speed set to the scenario's
/// `robot.speed_m_s`, the mixer's leg geometry set to the scenario's
/// `physics.legs`, and two derivative gains raised for the simulated robot:
///
/// - `heading_pid`: kp 0.5, kd 0.8 (defaults 1.2, 0.05). The water damps the
///   sphere's yaw far less than the mixer's linear 0.6 N·m/(rad/s) assumes
///   (≈0.06 N·m·s at pipe-following rates, [`crate::RobotPhysics`]), so with
///   the defaults the heading loop is a second-order loop with ζ ≈ 0.1 that
///   the actuator delay turns into a growing ±25° oscillation (measured on
///   the default scenario: heading RMS 14.5°). The derivative on the bearing
///   acts as yaw-rate feedback: 0.6·0.8 = 0.48 N·m·s of damping against a
///   stiffness of 0.6·0.5 = 0.3 N·m/rad on I = 0.3 kg·m² gives ζ ≈ 0.9.
/// - `cross_track_pid`: kd 2.0, derivative filter 0.2 s (defaults 0.05,
///   0.1 s). The sway loop's stiffness 7·0.6 = 4.2 N/m on the 33.6 kg of
///   mass and added mass with ≈2 N·s/m of drag has ζ ≈ 0.1 (a 15 s
///   oscillation of ±5 cm); 7·2.0 = 14 N·s/m more gives ζ ≈ 0.65; the
///   slower filter keeps the image noise out of the derivative.
///
/// Measured on the default scenario (in-process): cross-track RMS 3.4 → 1.9
/// cm, heading RMS 14.5° → 2.0°.
///
/// A run is a mission: the robot searches from the first frame when the
/// pipe is not in view (`search_at_start`), sweeping while it creeps forward
/// at `search_surge_mps` 0.04 m/s so that the sweep covers new floor (a
/// sweep in place only ever sees the same disc of floor).
pub fn default_motion(sc: &Scenario) -> MotionConfig {
    let base = MotionConfig::default();
    MotionConfig {
        search_at_start: true,
        search_surge_mps: 0.04,
        follow_surge_mps: sc.robot.speed_m_s,
        mixer: sc.physics.legs.clone(),
        heading_pid: PidConfig {
            kp: 0.5,
            kd: 0.8,
            ..base.heading_pid
        },
        cross_track_pid: PidConfig {
            kd: 2.0,
            derivative_tau_s: 0.2,
            ..base.cross_track_pid
        },
        ..base
    }
}

/// The robot's starting state for a scenario (at rest).
pub fn start_state(sc: &Scenario) -> RobotState {
    RobotState {
        x: sc.robot.start[0],
        y: sc.robot.start[1],
        heading_rad: sc.robot.start[2].to_radians(),
        ..RobotState::default()
    }
}

/// The pool's walls for a scenario ([x0, y0, x1, y1]), `None` on a seabed.
pub fn walls(sc: &Scenario) -> Option<[f64; 4]> {
    (sc.world.kind == WorldKind::Pool).then_some([0.0, 0.0, sc.world.size_m[0], sc.world.size_m[1]])
}

/// The truth of one pose: the signed cross-track error (metres, + pipe to
/// the robot's right) and the ideal heading (the pipe's direction at the
/// nearest point, degrees); `(0, the robot's heading)` when the pipe has no
/// nearest point.
pub fn track_errors(world: &World, pose: &RobotState) -> (f64, f64) {
    let (sn, cs) = pose.heading_rad.sin_cos();
    match world.pipe.nearest([pose.x, pose.y]) {
        Some(n) => {
            let by = -sn * (n.point[0] - pose.x) + cs * (n.point[1] - pose.y);
            (
                if by < 0.0 { -n.distance } else { n.distance },
                n.heading_rad.to_degrees(),
            )
        }
        None => (0.0, pose.heading_rad.to_degrees()),
    }
}

/// What the loop did on one frame, for the [`Scorer`].
#[derive(Clone, Copy, Debug)]
pub struct FrameOutcome {
    /// The detector found a pipe, at this axis angle (degrees) and offset (pixels).
    pub found: bool,
    /// Detected axis angle, degrees.
    pub angle_deg: f64,
    /// Detected axis offset, pixels.
    pub offset_px: f64,
    /// The tracker's status.
    pub status: TrackStatus,
    /// The controller's mode.
    pub mode: MotionMode,
}

/// The bookkeeping behind a [`RunReport`] (module docs, "Figures"), shared
/// by the in-process loop and the multi-process simulator: fed the pose, the
/// truth and the loop's outcome of every frame, it keeps the sums, the
/// events and (optionally) the trace.
#[derive(Clone, Debug)]
pub struct Scorer {
    name: String,
    dt: f64,
    end: [f64; 2],
    end_zone_from: f64,
    keep_trace: bool,
    s_start: f64,
    s_now: f64,
    trace: Vec<TraceSample>,
    frames: u64,
    tracking_frames: u64,
    sum_ct2: f64,
    sum_h2: f64,
    n_err: u64,
    ct_max: f64,
    all_ct2: f64,
    all_h2: f64,
    all_ct_max: f64,
    acquired_at: Option<f64>,
    prev_status: TrackStatus,
    lost_events: u32,
    reacq_max: f64,
    open_loss: Option<f64>,
    untracked_since: Option<f64>,
    longest_untracked: f64,
    visible_frames: u64,
    hits: u64,
    t: f64,
}

impl Scorer {
    /// A scorer for a run of `sc` in `world` starting at `start`.
    pub fn new(sc: &Scenario, world: &World, start: &RobotState, keep_trace: bool) -> Scorer {
        let model = sc.camera_model();
        let lookahead = model.x_forward_m + model.height_m / model.pitch_deg.to_radians().tan();
        let s_start = world.pipe.nearest([start.x, start.y]).map_or(0.0, |n| n.s);
        Scorer {
            name: sc.name.clone(),
            dt: 1.0 / sc.fps,
            end: world.pipe.end(),
            end_zone_from: world.pipe.length() - lookahead - COMPLETE_RADIUS_M,
            keep_trace,
            s_start,
            s_now: s_start,
            trace: Vec::new(),
            frames: 0,
            tracking_frames: 0,
            sum_ct2: 0.0,
            sum_h2: 0.0,
            n_err: 0,
            ct_max: 0.0,
            all_ct2: 0.0,
            all_h2: 0.0,
            all_ct_max: 0.0,
            acquired_at: None,
            prev_status: TrackStatus::Lost,
            lost_events: 0,
            reacq_max: 0.0,
            open_loss: None,
            untracked_since: None,
            longest_untracked: 0.0,
            visible_frames: 0,
            hits: 0,
            t: 0.0,
        }
    }

    /// Notes the robot at `pose` at time `t` (before its frame is rendered);
    /// returns whether it has reached the pipe's far end (the run completes).
    pub fn at(&mut self, world: &World, pose: &RobotState, t: f64) -> bool {
        self.t = t;
        if let Some(n) = world.pipe.nearest([pose.x, pose.y]) {
            self.s_now = n.s;
        }
        (pose.x - self.end[0]).hypot(pose.y - self.end[1]) <= COMPLETE_RADIUS_M
    }

    /// Frames scored so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Scores one frame at time `t`: the robot was at `pose`, the frame's
    /// truth is `truth`, the loop did `out`.
    pub fn frame(&mut self, world: &World, t: f64, pose: &RobotState, truth: &ImageTruth, out: &FrameOutcome) {
        self.t = t;
        self.frames += 1;
        let (ct, ideal_deg) = track_errors(world, pose);
        let heading_deg = pose.heading_rad.to_degrees();
        let herr = wrap_deg(ideal_deg - heading_deg);
        if self.acquired_at.is_none() && out.mode == MotionMode::Follow {
            self.acquired_at = Some(t);
        }
        self.all_ct2 += ct * ct;
        self.all_h2 += herr * herr;
        self.all_ct_max = self.all_ct_max.max(ct.abs());
        if self.acquired_at.is_some() {
            self.sum_ct2 += ct * ct;
            self.sum_h2 += herr * herr;
            self.ct_max = self.ct_max.max(ct.abs());
            self.n_err += 1;
        }
        let in_end_zone = self.s_now >= self.end_zone_from;
        if out.status == TrackStatus::Tracking {
            self.tracking_frames += 1;
            if let Some(t0) = self.open_loss.take() {
                self.reacq_max = self.reacq_max.max(t - t0);
            }
        }
        if self.prev_status.has_estimate() && out.status == TrackStatus::Lost && !in_end_zone {
            self.lost_events += 1;
            self.open_loss = Some(t);
        }
        self.prev_status = out.status;
        if self.acquired_at.is_some() && !in_end_zone && out.status != TrackStatus::Tracking {
            let t0 = *self.untracked_since.get_or_insert(t);
            self.longest_untracked = self.longest_untracked.max(t - t0 + self.dt);
        } else {
            self.untracked_since = None;
        }
        if truth.visible {
            self.visible_frames += 1;
            let hit = out.found
                && angle_diff_deg(out.angle_deg, truth.angle_deg).abs() <= HIT_ANGLE_DEG
                && (out.offset_px - truth.offset_px).abs() <= HIT_OFFSET_PX;
            self.hits += hit as u64;
        }
        if self.keep_trace {
            self.trace.push(TraceSample {
                t_s: t,
                x_m: pose.x,
                y_m: pose.y,
                heading_deg,
                ideal_heading_deg: heading_deg + herr,
                cross_track_m: ct,
                mode: out.mode.name(),
                status: out.status.name(),
                found: out.found,
                truth_visible: truth.visible,
                truth_angle_deg: truth.angle_deg,
                truth_offset_px: truth.offset_px,
                det_angle_deg: if out.found { out.angle_deg } else { 0.0 },
                det_offset_px: if out.found { out.offset_px } else { 0.0 },
                turbidity: truth.turbidity,
            });
        }
    }

    /// The report: `completed` as the loop decided, `wall_time_s` measured by it.
    pub fn finish(self, completed: bool, wall_time_s: f64) -> RunReport {
        let (rms_ct, rms_h, max_ct) = if self.n_err > 0 {
            let n = self.n_err as f64;
            ((self.sum_ct2 / n).sqrt(), (self.sum_h2 / n).sqrt(), self.ct_max)
        } else if self.frames > 0 {
            let n = self.frames as f64;
            ((self.all_ct2 / n).sqrt(), (self.all_h2 / n).sqrt(), self.all_ct_max)
        } else {
            (0.0, 0.0, 0.0)
        };
        RunReport {
            scenario: self.name,
            completed,
            cross_track_rms_m: rms_ct,
            cross_track_max_m: max_ct,
            heading_rms_deg: rms_h,
            tracking_fraction: if self.frames > 0 {
                self.tracking_frames as f64 / self.frames as f64
            } else {
                0.0
            },
            distance_along_pipe_m: self.s_now - self.s_start,
            lost_events: self.lost_events,
            reacquire_s_max: self.reacq_max,
            losses_not_reacquired: self.open_loss.is_some() as u32,
            longest_untracked_s: self.longest_untracked,
            detection_hit_rate: if self.visible_frames > 0 {
                self.hits as f64 / self.visible_frames as f64
            } else {
                1.0
            },
            acquired_at_s: self.acquired_at,
            frames: self.frames,
            sim_time_s: self.t,
            wall_time_s,
            trace: self.trace,
        }
    }
}

/// Steps 1 and 3 of a frame (module docs): the robot's dynamics to `t`,
/// then, unless it has reached the pipe's far end (`None`: the run has
/// completed), frame `k` rendered at its pose. Returns the pose and the
/// frame's truth; the frame is in `camera`.
pub fn world_frame(
    world: &World,
    robot: &mut Robot,
    camera: &mut SimCamera,
    score: &mut Scorer,
    t: f64,
    k: u64,
) -> Option<(RobotState, ImageTruth)> {
    robot.advance_to(t, world.current_m_s);
    let pose = *robot.state();
    if score.at(world, &pose, t) {
        return None;
    }
    camera.render(world, &pose, t, k);
    Some((pose, *camera.truth()))
}

/// Runs `sc` in one process (module docs for the loop and the figures).
///
/// Deterministic: the same scenario and options give the same report
/// (except `wall_time_s`).
///
/// Errors: an invalid controller, tracker, camera or physics setting.
pub fn run_inprocess(sc: &Scenario, opts: &RunOptions) -> Result<RunReport, RunError> {
    let started = Instant::now();
    let world = World::from_scenario(sc);
    let model = sc.camera_model();
    let mut camera = SimCamera::new(&world, model)?;
    let mut robot = Robot::new(sc.physics.clone(), start_state(sc), walls(sc))?;
    let mut detector = PipeDetector::new(&opts.vision);
    let mut tracker = Tracker::new(opts.tracker.clone())?;
    let mut ctl = Controller::new(opts.motion.clone().unwrap_or_else(|| default_motion(sc)), model)?;
    let duration = opts.duration_s.unwrap_or(sc.duration_s);
    let dt = 1.0 / sc.fps;
    let mut score = Scorer::new(sc, &world, robot.state(), opts.keep_trace);
    let mut hint: Option<SearchHint> = None;
    let mut completed = false;
    for k in 0u64.. {
        let t = k as f64 * dt;
        if t > duration + 1e-9 {
            score.at(&world, robot.state(), duration);
            break;
        }
        let Some((pose, truth)) = world_frame(&world, &mut robot, &mut camera, &mut score, t, k) else {
            completed = true;
            break;
        };
        let det = detector.detect(&camera.frame().view(), hint.as_ref());
        let track = tracker.update(&det);
        hint = track.hint.valid.then_some(track.hint);
        let cmd = ctl.step(&track);
        robot.command(cmd.legs, t + opts.processing_latency_s);
        let outcome = FrameOutcome {
            found: det.found,
            angle_deg: det.angle_deg as f64,
            offset_px: det.offset_px as f64,
            status: track.status,
            mode: cmd.mode,
        };
        score.frame(&world, t, &pose, &truth, &outcome);
    }
    Ok(score.finish(completed, started.elapsed().as_secs_f64()))
}

/// A fixed-width text table of reports, one row per report, with a header:
/// scenario, completed (yes/no), cross-track RMS and max (cm, 1 decimal),
/// heading RMS (°, 1 decimal), tracking (%, 0 decimals), distance along the
/// pipe (m, 2 decimals), lost events, longest reacquisition (s, 1 decimal),
/// losses not reacquired, longest untracked stretch (s, 1 decimal),
/// detection hit rate (%, 0 decimals), simulated and wall-clock time (s,
/// 1 decimal). Every line ends with a newline.
pub fn format_table(reports: &[RunReport]) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<18} {:>4} {:>7} {:>7} {:>7} {:>6} {:>7} {:>5} {:>7} {:>5} {:>7} {:>6} {:>7} {:>7}\n",
        "scenario",
        "done",
        "xt_rms",
        "xt_max",
        "hdg_rms",
        "track",
        "dist",
        "lost",
        "reacq",
        "open",
        "untrk",
        "det",
        "sim",
        "wall"
    ));
    s.push_str(&format!(
        "{:<18} {:>4} {:>7} {:>7} {:>7} {:>6} {:>7} {:>5} {:>7} {:>5} {:>7} {:>6} {:>7} {:>7}\n",
        "", "", "cm", "cm", "deg", "%", "m", "", "s", "", "s", "%", "s", "s"
    ));
    for r in reports {
        s.push_str(&format!(
            "{:<18} {:>4} {:>7.1} {:>7.1} {:>7.1} {:>6.0} {:>7.2} {:>5} {:>7.1} {:>5} {:>7.1} {:>6.0} {:>7.1} {:>7.1}\n",
            r.scenario,
            if r.completed { "yes" } else { "no" },
            100.0 * r.cross_track_rms_m,
            100.0 * r.cross_track_max_m,
            r.heading_rms_deg,
            100.0 * r.tracking_fraction,
            r.distance_along_pipe_m,
            r.lost_events,
            r.reacquire_s_max,
            r.losses_not_reacquired,
            r.longest_untracked_s,
            100.0 * r.detection_hit_rate,
            r.sim_time_s,
            r.wall_time_s,
        ));
    }
    s
}
