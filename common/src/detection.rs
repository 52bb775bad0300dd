//! What the vision stage says about one frame, and what the tracker tells it
//! to look for next.

use iceoryx2::prelude::ZeroCopySend;

/// A line segment in image pixels, [x1, y1] to [x2, y2].
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.Segment.v1")]
pub struct Segment {
    pub x1: f32,
    pub y1: f32,
    pub x2: f32,
    pub y2: f32,
}

impl Segment {
    /// The segment as [x1, y1, x2, y2] in f64.
    pub fn to_array(&self) -> [f64; 4] {
        [self.x1 as f64, self.y1 as f64, self.x2 as f64, self.y2 as f64]
    }

    /// A segment from [x1, y1, x2, y2].
    pub fn from_array(a: [f64; 4]) -> Self {
        Segment {
            x1: a[0] as f32,
            y1: a[1] as f32,
            x2: a[2] as f32,
            y2: a[3] as f32,
        }
    }
}

/// The named steps of the detectors, for per-stage timings.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Colour to gray, or the robust detector's colour projection and downsampling.
    Gray = 0,
    /// Histogram equalisation (or contrast normalisation).
    Equalize = 1,
    /// Smoothing.
    Smooth = 2,
    /// Otsu threshold.
    Threshold = 3,
    /// Erosion and dilation.
    Morphology = 4,
    /// Canny, or the robust detector's gradients.
    Edges = 5,
    /// Probabilistic Hough, or the robust detector's line voting.
    Lines = 6,
    /// Picking the two pipe edges and measuring.
    Pick = 7,
}

impl Stage {
    /// Number of stages.
    pub const COUNT: usize = 8;
    /// All stages, in pipeline order.
    pub const ALL: [Stage; Stage::COUNT] = [
        Stage::Gray,
        Stage::Equalize,
        Stage::Smooth,
        Stage::Threshold,
        Stage::Morphology,
        Stage::Edges,
        Stage::Lines,
        Stage::Pick,
    ];

    /// Lower-case name for logs and JSON.
    pub const fn name(self) -> &'static str {
        match self {
            Stage::Gray => "gray",
            Stage::Equalize => "equalize",
            Stage::Smooth => "smooth",
            Stage::Threshold => "threshold",
            Stage::Morphology => "morphology",
            Stage::Edges => "edges",
            Stage::Lines => "lines",
            Stage::Pick => "pick",
        }
    }
}

/// Time spent in each [`Stage`], microseconds (0 for stages a detector skips).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.StageTimings.v1")]
pub struct StageTimings {
    pub us: [f32; Stage::COUNT],
}

impl StageTimings {
    /// Adds `us` microseconds to `stage`.
    pub fn add(&mut self, stage: Stage, us: f32) {
        self.us[stage as usize] += us;
    }

    /// Total over all stages, milliseconds.
    pub fn total_ms(&self) -> f64 {
        self.us.iter().map(|&u| u as f64).sum::<f64>() / 1000.0
    }
}

/// The detector's result for one frame, fixed-size so it can travel as a
/// zero-copy message.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.Detection.v2")]
pub struct Detection {
    /// Sequence number of the frame this is about.
    pub seq: u64,
    /// That frame's capture time, nanoseconds.
    pub timestamp_ns: u64,
    /// Frame size, so the measurements can be interpreted.
    pub width: u32,
    pub height: u32,
    /// Whether a pipe was found; when false the measurements are meaningless (0).
    pub found: bool,
    /// The pipe's two edges, left then right of the axis (looking up the image).
    pub edges: [Segment; 2],
    /// Axis angle from the image vertical, degrees, (−90, 90].
    pub angle_deg: f32,
    /// Axis offset from the centre column on the middle row, pixels.
    pub offset_px: f32,
    /// Distance between the edges across the axis at the middle row, pixels.
    pub width_px: f32,
    /// How sure the detector is, 0..1.
    pub confidence: f32,
    /// Per-stage time.
    pub timings: StageTimings,
    /// The search hint the detector was given (`valid` false: none), so a
    /// recorded frame can be detected again exactly as it was.
    pub hint: SearchHint,
}

/// Where the tracker expects the pipe in the next frame. The detector searches
/// there first and falls back to the whole frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("pipetrack.SearchHint.v1")]
pub struct SearchHint {
    /// Whether the hint holds anything; a detector ignores an invalid hint.
    pub valid: bool,
    /// Expected axis angle, degrees.
    pub angle_deg: f32,
    /// Expected axis offset on the middle row, pixels.
    pub offset_px: f32,
    /// Expected width, pixels.
    pub width_px: f32,
    /// Half-width of the angle window to search, degrees.
    pub angle_tol_deg: f32,
    /// Half-width of the offset window to search (across the axis), pixels.
    pub offset_tol_px: f32,
}
