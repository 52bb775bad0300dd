//! The controller: control errors → PID loops → mode machine → mixer.

use pipetrack_common::config::InvalidConfig;
use pipetrack_common::{BodyDemand, CameraModel, MotionCommand, MotionMode, TrackState, TrackStatus};

use crate::config::MotionConfig;
use crate::control::{control_errors, ControlErrors};
use crate::mixer::Mixer;
use crate::pid::Pid;

/// Turns one [`TrackState`] per frame into one [`MotionCommand`].
///
/// # Mode machine (checked at the start of every [`Controller::step`])
/// The estimate is *usable* when the status is Tracking or Coasting and its
/// control errors exist ([`control_errors`]).
/// - Any mode → **Follow** when the status is Tracking and usable ("pipe in view").
/// - **Follow** → **Hold** when not usable ("no usable estimate"), or when
///   coasting for longer than `coast_grace_s` ("pipe not seen"). While
///   coasting within the grace the prediction is followed.
/// - **Hold** → **Search** after `hold_s` in hold ("hold timed out").
/// - **Search** → **Stop** after `search_s` searching ("search timed out").
/// - **Stop** stays until the pipe is in view again. The machine starts in
///   Stop; with `search_at_start` it enters **Search** on the first frame
///   without the pipe in view ("search at start").
///
/// Time in a mode is measured with the track states' timestamps from the
/// frame that entered it; a transition happens on the first frame at which
/// its condition holds. Every transition is logged with `tracing` at info
/// level with its reason; [`Controller::reason`] returns the last one.
///
/// # Behaviour per mode
/// Δt is the time since the previous frame, clamped to [0, `max_dt_s`].
/// - **Follow**: yaw rate = heading PID driving the look-ahead bearing to 0;
///   sway = cross-track PID driving the cross-track error to 0; surge =
///   `follow_surge_mps`·max(0, cos bearing). Frames whose detection was
///   accepted (`measured`) record the pipe's heading and side.
/// - **Hold**: the recorded pipe heading is dead-reckoned with the commanded
///   yaw rate (it shrinks as the robot turns toward it) and the heading PID
///   drives it to 0, so the robot settles on the pipe's last good heading;
///   sway 0, surge `hold_surge_mps`.
/// - **Search**: yaw at ±`search_yaw_rate_dps`, first toward the side the pipe
///   was last seen (sign of the last cross-track error when |e| > 1 cm, else
///   of the last heading, else right); the dead-reckoned turn since the search
///   began reverses direction on reaching the amplitude, which starts at
///   `search_initial_amplitude_deg` and grows by `search_widen_deg` per
///   reversal up to `search_max_amplitude_deg`; sway 0, surge `search_surge_mps`.
/// - **Stop**: demand 0 at once, all jets off, legs neutral; loops reset.
///
/// Outside Stop the demand is slew-limited per axis (`surge_accel_mps2`,
/// `sway_accel_mps2`, `yaw_accel_rps2`), then mixed ([`Mixer::mix`]).
/// Entering Follow or Hold restarts the PID loops from the current demand
/// (no integral carried over, no derivative kick, no output jump).
#[derive(Clone, Debug)]
pub struct Controller {
    cfg: MotionConfig,
    camera: CameraModel,
    mixer: Mixer,
    heading_pid: Pid,
    cross_pid: Pid,
    mode: MotionMode,
    mode_since_ns: u64,
    reason: &'static str,
    last_ns: Option<u64>,
    /// Current demand (surge m/s, sway m/s, yaw rad/s).
    demand: [f64; 3],
    /// The pipe's last good heading relative to the robot, dead-reckoned, rad.
    pipe_heading: f64,
    /// The last good cross-track error, m.
    pipe_cross: f64,
    sweep_turn: f64,
    sweep_dir: f64,
    sweep_amplitude: f64,
}

impl Controller {
    /// A controller for settings `cfg` and camera `camera`, in mode Stop.
    ///
    /// Errors: the first invalid field of `cfg` ([`MotionConfig::validate`],
    /// [`Mixer::new`]) or of the camera ([`CameraModel::validate`]).
    pub fn new(cfg: MotionConfig, camera: CameraModel) -> Result<Self, InvalidConfig> {
        cfg.validate()?;
        camera.validate()?;
        let mixer = Mixer::new(cfg.mixer.clone())?;
        Ok(Controller {
            heading_pid: Pid::new(cfg.heading_pid),
            cross_pid: Pid::new(cfg.cross_track_pid),
            cfg,
            camera,
            mixer,
            mode: MotionMode::Stop,
            mode_since_ns: 0,
            reason: "start",
            last_ns: None,
            demand: [0.0; 3],
            pipe_heading: 0.0,
            pipe_cross: 0.0,
            sweep_turn: 0.0,
            sweep_dir: 1.0,
            sweep_amplitude: 0.0,
        })
    }

    /// The current mode.
    pub fn mode(&self) -> MotionMode {
        self.mode
    }

    /// Why the machine entered the current mode ("start" before any transition).
    pub fn reason(&self) -> &'static str {
        self.reason
    }

    /// The mixer in use (its inverse is what the simulator needs).
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }

    /// The settings.
    pub fn config(&self) -> &MotionConfig {
        &self.cfg
    }

    /// The camera model.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// Back to the state after [`Controller::new`].
    pub fn reset(&mut self) {
        *self = Controller::new(self.cfg.clone(), self.camera).expect("config was validated at creation");
    }

    /// Processes one frame's track state; returns the frame's command (rules
    /// in the type's documentation). Does not allocate.
    pub fn step(&mut self, track: &TrackState) -> MotionCommand {
        let now = track.timestamp_ns;
        let dt = match self.last_ns {
            Some(t0) if now > t0 => ((now - t0) as f64 * 1e-9).min(self.cfg.max_dt_s),
            _ => 0.0,
        };
        self.last_ns = Some(now);

        let errors = if track.status.has_estimate() {
            control_errors(track, &self.camera, self.cfg.lookahead_m)
        } else {
            None
        };
        if let Some((next, why)) = self.next_mode(track, errors.is_some(), now) {
            self.enter(next, why, track.seq, now);
        }

        let target = match self.mode {
            MotionMode::Follow => self.follow(track, errors, dt),
            MotionMode::Hold => {
                let yaw = self.heading_pid.update(0.0, -self.pipe_heading, dt);
                [self.cfg.hold_surge_mps, 0.0, yaw]
            }
            MotionMode::Search => [
                self.cfg.search_surge_mps,
                0.0,
                self.sweep_dir * self.cfg.search_yaw_rate_dps.to_radians(),
            ],
            MotionMode::Stop => [0.0; 3],
        };
        if self.mode == MotionMode::Stop {
            self.demand = [0.0; 3];
        } else {
            let limits = [
                self.cfg.surge_accel_mps2,
                self.cfg.sway_accel_mps2,
                self.cfg.yaw_accel_rps2,
            ];
            for ((d, t), a) in self.demand.iter_mut().zip(target).zip(limits) {
                let step = a * dt;
                *d += (t - *d).clamp(-step, step);
            }
        }

        // Dead reckoning with the yaw rate actually commanded.
        let turned = self.demand[2] * dt;
        self.pipe_heading -= turned;
        if self.mode == MotionMode::Search {
            self.sweep_turn += turned;
            if self.sweep_dir * self.sweep_turn >= self.sweep_amplitude {
                self.sweep_dir = -self.sweep_dir;
                self.sweep_amplitude = (self.sweep_amplitude + self.cfg.search_widen_deg.to_radians())
                    .min(self.cfg.search_max_amplitude_deg.to_radians());
            }
        }

        let demand = BodyDemand {
            surge_mps: self.demand[0] as f32,
            sway_mps: self.demand[1] as f32,
            yaw_rate_rps: self.demand[2] as f32,
        };
        let (legs, scale, saturated) = if self.mode == MotionMode::Stop {
            (self.mixer.neutral(), 1.0, false)
        } else {
            let m = self.mixer.mix(&demand);
            (m.legs, m.scale, m.saturated)
        };
        let e = errors.unwrap_or_default();
        MotionCommand {
            seq: track.seq,
            timestamp_ns: now,
            mode: self.mode,
            saturated,
            wrench_scale: scale as f32,
            heading_error_rad: e.heading_rad as f32,
            cross_track_m: e.cross_track_m as f32,
            demand,
            legs,
        }
    }

    /// Follow-mode demand from this frame's errors.
    fn follow(&mut self, track: &TrackState, errors: Option<ControlErrors>, dt: f64) -> [f64; 3] {
        let Some(e) = errors else {
            // Unreachable by the mode rules (Follow requires a usable estimate).
            return [0.0; 3];
        };
        if track.measured && track.status == TrackStatus::Tracking {
            self.pipe_heading = e.heading_rad;
            self.pipe_cross = e.cross_track_m;
        }
        let yaw = self.heading_pid.update(0.0, -e.lookahead_bearing_rad, dt);
        let sway = self.cross_pid.update(0.0, -e.cross_track_m, dt);
        let surge = self.cfg.follow_surge_mps * e.lookahead_bearing_rad.cos().max(0.0);
        [surge, sway, yaw]
    }

    /// The transition this frame calls for, if any (the mode rules).
    fn next_mode(&self, track: &TrackState, usable: bool, now: u64) -> Option<(MotionMode, &'static str)> {
        if track.status == TrackStatus::Tracking && usable {
            return (self.mode != MotionMode::Follow).then_some((MotionMode::Follow, "pipe in view"));
        }
        if self.cfg.search_at_start && self.mode == MotionMode::Stop && self.reason == "start" {
            return Some((MotionMode::Search, "search at start"));
        }
        let in_mode = now.saturating_sub(self.mode_since_ns) as f64 * 1e-9;
        match self.mode {
            MotionMode::Follow if !usable => Some((MotionMode::Hold, "no usable estimate")),
            MotionMode::Follow
                if track.status == TrackStatus::Coasting
                    && track.seconds_since_measurement as f64 > self.cfg.coast_grace_s =>
            {
                Some((MotionMode::Hold, "pipe not seen"))
            }
            MotionMode::Hold if in_mode >= self.cfg.hold_s => Some((MotionMode::Search, "hold timed out")),
            MotionMode::Search if in_mode >= self.cfg.search_s => Some((MotionMode::Stop, "search timed out")),
            _ => None,
        }
    }

    fn enter(&mut self, next: MotionMode, why: &'static str, seq: u64, now: u64) {
        tracing::info!(
            seq = seq,
            from = self.mode.name(),
            to = next.name(),
            reason = why,
            seconds_in_mode = now.saturating_sub(self.mode_since_ns) as f64 * 1e-9,
            "motion mode"
        );
        match next {
            MotionMode::Follow => {
                self.heading_pid.restart_from(self.demand[2]);
                self.cross_pid.restart_from(self.demand[1]);
            }
            MotionMode::Hold => self.heading_pid.restart_from(self.demand[2]),
            MotionMode::Search => {
                self.sweep_dir = if self.pipe_cross.abs() > 0.01 {
                    self.pipe_cross.signum()
                } else if self.pipe_heading.abs() > 1e-3 {
                    self.pipe_heading.signum()
                } else {
                    1.0
                };
                self.sweep_turn = 0.0;
                self.sweep_amplitude = self.cfg.search_initial_amplitude_deg.to_radians();
            }
            MotionMode::Stop => {
                self.heading_pid.reset();
                self.cross_pid.reset();
            }
        }
        self.mode = next;
        self.mode_since_ns = now;
        self.reason = why;
    }
}
