//! What the tracker says about the pipe each frame ([`TrackState`]) and what
//! the motion stage tells the legs ([`MotionCommand`]).
//!
//! All types are `#[repr(C)]`, fixed-size and `Copy` so they can travel as
//! zero-copy messages.

use iceoryx2::prelude::ZeroCopySend;

use crate::detection::SearchHint;

/// Number of filter states: angle, offset, width and their rates.
pub const TRACK_STATE_DIM: usize = 6;

/// Number of legs (and water-jets) on the robot.
pub const LEG_COUNT: usize = 4;

/// The tracker's confidence in its estimate.
#[repr(u8)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum TrackStatus {
    /// No track: nothing seen yet, or the pipe was lost. The estimate fields
    /// hold the last estimate before the loss (all zero if there never was
    /// one) and must not be used for control.
    #[default]
    Lost = 0,
    /// A tentative track from too few consecutive consistent detections; the
    /// estimate is not yet trusted.
    Acquiring = 1,
    /// This frame's detection was accepted into a confirmed track.
    Tracking = 2,
    /// A confirmed track with no usable detection this frame: the estimate is
    /// the filter's prediction.
    Coasting = 3,
}

impl TrackStatus {
    /// Lower-case name: `lost`, `acquiring`, `tracking`, `coasting`.
    pub const fn name(self) -> &'static str {
        match self {
            TrackStatus::Lost => "lost",
            TrackStatus::Acquiring => "acquiring",
            TrackStatus::Tracking => "tracking",
            TrackStatus::Coasting => "coasting",
        }
    }

    /// The name in the three-value vocabulary of `pipetrack track --json`
    /// (`docs/CONVENTIONS.md`): `Acquiring` is reported as `lost`, because its
    /// estimate is not yet trusted; the others as [`TrackStatus::name`].
    pub const fn json_name(self) -> &'static str {
        match self {
            TrackStatus::Acquiring => "lost",
            s => s.name(),
        }
    }

    /// Whether the estimate is confirmed (`Tracking` or `Coasting`).
    pub const fn has_estimate(self) -> bool {
        matches!(self, TrackStatus::Tracking | TrackStatus::Coasting)
    }
}

/// The tracker's output for one frame.
///
/// State order everywhere (covariance diagonal): angle (deg), offset (px),
/// width (px), angle rate (deg/s), offset rate (px/s), width rate (px/s).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.TrackState.v1")]
pub struct TrackState {
    /// Sequence number of the frame this is about (the detection's).
    pub seq: u64,
    /// That frame's capture time, nanoseconds.
    pub timestamp_ns: u64,
    /// Track status after this frame.
    pub status: TrackStatus,
    /// Whether this frame's detection was accepted into the filter.
    pub measured: bool,
    /// Frames processed since the last accepted detection (0 when `measured`).
    pub frames_since_measurement: u32,
    /// Seconds since the last accepted detection (0 when `measured`).
    pub seconds_since_measurement: f32,
    /// Detections refused by the gate since the tracker was created.
    pub rejected_total: u32,
    /// Filtered axis angle from the image vertical, degrees, (−90, 90].
    pub angle_deg: f32,
    /// Filtered axis offset on the middle row, pixels.
    pub offset_px: f32,
    /// Filtered pipe width, pixels.
    pub width_px: f32,
    /// Rate of change of the angle, degrees per second.
    pub angle_rate_dps: f32,
    /// Rate of change of the offset, pixels per second.
    pub offset_rate_pxps: f32,
    /// Rate of change of the width, pixels per second.
    pub width_rate_pxps: f32,
    /// Diagonal of the state covariance after this frame (variances, units²).
    pub covariance_diag: [f32; TRACK_STATE_DIM],
    /// This frame's innovation (detection − prediction): angle (modulo 180°),
    /// offset, width. Zero when no detection was found.
    pub innovation: [f32; 3],
    /// Squared Mahalanobis distance of this frame's detection from the
    /// prediction (0 when no detection was found).
    pub mahalanobis_d2: f32,
    /// Where the detector should search in the next frame; invalid when lost.
    pub hint: SearchHint,
}

/// The motion stage's operating mode.
#[repr(u8)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum MotionMode {
    /// Given up (or not started): all jets off, legs neutral.
    #[default]
    Stop = 0,
    /// Steering on the track.
    Follow = 1,
    /// Pipe briefly lost: keep the pipe's last good heading, slow down.
    Hold = 2,
    /// Pipe lost: turn and sweep toward the side it was last seen.
    Search = 3,
}

impl MotionMode {
    /// Lower-case name: `stop`, `follow`, `hold`, `search`.
    pub const fn name(self) -> &'static str {
        match self {
            MotionMode::Stop => "stop",
            MotionMode::Follow => "follow",
            MotionMode::Hold => "hold",
            MotionMode::Search => "search",
        }
    }
}

/// Planar body-velocity demand, robot frame (x forward, y right, z down).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.BodyDemand.v1")]
pub struct BodyDemand {
    /// Forward speed, m/s.
    pub surge_mps: f32,
    /// Sideways speed, m/s, + to the right.
    pub sway_mps: f32,
    /// Yaw rate, rad/s, + turning right (clockwise seen from above).
    pub yaw_rate_rps: f32,
}

/// One leg's setpoint: its two joint angles and its jet's thrust.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.LegSetpoint.v1")]
pub struct LegSetpoint {
    /// Joint 1, hip yaw about the vertical, radians.
    pub hip_yaw_rad: f32,
    /// Joint 2, nozzle pitch, radians.
    pub nozzle_pitch_rad: f32,
    /// Jet thrust, newtons (≥ 0).
    pub thrust_n: f32,
}

/// The motion stage's output for one frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.MotionCommand.v1")]
pub struct MotionCommand {
    /// Sequence number of the frame (the track state's).
    pub seq: u64,
    /// That frame's capture time, nanoseconds.
    pub timestamp_ns: u64,
    /// Mode after this frame.
    pub mode: MotionMode,
    /// Whether the mixer had to scale the demand down to fit the jets.
    pub saturated: bool,
    /// Fraction of the demanded wrench the legs deliver, 0..1 (1 unless saturated).
    pub wrench_scale: f32,
    /// Heading error: the pipe's direction on the floor relative to the
    /// robot's heading, radians, + when the pipe turns right (0 when the track
    /// has no usable estimate).
    pub heading_error_rad: f32,
    /// Cross-track error: lateral distance of the pipe axis from the robot's
    /// centre, metres, + when the pipe is to the right (0 when the track has no
    /// usable estimate).
    pub cross_track_m: f32,
    /// The body demand the mixer was given.
    pub demand: BodyDemand,
    /// Per-leg setpoints, in the order of the configured leg azimuths.
    pub legs: [LegSetpoint; LEG_COUNT],
}

// SAFETY: both enums are `#[repr(u8)]` with no fields, so their layout is
// one byte in every process built from this source. Only pipetrack's own
// stages write them (from these same definitions), so a receiver never sees
// a byte that is not one of the listed discriminants.
unsafe impl ZeroCopySend for TrackStatus {
    unsafe fn type_name() -> &'static str {
        "pipetrack.TrackStatus.v1"
    }
}
// SAFETY: as for `TrackStatus` above.
unsafe impl ZeroCopySend for MotionMode {
    unsafe fn type_name() -> &'static str {
        "pipetrack.MotionMode.v1"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_the_json_vocabulary() {
        assert_eq!(TrackStatus::Tracking.json_name(), "tracking");
        assert_eq!(TrackStatus::Coasting.json_name(), "coasting");
        assert_eq!(TrackStatus::Lost.json_name(), "lost");
        assert_eq!(TrackStatus::Acquiring.json_name(), "lost");
        assert_eq!(TrackStatus::Acquiring.name(), "acquiring");
        assert_eq!(MotionMode::Search.name(), "search");
        assert_eq!(std::mem::size_of::<TrackStatus>(), 1);
        assert_eq!(std::mem::size_of::<MotionMode>(), 1);
    }
}
