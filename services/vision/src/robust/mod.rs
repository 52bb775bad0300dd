//! The `robust` detector: pipetrack's default.
//!
//! Where the source chain binarises the whole frame with one Otsu threshold
//! and lets a Hough transform find any straight edge, this detector looks
//! for what makes a pipe a pipe:
//!
//! 1. **Colour projection** ([`project`]): one half-resolution channel along
//!    the colour direction that carries the most local contrast, normalised
//!    to a fixed spread (undoes turbidity's loss of contrast).
//! 2. **Gradients**: 7-tap Gaussian (σ 1.5; σ 4 on a projection whose
//!    pixel noise is strong, [`RobustParams::noisy_plane`]), then Sobel;
//!    edge points are the non-maximum-suppressed gradient ridges above a
//!    threshold that adapts to the frame (a percentile of the ridge
//!    strengths, never below a noise floor).
//! 3. **Signed line voting** ([`lines`]): each edge point votes near its own
//!    gradient direction, rising and falling edges apart.
//! 4. **Pairing**: a pipe is a rising and a falling line, nearly parallel
//!    (perspective may make them converge a few degrees), a plausible width
//!    apart; either order (a pipe brighter or darker than the bed).
//! 5. **Verification** on the image between and beside the pair, at stations
//!    along the axis: the interior must differ from *both* sides in the
//!    pair's sense over most of the length. Tile grout, ropes and thin lines
//!    fail the width range; a tile between two grout lines fails because the
//!    floor beyond the grout is as bright as the tile; a lone shadow edge has
//!    no partner; ripples and stripes are scored down by the runner-up ratio
//!    and by the missing cross-shading of a flat stripe. A pair whose
//!    accumulator lines look too tapered is judged again on lines fitted to
//!    its edge points (the bins are 1°). A pair too narrow where it verifies
//!    is a rope. A band through which the floor's own texture runs on (tile
//!    grout across a painted lane, ripples through a shadow: interior and
//!    flanks correlated along the axis) is part of the floor and loses most
//!    of its score; so does a band with bands like it on both sides
//!    (ripple troughs), one whose interior varies across by more than its
//!    step to the bed, and one with many lines along it inside (several
//!    ripple crests: [`Candidate::inner_lines`]). A pipe that enters across
//!    the border and ends inside the frame is judged on its own stretch
//!    when that stretch is long enough ([`RobustParams::min_end_length`]).
//!    A band that contains a narrower candidate sharing one of its edges,
//!    with the strip between at a level between that candidate's interior
//!    and the bed, is a pipe with its cast shadow and gives way to the
//!    narrower band ([`Candidate::stair`]), unless the strip has the
//!    narrower band's own colour: then the narrower band is part of the
//!    pipe (a lit cylinder's shaded half, one side of its highlight) and
//!    gives way to it ([`Candidate::part`]). Painted lane stripes come in
//!    parallel sets of one width: a band with another of the same sense,
//!    parallel and as wide beside it ranks lower ([`Candidate::lane_twin`]).
//!    The edges may spread more when the pair narrows towards the top of the
//!    frame, as perspective makes a pipe on the floor
//!    ([`RobustParams::max_perspective_ratio`]).
//! 6. **Refinement**: each edge is re-fitted to its own edge points near the
//!    middle row, in rounds that each gather the points near the previous
//!    round's line. When the verified stretch ends short of the middle row,
//!    or the band turns away just above it (a corner's elbow), both edges
//!    are followed along the band to the middle row (`Pass::walk_band`);
//!    otherwise both edges are fitted as parabolas sharing one bend (the
//!    private `bend` module), grown along the edges from those lines and
//!    refitted on the points near the middle row, and the pipe is measured
//!    by their tangents where they cross it. An edge of a band darker than
//!    the bed that is a cast shadow's soft outer edge moves in to the pipe's
//!    own, sharper rim when the strip between is flat, of the bed's colour
//!    and at a level between the bed's and the pipe's
//!    ([`RobustParams::trim_shadows`]). The convention's angle, offset
//!    and width are measured at full resolution.
//! 7. **Between the passes**: steps 1–6 run on two colour projections, and
//!    each pass's winner is ranked by its score plus the best score the
//!    other pass gave a candidate on the same two edges
//!    ([`RobustParams::cross_support`]), and on a tie (both winners the
//!    same band, each the other pass's best on it) by its own score; when
//!    both are reportable and the first lies inside the second at under
//!    half its width, the second comes first (a pipe's highlight is a band
//!    inside the pipe: [`RobustParams::prefer_outer`]). The better is
//!    measured; if it measures narrower than [`RobustParams::min_width`] at
//!    the middle row (or than its pass's smoothing resolves,
//!    [`RobustParams::min_width_sigmas`]), the other pass's winner, if
//!    reportable, is measured instead.
//!
//! A search hint from the tracker (expected angle and offset with windows)
//! makes the candidates inside the window win when they verify; otherwise the
//! whole frame is searched.

mod bend;
pub mod lines;
pub mod project;
mod worker;

use std::time::Instant;

use pipetrack_common::{geometry, Detection, Frame, PixelFormat, SearchHint, Segment, Stage, StageTimings};
use serde::{Deserialize, Serialize};

use crate::kernels::{edges, filter, morphology};
use crate::Plane;
use lines::{EdgePoint, LineVoter, Peak, Polarity};

/// Parameters of the robust detector (config section `[vision.robust]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobustParams {
    /// Smallest pipe width to accept across the axis, as a fraction of the
    /// frame width (0.03: 19 px at 640 px). Ropes and thin lines are narrower.
    pub min_width: f32,
    /// Largest pipe width to accept, as a fraction of the frame width.
    pub max_width: f32,
    /// Largest angle between the two edges (perspective taper), degrees.
    pub max_taper_deg: f32,
    /// Largest ratio of the pair's widest to narrowest width inside the frame.
    pub max_width_ratio: f32,
    /// The same for a pair within 60° of the vertical that narrows towards
    /// the top of the frame, as perspective makes a pipe on the floor seen
    /// by a forward-down camera.
    pub max_perspective_ratio: f32,
    /// Gaussian smoothing of the despeckled projection before the
    /// gradients: kernel size (an even size is taken as the next odd one,
    /// 3 to 15) and sigma (0: OpenCV's rule for the size).
    pub blur_size: usize,
    pub blur_sigma: f64,
    /// Noise of the projection (see the private `plane_noise`; grey levels of
    /// the normalised projection, whose standard deviation is 40) above
    /// which the pass smooths with `noisy_blur_sigma` instead (kernel size
    /// by OpenCV's rule for the sigma: 25 taps at 4). Heavy turbidity leaves
    /// the pipe's edges broad and the noise strong; the stronger smoothing
    /// keeps their gradient directions, and so their votes, together.
    pub noisy_plane: f32,
    pub noisy_blur_sigma: f64,
    /// Least width a pair must measure at the middle row, in multiples of
    /// the sigma its pass smoothed with (at full resolution, twice the
    /// half-resolution sigma). A line narrower than the smoothing measures
    /// about two sigmas wide whatever its true width, so below this a rope
    /// and a pipe look alike. At the defaults it binds only in a noisy pass
    /// (3 × 8 = 24 px at sigma 4; 9 px at 1.5, under `min_width`'s 19 px
    /// at 640 px).
    pub min_width_sigmas: f32,
    /// Gradient noise floor: weakest edge ridge kept (L1 Sobel of the
    /// normalised projection).
    pub min_gradient: f32,
    /// Edge points are the ridge pixels stronger than this multiple of the
    /// median gradient of the whole plane (and than `min_gradient`).
    pub edge_median_factor: f32,
    /// Fewest edge points on a line for its peak to count, as a fraction of
    /// the shorter image side.
    pub min_line_fraction: f32,
    /// Peaks per polarity taken from the accumulators.
    pub max_peaks: usize,
    /// Candidate pairs verified on the image, best first.
    pub max_verified: usize,
    /// Least interior-vs-side contrast at a station, grey levels of the
    /// normalised projection (its standard deviation is 40).
    pub min_contrast: f32,
    /// Cross-profile shading (see [`Candidate::shading`]) at and above which
    /// a band counts as fully cylinder-like; flatter bands lose up to half
    /// their score and confidence.
    pub full_shading: f32,
    /// Cross-profile shading above which a band counts as uneven (several
    /// things side by side rather than one pipe): from the first value its
    /// score and confidence fall linearly, to `uneven_penalty` times at the
    /// second.
    pub uneven_shading: (f32, f32),
    /// Factor on the score and confidence of an uneven band.
    pub uneven_penalty: f32,
    /// Fraction of the stations along the axis that must show the pipe for
    /// full confidence (less is buried or occluded).
    pub full_good_fraction: f32,
    /// Shortest stretch of the pair inside the frame worth judging, as a
    /// fraction of the shorter image side.
    pub min_visible_length: f32,
    /// Shortest stretch of a pipe that ends inside the frame (enters across
    /// the border and stops) for it to be judged on that stretch alone, as
    /// a fraction of the shorter image side.
    pub min_end_length: f32,
    /// A band whose edges both run within this angle of a tile grid's lines
    /// (modulo 90°) is taken for a lane stripe, degrees.
    pub grid_tolerance_deg: f32,
    /// Factor on the score and confidence of such a band.
    pub grid_penalty: f32,
    /// A band through which the floor's texture runs on ([`Candidate::through`],
    /// either sign) is part of the floor: from the first value of |through|
    /// its score and confidence fall linearly, to `floor_penalty` times
    /// at the second.
    pub floor_through: (f32, f32),
    /// Factor on the score and confidence of a band the floor runs through.
    pub floor_penalty: f32,
    /// A band with bands like it on both sides ([`Candidate::repeat`]) is
    /// periodic texture: from the first value its score and confidence fall
    /// linearly, to `repeat_penalty` times at the second.
    pub repeat: (f32, f32),
    /// Factor on the score and confidence of a repeated band.
    pub repeat_penalty: f32,
    /// A band whose interior repeats along its axis at a tile's pitch
    /// ([`Candidate::period`]) is a painted lane stripe, the grout between
    /// its tiles showing through the paint: from the first value its score
    /// and confidence fall linearly, to `lane_penalty` times at the second.
    pub lane_period: (f32, f32),
    /// Factor on the score and confidence of such a band.
    pub lane_penalty: f32,
    /// A band with many lines along it inside ([`Candidate::inner_lines`])
    /// spans several ripples or stripes: from the first count its score and
    /// confidence fall linearly, to `inner_lines_penalty` times at the
    /// second.
    pub inner_lines: (f32, f32),
    /// Factor on the score and confidence of such a band.
    pub inner_lines_penalty: f32,
    /// Measure [`Candidate::period`] in the other pass's projection too and
    /// take the larger, for bands that do not end in the frame: the grout
    /// across a lane often shows in one projection only (brightness, not
    /// hue), and the pass whose projection hides it can otherwise report the
    /// lane. A band that ends in view is left to its own projection (beyond
    /// its end the band is floor, and ripples there repeat as grout does).
    pub lane_period_both: bool,
    /// A band containing a nested candidate that shares one of its edges,
    /// with the strip between at this range of levels from the bed (0) to
    /// the nested band's interior (1) ([`Candidate::stair`]), is a pipe
    /// with its cast shadow taken as one: its score and confidence are
    /// multiplied by `stair_penalty`.
    pub stair: (f32, f32),
    /// Factor on the score and confidence of such a band.
    pub stair_penalty: f32,
    /// A band nested in a reportable wider candidate of the same sense,
    /// sharing one of its edges, where the strip between them has the
    /// nested band's own colour ([`Candidate::part`]: its chromaticity in
    /// this range of the way from the bed's, 0, to the nested band's, 1), is
    /// part of that wider band: a lit cylinder's shaded half, or one side of
    /// its highlight (far beyond 1 the strip is of another, more saturated
    /// colour: a painted lane beside a pipe). Its score and confidence are
    /// multiplied by `part_penalty` (not when it is the band inside the
    /// search hint's window), and the wider band is not taken for a pipe
    /// with its shadow ([`RobustParams::stair`]): a cast shadow is the bed's
    /// colour, darker.
    pub part_hue: (f32, f32),
    /// Least difference between the nested band's chromaticity and the
    /// bed's (Euclidean, over the three channels' shares of their sum) for
    /// the colours to tell (a gray frame never does).
    pub part_min_hue_gap: f32,
    /// Factor on the score and confidence of a band that is part of a
    /// wider one.
    pub part_penalty: f32,
    /// Factor on the ranking score (not the confidence) of a band with a
    /// lane twin ([`Candidate::lane_twin`]): painted lane stripes come in
    /// parallel sets of one width, a pipe seldom has a twin. 1 turns the
    /// rule off. (The winner's confidence is scaled down for texture
    /// separately, by how many parallel bands nearly as good it has.)
    pub lane_twin_penalty: f32,
    /// Confidence at or above which a pipe is reported.
    pub min_confidence: f32,
    /// Weight of the other pass's view when the two passes' winners are
    /// compared: each winner is ranked by its score plus this times the
    /// best score among the other pass's verified candidates on the same
    /// two edges (within [`CROSS_ANGLE_DEG`] and [`CROSS_RHO_PX`]). A band
    /// that both colour projections show is more likely the pipe than one
    /// that only one of them shows (a cylinder's shaded half, a lane beside
    /// the pipe). 0 compares the winners by their own scores. When both
    /// winners are one band, each the other pass's best on its edges, the
    /// sums are equal: the winner its own pass scored higher (the pass that
    /// sees the band more clearly) comes first.
    pub cross_support: f32,
    /// When both passes' winners are reportable and the first-ranked lies
    /// inside the other (edges within 6° of the other's, both inside it by
    /// at least 2 half-resolution px, under half its width), try the outer
    /// first: a pipe's specular highlight is a bright band inside the pipe,
    /// and the projection that shows it best may not show the pipe's edges.
    /// (A band around a pipe, such as the pipe with its cast shadow, is at
    /// least half as wide as the pipe, so it is not taken.)
    pub prefer_outer: bool,
    /// Rows around the middle row used to refine the edges, as a fraction of
    /// the frame height (each side).
    pub refine_band: f32,
    /// A curved pipe's edges are followed when their straight part ends
    /// farther than this from the middle row, and its tangent is fitted
    /// within it, as a fraction of the frame height (each side).
    pub walk_band: f32,
    /// Measure the pipe by both edges fitted as parabolas sharing one bend,
    /// at their tangents where they cross the middle row (the refined
    /// straight edges seed the fit), where the band is not walked to the
    /// middle row (`walk_band`); off, the refined straight edges are
    /// measured as they are.
    pub fit_bends: bool,
    /// How many of a pass's verified pairs (in the order they were verified,
    /// strongest edges first) are also tried as one bent band: both edges
    /// grown as parabolas sharing one bend along the edge points, verified
    /// along the curve, and kept in place of the straight pair when they
    /// score higher (see the private `Pass::try_bend`). 0 verifies straight
    /// pairs only.
    pub bent_candidates: usize,
    /// Trim a cast shadow off the measured band of a pipe darker than the
    /// bed (in the frame's own levels): after the refit (and the bend fit),
    /// each edge moves inward to a stronger falling step when the strip it
    /// cuts off is flat, at a level between the bed's and the pipe's, and
    /// of the bed's colour (see the private `Pass::shadow_step`). A walked
    /// band is not trimmed (each of its edges is the strongest step of the
    /// pair's sense near where the band puts it; trimming it as well was
    /// not tried). Off, the edges are measured as fitted.
    pub trim_shadows: bool,
}

impl Default for RobustParams {
    fn default() -> Self {
        Self {
            min_width: 0.03,
            max_width: 0.3,
            max_taper_deg: 8.0,
            max_width_ratio: 1.8,
            max_perspective_ratio: 3.0,
            blur_size: 7,
            blur_sigma: 1.5,
            noisy_plane: 18.0,
            noisy_blur_sigma: 4.0,
            min_width_sigmas: 3.0,
            min_gradient: 16.0,
            edge_median_factor: 1.8,
            min_line_fraction: 0.06,
            max_peaks: 24,
            max_verified: 20,
            min_contrast: 5.0,
            full_shading: 0.25,
            uneven_shading: (1.2, 2.0),
            uneven_penalty: 0.3,
            full_good_fraction: 0.6,
            min_visible_length: 0.45,
            min_end_length: 0.6,
            grid_tolerance_deg: 2.0,
            grid_penalty: 0.5,
            floor_through: (0.25, 0.45),
            floor_penalty: 0.2,
            repeat: (0.4, 0.7),
            repeat_penalty: 0.3,
            lane_period: (0.35, 0.5),
            lane_penalty: 0.2,
            inner_lines: (8.0, 14.0),
            inner_lines_penalty: 0.5,
            lane_period_both: true,
            stair: (0.15, 0.65),
            stair_penalty: 0.3,
            part_hue: (0.7, 1.5),
            part_min_hue_gap: 0.005,
            part_penalty: 0.5,
            lane_twin_penalty: 0.5,
            min_confidence: 0.45,
            cross_support: 1.0,
            prefer_outer: true,
            refine_band: 0.21,
            walk_band: 0.06,
            fit_bends: true,
            bent_candidates: 3,
            trim_shadows: true,
        }
    }
}

/// A candidate pipe: two accumulator peaks and what verification said of
/// them (exposed for diagnostics through [`RobustDetector::candidates`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Candidate {
    /// The left and right edge lines (half-resolution plane).
    pub left: LineHalf,
    pub right: LineHalf,
    /// +1 when the pipe is brighter than the bed, −1 when darker.
    pub sign: f32,
    /// Votes of the weaker edge.
    pub votes: u32,
    /// Votes of the stronger edge.
    pub votes_strong: u32,
    /// Fraction of valid stations where the interior differs from both sides.
    pub good_fraction: f32,
    /// Median of the smaller interior-vs-side contrast, grey levels.
    pub contrast: f32,
    /// Smaller of the two edges' vote coverage (votes / visible length).
    pub coverage: f32,
    /// Range of the interior's (3-tap smoothed) cross profile in the frame's
    /// own grey levels, relative to the interior-vs-bed contrast there: a
    /// shaded cylinder varies across, a painted stripe is flat (about 0).
    pub shading: f32,
    /// Whether both edges run along a tile grid seen in the frame.
    pub grid_aligned: bool,
    /// Correlation of the band's interior with the floor beside it along
    /// the axis, in the unsmoothed projection (the rule is documented on the
    /// private `Pass::floor_through`):
    /// near 1 when the floor's own texture (tile grout, ripples crossing
    /// it) runs on through the band, as through a painted lane stripe or a
    /// shadow; near 0 for a pipe, which hides the floor.
    pub through: f32,
    /// Length of the pipe's stretch when it ends inside the frame (judged
    /// on that stretch alone, see the private `Pass::verify`), half-resolution px.
    pub ends_in_frame: Option<f32>,
    /// The weaker side's best band of the same width and sense beside the
    /// pair, relative to the pair's own contrast (see the private `Pass::repeats`):
    /// near 1 on ripples and other periodic texture, near 0 for a pipe.
    pub repeat: f32,
    /// Where the strip between this band's edge and the inner edge of a
    /// nested candidate sharing its other edge lies between that
    /// candidate's interior (1) and the bed beyond (0), see
    /// the private `Pass::strip`; 0 without such a candidate or outside
    /// [`RobustParams::stair`]. Between the two
    /// (a staircase: a pipe and its cast shadow taken as one band) the band
    /// is scored down in favour of the nested one, unless the strip has the
    /// nested band's colour ([`Candidate::part`]).
    pub stair: f32,
    /// Where the colour of the strip between this band's edge and the edge
    /// of a wider candidate that shares its other edge lies between the
    /// bed's beyond (0) and this band's interior (1), in chromaticity (see
    /// the private `Pass::strip`); the largest over such wider candidates
    /// within [`RobustParams::part_hue`], 0 when there is none. Such a band
    /// is part of the wider one and is scored down.
    pub part: f32,
    /// Whether another verified band of this pass is its lane twin: of the
    /// same sense, separate from it (not overlapping), both edges within
    /// [`LANE_TWIN_ANGLE_DEG`] of this band's, its width within
    /// [`LANE_TWIN_WIDTH`] of this band's, and scoring at least
    /// [`LANE_TWIN_SCORE`] of this band's score (both as they stood before
    /// the rule). Such a band's score is scaled by
    /// [`RobustParams::lane_twin_penalty`].
    pub lane_twin: bool,
    /// How regularly the band's interior repeats along its axis at a tile's
    /// pitch, in the frame's own grey levels (the rule is documented on the
    /// private `Pass::interior_period`): near 1 for a painted lane stripe
    /// with grout lines across it, near 0 for a pipe. With
    /// [`RobustParams::lane_period_both`], the larger of its values in the
    /// two passes' projections.
    pub period: f32,
    /// How many of the pass's peak lines (either polarity, at least half as
    /// strong as the weaker edge) run along the band inside it: a pipe's
    /// interior holds a few at most (a highlight's two edges, a growth
    /// patch's), a band spanning several ripple crests holds two per
    /// crest.
    pub inner_lines: u32,
    /// Whether `through`, `repeat`, `period` and `inner_lines` were
    /// measured (only the best few are).
    pub floor_checked: bool,
    /// Rows (centred, half resolution, top first) of the longest stretch of
    /// good stations along the axis (single failing stations bridged).
    pub good_rows: [f32; 2],
    /// Whether the pair lies in the search hint's window.
    pub in_hint: bool,
    /// The band's bend: each edge is its line plus `bend·(t + bend_t0)²`
    /// px across the axis at `t` px up the axis from its midpoint (see
    /// [`Candidate::axis`]); 0 for a straight band.
    pub bend: f32,
    /// See `bend`.
    pub bend_t0: f32,
    /// Ranking score (not saturating): good fraction × contrast × √coverage.
    pub score: f32,
    /// The confidence verification gave it, before the texture penalty.
    pub confidence: f32,
}

impl Candidate {
    /// The convention's measurement of this pair, unrefined, for a
    /// `width`×`height` frame (the half-resolution lines mapped to full
    /// resolution); `None` for horizontal pairs.
    pub fn measure(&self, width: usize, height: usize) -> Option<geometry::PipeMeasure> {
        let (w, h) = (width / 2, height / 2);
        let seg = |l: &LineHalf| {
            let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
            let (nx, ny) = l.normal();
            let (px, py) = (cx + nx * l.rho, cy + ny * l.rho);
            [px - 100.0 * ny, py + 100.0 * nx, px + 100.0 * ny, py - 100.0 * nx].map(|v| v as f64 * 2.0 + 0.5)
        };
        geometry::measure_from_edges(seg(&self.left), seg(&self.right), width, height)
    }

    /// The pair's axis in centred half-resolution coordinates: the unit
    /// direction up along it (at the mean of the two edges' angles) and the
    /// midpoint of the two edges' points nearest the centre.
    fn axis(&self) -> ((f32, f32), (f32, f32)) {
        let a = mean_angle(self.left.angle, self.right.angle).to_radians();
        let (nl, nr) = (self.left.normal(), self.right.normal());
        let mid = (
            (nl.0 * self.left.rho + nr.0 * self.right.rho) / 2.0,
            (nl.1 * self.left.rho + nr.1 * self.right.rho) / 2.0,
        );
        ((a.sin(), -a.cos()), mid)
    }

    /// The pair's stations along its axis (see [`Stations::at`]), with the
    /// axis and the edges' normals worked out once.
    fn stations(&self) -> Stations {
        let (up, mid) = self.axis();
        Stations {
            up,
            mid,
            left: (self.left.normal(), self.left.rho),
            right: (self.right.normal(), self.right.rho),
            bend: self.bend,
            bend_t0: self.bend_t0,
        }
    }
}

/// A line in the half-resolution plane: angle bin's normal and ρ.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LineHalf {
    /// Angle from the vertical, degrees.
    pub angle: f32,
    /// Distance from the centre along the normal (cos a, sin a), pixels.
    pub rho: f32,
}

impl LineHalf {
    /// The same line with its angle brought within 90° of `angle` (for
    /// lines near ±90°, which may sit on either side of the wrap): ±180°
    /// with ρ negated when it is further.
    fn beside(self, angle: f32) -> LineHalf {
        let d = self.angle - angle;
        if d > 90.0 {
            LineHalf {
                angle: self.angle - 180.0,
                rho: -self.rho,
            }
        } else if d < -90.0 {
            LineHalf {
                angle: self.angle + 180.0,
                rho: -self.rho,
            }
        } else {
            self
        }
    }

    fn normal(&self) -> (f32, f32) {
        let a = self.angle.to_radians();
        (a.cos(), a.sin())
    }

    /// Whether `other` lies within `max_deg` of this line's angle (modulo
    /// 180°) and `max_rho` px of its ρ, both strictly.
    fn near(&self, other: &LineHalf, max_deg: f64, max_rho: f32) -> bool {
        geometry::angle_diff_deg(self.angle as f64, other.angle as f64).abs() < max_deg
            && (self.rho - other.rho).abs() < max_rho
    }
}

/// A pair's axis (unit direction up it and its midpoint, as
/// [`Candidate::axis`]) and its two edge lines (unit normal and ρ), for
/// walking stations along the axis.
#[derive(Clone, Copy, Debug)]
struct Stations {
    up: (f32, f32),
    mid: (f32, f32),
    left: ((f32, f32), f32),
    right: ((f32, f32), f32),
    bend: f32,
    bend_t0: f32,
}

impl Stations {
    /// The direction across the axis, to the right.
    fn across(&self) -> (f32, f32) {
        (-self.up.1, self.up.0)
    }

    /// Where `edge` (a line's unit normal and ρ) crosses the station lines,
    /// px along [`Self::across`] before the bend: `a + b·t` at the station
    /// `t` px up the axis, as `(a, b)`.
    fn edge_across(&self, (n, rho): ((f32, f32), f32)) -> (f32, f32) {
        let m = self.across();
        let a = crossing(n, rho, self.mid, m);
        let b = crossing(n, rho, (self.mid.0 + self.up.0, self.mid.1 + self.up.1), m) - a;
        (a, b)
    }

    /// The station `t` px up the axis: its point on the axis and where its
    /// cross line meets the left and the right edge line, px along
    /// [`Self::across`].
    fn at(&self, t: f32) -> ((f32, f32), f32, f32) {
        let p = (self.mid.0 + t * self.up.0, self.mid.1 + t * self.up.1);
        let m = self.across();
        let off = self.bend * (t + self.bend_t0) * (t + self.bend_t0);
        (
            p,
            crossing(self.left.0, self.left.1, p, m) + off,
            crossing(self.right.0, self.right.1, p, m) + off,
        )
    }
}

/// The robust detector and its reusable buffers.
///
/// It runs the whole search on up to two projections of the frame (the first
/// and second principal colour directions, see [`project`]) and keeps the
/// better pipe, each pass's winner counted with the other pass's view of it
/// (module doc, step 7): a pipe that differs from the bed in hue more than
/// in brightness shows in the second.
#[derive(Debug, Default)]
pub struct RobustDetector {
    params: RobustParams,
    passes: [Pass; 2],
    /// Runs the second pass beside the first (`None`: one after the other).
    worker: Option<worker::PassWorker>,
    /// Scratch of the projections' choice, and the frame's 2×2 block sums
    /// both passes project and sample.
    scratch: project::Scratch,
    sums: project::BlockSums,
    /// How many passes ran on the last frame, and which one won.
    used: usize,
    chosen: usize,
}

/// One projection's search: its planes, edge points, votes and candidates.
#[derive(Debug, Default)]
struct Pass {
    proj: Plane,
    despeck: Plane,
    morph: Plane,
    smooth: Plane,
    blur: filter::GaussianScratch,
    /// The same for `noisy_blur_sigma` (each keeps its own kernel, so a
    /// pass that switches between the two does not rebuild one per frame).
    blur_noisy: filter::GaussianScratch,
    gx: edges::I16Plane,
    gy: edges::I16Plane,
    mag: Vec<u16>,
    /// One row's edge-point flags (scratch for [`nms_row`]).
    keep: Vec<u8>,
    points: Vec<EdgePoint>,
    voter: LineVoter,
    peaks: Vec<Peak>,
    candidates: Vec<Candidate>,
    fit: Vec<(f32, f32)>,
    /// Peak lines refined on this frame: (peak line, rising, refined).
    refined: Vec<(LineHalf, bool, LineHalf)>,
    /// Edge points near a line being refined (centred coordinates).
    near: Vec<(f32, f32)>,
    /// Edge points near a pair being fitted as a bend (`bend::fit_bend`).
    corridor: bend::Corridor,
    verified: usize,
    /// The tile grid seen in this pass's projection (angle modulo 90°).
    grid: Option<f32>,
    /// The Gaussian sigma the last search smoothed with (half-resolution
    /// px).
    sigma: f64,
}

impl RobustDetector {
    /// A detector with the given parameters, on the caller's thread.
    pub fn new(params: RobustParams) -> Self {
        Self::with_threads(params, 1)
    }

    /// A detector with the given parameters that runs its two colour passes
    /// on two threads when `threads` ≥ 2 (the caller's and one worker,
    /// started here; the result does not depend on it). If the worker cannot
    /// be started, it runs on the caller's thread and says so in the log.
    pub fn with_threads(params: RobustParams, threads: usize) -> Self {
        let worker = if threads >= 2 {
            match worker::PassWorker::start() {
                Ok(w) => Some(w),
                Err(e) => {
                    tracing::warn!("robust detector: no worker thread ({e}); running on one thread");
                    None
                }
            }
        } else {
            None
        };
        Self {
            params,
            worker,
            ..Default::default()
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &RobustParams {
        &self.params
    }

    /// How many projections were searched on the last frame (1 for gray
    /// frames, else 2).
    pub fn passes(&self) -> usize {
        self.used
    }

    /// The projection whose pipe was chosen on the last frame.
    pub fn chosen_pass(&self) -> usize {
        self.chosen
    }

    /// The candidates verified in pass `k` of the last frame, best first.
    pub fn candidates(&self, k: usize) -> &[Candidate] {
        &self.passes[k].candidates[..self.passes[k].verified]
    }

    /// The accumulator peaks of pass `k` of the last frame, strongest first.
    pub fn peaks(&self, k: usize) -> &[Peak] {
        &self.passes[k].peaks
    }

    /// The best score pass `k` gave a verified candidate on the same two
    /// edges as `c` in the last frame (what [`RobustParams::cross_support`]
    /// weighs; for diagnostics).
    pub fn support(&self, k: usize, c: &Candidate) -> f32 {
        self.passes[k].support_for(c)
    }

    /// How many verified candidates of pass `k` in the last frame are
    /// twins of `c`: separate, parallel and nearly as good (the texture
    /// test that scales a winner's confidence; for diagnostics).
    pub fn twins(&self, k: usize, c: &Candidate) -> usize {
        self.passes[k].twins(c)
    }

    /// The tile grid pass `k` saw in the last frame: its lines' angle
    /// modulo 90°, in −90..0 (for diagnostics).
    pub fn tile_grid(&self, k: usize) -> Option<f32> {
        self.passes[k].grid
    }

    /// The edge points of pass `k` of the last frame (half-resolution plane).
    pub fn edge_points(&self, k: usize) -> &[EdgePoint] {
        &self.passes[k].points
    }

    /// The normalised half-resolution projection of pass `k` of the last frame.
    pub fn projection(&self, k: usize) -> &Plane {
        &self.passes[k].proj
    }

    /// Detects the pipe in `frame`, searching the `hint` window first when it
    /// is valid. The result depends only on the frame, the parameters and the
    /// hint; buffers are reused, so steady-state calls do not allocate.
    pub fn detect(&mut self, frame: &Frame, hint: Option<&SearchHint>) -> Detection {
        let mut det = Detection {
            seq: frame.meta().seq,
            timestamp_ns: frame.meta().timestamp_ns,
            width: frame.meta().width,
            height: frame.meta().height,
            ..Default::default()
        };
        let mut laps = Laps::start();
        let projections = project::choose_projections(frame, &mut self.scratch);
        self.sums.compute(frame);
        self.used = if frame.meta().format == PixelFormat::Gray8 {
            1
        } else {
            2
        };
        laps.lap(Stage::Gray);
        det.timings = laps.timings;
        let hint_half = hint
            .filter(|h| h.valid)
            .map(|h| half_res_hint(h, frame.width(), frame.height()));
        let params = &self.params;
        let sums = &self.sums;
        // Each pass searches its own projection and reads the other's too
        // (`lane_period_both`).
        let search = |pass: &mut Pass, own: &project::Projection, other: Option<&project::Projection>| {
            pass.run(params, sums, own, other, hint_half)
        };
        let [first, second] = &mut self.passes;
        let [p0, p1] = &projections;
        let results = match (&mut self.worker, self.used) {
            (Some(worker), 2) => {
                let (a, b) = worker.join(
                    || search(first, p0, Some(p1)),
                    worker::Job::new(second, params, sums, *p1, Some(*p0), hint_half),
                );
                [Some(a), Some(b)]
            }
            (_, 2) => [Some(search(first, p0, Some(p1))), Some(search(second, p1, Some(p0)))],
            _ => [Some(search(first, p0, None)), None],
        };
        // Stage times are summed over the passes (CPU time; with two
        // threads the wall time is shorter). The passes' winners are tried
        // best first, the other pass's view of each counted
        // (`cross_support`), then by its own score; on a tie the first pass.
        let mut winners: [Option<(Candidate, Rank)>; 2] = [None, None];
        for (k, (found, timings)) in results.into_iter().flatten().enumerate() {
            for stage in Stage::ALL {
                det.timings.add(stage, timings.us[stage as usize]);
            }
            if let Some(c) = found {
                let support = if self.used == 2 {
                    self.passes[1 - k].support_for(&c)
                } else {
                    0.0
                };
                winners[k] = Some((c, rank(&c, support, &self.params)));
            }
        }
        let mut order = match &winners {
            [Some(a), Some(b)] if b.1 > a.1 => [1, 0],
            _ => [0, 1],
        };
        // A reportable winner inside the other's reportable winner, under
        // half its width, is a highlight on that pipe (`prefer_outer`).
        if let [Some((a, (a_ok, ..))), Some((b, (b_ok, ..)))] = &winners {
            let (first, second) = if order[0] == 0 { (a, b) } else { (b, a) };
            if self.params.prefer_outer && *a_ok && *b_ok && nested_in(first, second) {
                order.swap(0, 1);
            }
        }
        let mut laps = Laps::start();
        let tried = order.into_iter().filter_map(|k| winners[k].map(|(c, _)| (k, c)));
        for (i, (k, c)) in tried.enumerate() {
            if c.confidence < self.params.min_confidence {
                if i == 0 {
                    self.chosen = k;
                    det.confidence = c.confidence;
                }
                break;
            }
            self.chosen = k;
            self.passes[k].finish(&self.params, &self.sums, &c, frame.width(), frame.height(), &mut det);
            // The pair's width range applies to the measurement too: a pair
            // that verified at a plausible width somewhere but measures
            // narrower at the middle row is a rope or a thin line there, not
            // a pipe; the other pass's winner, if reportable, is tried next.
            // So does the smoothing's own width (`min_width_sigmas`).
            let blur_width = self.params.min_width_sigmas * 2.0 * self.passes[k].sigma as f32;
            if det.width_px >= (self.params.min_width * frame.width() as f32).max(blur_width) {
                break;
            }
            det.found = false;
            det.edges = Default::default();
            (det.angle_deg, det.offset_px, det.width_px) = (0.0, 0.0, 0.0);
        }
        laps.lap(Stage::Pick);
        det.timings.add(Stage::Pick, laps.timings.us[Stage::Pick as usize]);
        det
    }
}

/// Per-stage time of one thread's work: each [`lap`](Self::lap) charges the
/// time since the previous one to a stage.
struct Laps {
    clock: Instant,
    timings: StageTimings,
}

impl Laps {
    fn start() -> Self {
        Laps {
            clock: Instant::now(),
            timings: StageTimings::default(),
        }
    }

    fn lap(&mut self, stage: Stage) {
        let now = Instant::now();
        self.timings.add(stage, (now - self.clock).as_secs_f32() * 1e6);
        self.clock = now;
    }
}

/// The accepted pair widths in the half-resolution plane of width `w_half`.
fn width_range(p: &RobustParams, w_half: usize) -> (f32, f32) {
    (p.min_width * w_half as f32, p.max_width * w_half as f32)
}

/// The frame's own grey levels in a pass's projection (unclamped), for
/// sampling.
struct Raw<'a> {
    blocks: project::BlockSampler<'a>,
}

impl Raw<'_> {
    /// The block value at centred half-resolution (x, y) of a plane centred
    /// on (`cx`, `cy`) (nearest pixel); `None` outside the frame.
    fn at(&self, cx: f32, cy: f32, x: f32, y: f32) -> Option<f32> {
        let (xi, yi) = ((x + cx).round(), (y + cy).round());
        if xi < 0.0 || yi < 0.0 {
            return None;
        }
        self.blocks.at(xi as usize, yi as usize)
    }
}

/// A pass winner's [`rank`]: (reportable, score + weighted support, score),
/// compared in that order.
type Rank = (bool, f32, f32);

/// How a pass's winner is compared with the other pass's: reportable first,
/// then by its score plus `cross_support` times the other pass's `support`
/// for it (see [`Pass::support_for`]), then by its own score. (Two winners
/// on one band, each the other pass's best on its edges, tie on the sum:
/// s₀ + s₁ either way.)
fn rank(c: &Candidate, support: f32, params: &RobustParams) -> Rank {
    (
        c.confidence >= params.min_confidence,
        c.score + params.cross_support * support,
        c.score,
    )
}

impl Pass {
    /// The best score among this pass's verified candidates on the same two
    /// edges as `c` (each within [`CROSS_ANGLE_DEG`] and [`CROSS_RHO_PX`]),
    /// 0 when there is none. The polarity is not compared: the two
    /// projections may see the pipe with opposite signs.
    fn support_for(&self, c: &Candidate) -> f32 {
        let same = |x: &LineHalf, y: &LineHalf| x.near(y, CROSS_ANGLE_DEG as f64, CROSS_RHO_PX);
        self.candidates[..self.verified]
            .iter()
            .filter(|d| same(&d.left, &c.left) && same(&d.right, &c.right))
            .map(|d| d.score)
            .fold(0.0, f32::max)
    }

    /// How many of this pass's verified candidates are twins of `c`:
    /// separate from it (not [`overlaps`]), parallel to it (left edges
    /// within 4°) and scoring at least 0.6 of its score.
    fn twins(&self, c: &Candidate) -> usize {
        self.candidates[..self.verified]
            .iter()
            .filter(|d| {
                !overlaps(d, c)
                    && geometry::angle_diff_deg(d.left.angle as f64, c.left.angle as f64).abs() < 4.0
                    && d.score >= 0.6 * c.score
            })
            .count()
    }

    /// [`search`](Self::search) with its own stage times.
    fn run(
        &mut self,
        params: &RobustParams,
        sums: &project::BlockSums,
        projection: &project::Projection,
        other: Option<&project::Projection>,
        hint: Option<HintHalf>,
    ) -> (Option<Candidate>, StageTimings) {
        let mut laps = Laps::start();
        self.verified = 0;
        let found = self.search(params, sums, projection, other, hint, &mut laps);
        (found, laps.timings)
    }

    /// The search on one projection, up to the best candidate; `other` is
    /// the other pass's projection, where there is one.
    fn search(
        &mut self,
        params: &RobustParams,
        sums: &project::BlockSums,
        projection: &project::Projection,
        other: Option<&project::Projection>,
        hint: Option<HintHalf>,
        laps: &mut Laps,
    ) -> Option<Candidate> {
        project::project_downsample(sums, projection, &mut self.proj);
        laps.lap(Stage::Gray);
        let (w, h) = (self.proj.width(), self.proj.height());
        if w < 8 || h < 8 {
            return None;
        }
        self.grid = tile_grid(&self.proj, &mut self.gx, &mut self.gy);
        // Marine snow and gravel: bright and dark specks up to 3×3 half-res
        // pixels go (opening, then closing); straight steps are unchanged.
        // (So do tile grout lines: the grid was looked for above.)
        morphology::open3x3(&self.proj, &mut self.despeck, &mut self.morph);
        morphology::dilate3x3(&self.despeck, &mut self.morph);
        morphology::erode3x3(&self.morph, &mut self.despeck);
        // A noisy plane (heavy turbidity, strong sensor noise, JPEG) is
        // smoothed harder, so its gradient directions hold along an edge.
        let (ksize, sigma, scratch) = if plane_noise(&self.proj) > params.noisy_plane {
            let sigma = params.noisy_blur_sigma;
            (filter::gaussian_ksize(0, sigma), sigma, &mut self.blur_noisy)
        } else {
            ((params.blur_size | 1).clamp(3, 15), params.blur_sigma, &mut self.blur)
        };
        self.sigma = sigma;
        filter::gaussian_blur(&self.despeck, &mut self.smooth, ksize, sigma, scratch);
        laps.lap(Stage::Smooth);
        self.find_edge_points(params);
        self.corridor
            .load(&self.points, ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0));
        laps.lap(Stage::Edges);
        self.voter.reset(w, h);
        self.voter.vote(&self.points);
        self.voter.finish();
        // Smoothed votes: 2 per point of a clean line.
        let min_votes = 2 * (h.min(w) as f32 * params.min_line_fraction) as u32;
        self.voter.peaks(min_votes, 2 * params.max_peaks, &mut self.peaks);
        laps.lap(Stage::Lines);
        let best = self.best_candidate(
            params,
            hint,
            &Raw {
                blocks: project::BlockSampler::new(sums, projection),
            },
            other.map(|p| project::BlockSampler::new(sums, p).weights()),
        );
        laps.lap(Stage::Pick);
        best
    }

    /// Sobel on the smoothed plane, non-maximum suppression, adaptive
    /// threshold; fills `self.points`.
    fn find_edge_points(&mut self, params: &RobustParams) {
        let (w, h) = (self.smooth.width(), self.smooth.height());
        edges::sobel3x3(&self.smooth, &mut self.gx, &mut self.gy, edges::SobelBorder::Replicate);
        let (gx, gy) = (self.gx.data(), self.gy.data());
        self.mag.clear();
        self.mag
            .extend(gx.iter().zip(gy).map(|(&a, &b)| a.unsigned_abs() + b.unsigned_abs()));
        // Threshold: a multiple of the median gradient over the whole plane
        // (mostly bed: the frame's noise and texture level), never below the
        // floor.
        // (Four interleaved histograms, so runs of equal values do not stall
        // on one counter.)
        let mut hists = [[0u32; 256]; 4];
        let mut quads = self.mag.chunks_exact(4);
        for q in &mut quads {
            for (h, &m) in hists.iter_mut().zip(q) {
                h[(m >> 2).min(255) as usize] += 1;
            }
        }
        for &m in quads.remainder() {
            hists[0][(m >> 2).min(255) as usize] += 1;
        }
        let mut hist = [0u32; 256];
        for (b, n) in hist.iter_mut().enumerate() {
            *n = hists.iter().map(|h| h[b]).sum();
        }
        let median = ((median_bin(&hist) as u16) << 2) + 2;
        let floor = params.min_gradient as u16;
        let cut = (median as f32 * params.edge_median_factor) as u16;
        let thresh = cut.max(floor);
        self.points.clear();
        self.keep.clear();
        self.keep.resize(w, 0);
        for y in 2..h - 2 {
            nms_row(&self.mag, gx, gy, w, y, thresh, &mut self.keep);
            // Mostly zeros: look at 8 flags at a time.
            for (c, chunk) in self.keep.chunks(8).enumerate() {
                if chunk.iter().fold(0, |a, &k| a | k) == 0 {
                    continue;
                }
                for (j, _) in chunk.iter().enumerate().filter(|(_, &k)| k != 0) {
                    let x = 8 * c + j;
                    let i = y * w + x;
                    self.points.push(EdgePoint {
                        x: x as f32,
                        y: y as f32,
                        gx: gx[i] as f32,
                        gy: gy[i] as f32,
                    });
                }
            }
        }
    }

    /// Pairs the peaks, verifies the best pairs on the image, and returns the
    /// most confident (hinted candidates first when they verify). `raw` reads
    /// the frame in this pass's projection; `other` is the other pass's
    /// projection's plane weights (for [`RobustParams::lane_period_both`]).
    fn best_candidate(
        &mut self,
        params: &RobustParams,
        hint: Option<HintHalf>,
        raw: &Raw,
        other: Option<[f32; 3]>,
    ) -> Option<Candidate> {
        let p = params;
        let (min_w, max_w) = width_range(p, self.proj.width());
        self.candidates.clear();
        self.verified = 0;
        for (i, a) in self.peaks.iter().enumerate() {
            for b in &self.peaks[i + 1..] {
                if a.polarity == b.polarity {
                    continue;
                }
                let (la, lb) = (
                    LineHalf {
                        angle: a.angle_deg(),
                        rho: a.rho,
                    },
                    LineHalf {
                        angle: b.angle_deg(),
                        rho: b.rho,
                    },
                );
                let Some((left, right, left_pol)) = order_pair(la, a.polarity, lb) else {
                    continue;
                };
                if geometry::angle_diff_deg(left.angle as f64, right.angle as f64).abs() > p.max_taper_deg as f64 {
                    continue;
                }
                let width = pair_width(&left, &right);
                if width < min_w || width > max_w {
                    continue;
                }
                let sign = if left_pol == Polarity::Rising { 1.0 } else { -1.0 };
                let in_hint = hint.is_some_and(|h| h.contains(&left, &right));
                self.candidates.push(Candidate {
                    left,
                    right,
                    sign,
                    votes: a.votes.min(b.votes),
                    votes_strong: a.votes.max(b.votes),
                    in_hint,
                    ..Default::default()
                });
            }
        }
        // Verify the strongest pairs (and every hinted one among the
        // strongest few dozen): hinted first, then by the weaker edge's
        // votes, then by the stronger edge's, then by the lines themselves
        // (see `candidate_order`).
        self.candidates.sort_unstable_by(candidate_order);
        let n = self.candidates.len().min(params.max_verified);
        self.verified = n;
        self.refined.clear();
        for i in 0..n {
            let mut c = self.candidates[i];
            self.verify(params, raw, &mut c);
            if c.score == 0.0 {
                // The accumulator's lines are good to a bin or two, which
                // can make a pipe's edges look tapered: try again on lines
                // fitted to their points.
                let mut r = c;
                r.left = self.refined_line(&c.left, c.sign > 0.0);
                r.right = self.refined_line(&c.right, c.sign < 0.0);
                let taper = geometry::angle_diff_deg(r.left.angle as f64, r.right.angle as f64).abs();
                let width = pair_width(&r.left, &r.right);
                if (r.left != c.left || r.right != c.right)
                    && taper <= p.max_taper_deg as f64
                    && width >= min_w
                    && width <= max_w
                {
                    self.verify(params, raw, &mut r);
                    if r.score > 0.0 {
                        c = r;
                    }
                }
            }
            self.candidates[i] = c;
        }
        // A bending pipe's edges are curves: its straight pair verifies
        // only where the lines touch them, and its votes spread over many
        // lines. The strongest pairs are also tried as bent bands.
        for i in 0..n.min(params.bent_candidates) {
            self.try_bend(params, raw, i, (min_w, max_w));
        }
        // A tiled floor: bands along its grid are painted lane stripes far
        // more often than pipes.
        if let Some(grid) = self.grid {
            for c in &mut self.candidates[..n] {
                let off = |a: f32| (a - grid).rem_euclid(90.0).min(90.0 - (a - grid).rem_euclid(90.0));
                if off(c.left.angle) <= params.grid_tolerance_deg && off(c.right.angle) <= params.grid_tolerance_deg {
                    c.grid_aligned = true;
                    c.score *= params.grid_penalty;
                    c.confidence *= params.grid_penalty;
                }
            }
        }
        // Bands inside bands, sharing one edge: the strip between the inner
        // band's other edge and the outer band's tells what they are.
        // - The strip has the inner band's colour: both are one pipe, the
        //   inner band a part of it (a lit cylinder's shaded half, one side
        //   of its highlight), and gives way (`part_hue`).
        // - Otherwise, a pipe and its cast shadow side by side, darker (or
        //   brighter) than the bed in steps: the strip is at a level between
        //   the pipe's and the bed's, and the edge between them is about as
        //   strong as the outer one (`STAIR_MIN_VOTES`). The outer band gives
        //   way (`stair`).
        let sums = raw.blocks.sums();
        for i in 0..n {
            let a = self.candidates[i];
            if a.score <= 0.0 {
                continue;
            }
            let wa = pair_width(&a.left, &a.right);
            let same = |x: &LineHalf, y: &LineHalf| (x.angle - y.angle).abs() <= 1.0 && (x.rho - y.rho).abs() <= 1.5;
            let mut stair = 0f32;
            for j in 0..n {
                let b = self.candidates[j];
                if b.score <= 0.0 || b.sign != a.sign {
                    continue;
                }
                let wb = pair_width(&b.left, &b.right);
                if wb > (1.0 - STAIR_MIN_STRIP) * wa || wb < PART_MIN_INNER * wa {
                    continue;
                }
                let right_strip = if same(&a.left, &b.left) {
                    true
                } else if same(&a.right, &b.right) {
                    false
                } else {
                    continue;
                };
                // Only a reportable band takes over from its part, and never
                // from the band the tracker follows. (The colours are read
                // only then.)
                let mut strip = None;
                if a.confidence >= params.min_confidence && !b.in_hint {
                    let measured = self.strip(sums, &a, &b, right_strip, Some(params.part_min_hue_gap));
                    let own_colour = |t: &f32| (params.part_hue.0..=params.part_hue.1).contains(t);
                    if let Some(hue) = measured.hue.filter(own_colour) {
                        let part = &mut self.candidates[j].part;
                        *part = part.max(hue);
                        continue;
                    }
                    strip = Some(measured);
                }
                if wb < STAIR_MIN_INNER * wa {
                    continue;
                }
                // The pipe's own edge (an occluding contour) is sharper than
                // the shadow's far edge (a penumbra): about as many votes or
                // more. Shading across a lit pipe makes inner lines far
                // weaker than its rims.
                let (inner_edge, outer_edge, rising) = if right_strip {
                    (&b.right, &a.right, a.sign < 0.0)
                } else {
                    (&b.left, &a.left, a.sign > 0.0)
                };
                if (self.line_votes(inner_edge, rising) as f32)
                    < STAIR_MIN_VOTES * self.line_votes(outer_edge, rising) as f32
                {
                    continue;
                }
                let strip = strip.unwrap_or_else(|| self.strip(sums, &a, &b, right_strip, None));
                if let Some(f) = strip.level {
                    if (params.stair.0..=params.stair.1).contains(&f) {
                        stair = stair.max(f);
                    }
                }
            }
            let c = &mut self.candidates[i];
            c.stair = stair;
            if stair > 0.0 {
                c.score *= params.stair_penalty;
                c.confidence *= params.stair_penalty;
            }
        }
        for c in self.candidates[..n].iter_mut().filter(|c| c.part > 0.0) {
            c.score *= params.part_penalty;
            c.confidence *= params.part_penalty;
        }
        // Painted lane stripes come in sets: another band of the same
        // sense, parallel and as wide, beside a band makes both lanes more
        // likely than a pipe. All are marked before any is scored down.
        for i in 0..n {
            self.candidates[i].lane_twin = has_lane_twin(&self.candidates[..n], i);
        }
        for c in self.candidates[..n].iter_mut().filter(|c| c.lane_twin) {
            c.score *= params.lane_twin_penalty;
        }
        // The floor's texture running on through a band (grout across a
        // lane stripe, ripples through a shadow) makes it part of the
        // floor. Measured only where it can change the outcome: until the
        // best [`FLOOR_CHECKED`] candidates have been measured, the best
        // unmeasured one is, and the order is redone.
        let mut candidates = std::mem::take(&mut self.candidates);
        let verified = &mut candidates[..n];
        loop {
            verified.sort_unstable_by(|x, y| y.score.total_cmp(&x.score).then_with(|| lines_order(x, y)));
            let next = verified
                .iter()
                .take(FLOOR_CHECKED)
                .position(|c| !c.floor_checked && c.score > 0.0);
            let Some(i) = next else { break };
            let c = &mut verified[i];
            c.through = self.floor_through(c);
            c.repeat = self.repeats(c);
            let other = other
                .as_ref()
                .filter(|_| params.lane_period_both && c.ends_in_frame.is_none());
            c.period = self.interior_period(raw, other, c);
            c.inner_lines = self.interior_lines(c);
            c.floor_checked = true;
            let f = ramp(c.through.abs(), params.floor_through, params.floor_penalty)
                * ramp(c.repeat, params.repeat, params.repeat_penalty)
                * ramp(c.period, params.lane_period, params.lane_penalty)
                * ramp(c.inner_lines as f32, params.inner_lines, params.inner_lines_penalty);
            c.score *= f;
            c.confidence *= f;
        }
        self.candidates = candidates;
        let verified = &mut self.candidates[..n];
        let passing = |c: &&Candidate| c.confidence >= params.min_confidence;
        let best = *verified.iter().find(passing).or(verified.first())?;
        let mut chosen = verified
            .iter()
            .filter(|c| c.in_hint)
            .find(passing)
            .copied()
            .unwrap_or(best);
        // Texture: other separate pairs parallel to the winner and nearly as
        // good (ripples, a tile grid, lane stripes) mean the winner is
        // probably one of many.
        chosen.confidence *= match self.twins(&chosen) {
            0 => 1.0,
            1 => 0.7,
            _ => 0.35,
        };
        Some(chosen)
    }

    /// Tries candidate `i` as a bent band: both edges fitted as parabolas
    /// sharing one bend ([`bend::fit_curve`]), the band verified along them
    /// (stations follow the curve, coverage counts the edge points along it,
    /// [`curve_votes`](Self::curve_votes)), and kept in place of the straight
    /// pair when it scores higher. Nothing changes when the fit finds no bend
    /// of at least 4 px or the bent pair's taper or width is out of range
    /// (`min_w`, `max_w`, half resolution).
    fn try_bend(&mut self, params: &RobustParams, raw: &Raw, i: usize, (min_w, max_w): (f32, f32)) {
        let c = self.candidates[i];
        let Some(([l, r], b, o)) = bend::fit_curve(&mut self.corridor, &c.left, &c.right, c.sign) else {
            return;
        };
        let mut bent = Candidate {
            left: l,
            right: r,
            bend: b,
            sign: c.sign,
            votes: c.votes,
            votes_strong: c.votes_strong,
            in_hint: c.in_hint,
            ..Default::default()
        };
        let (up, mid) = bent.axis();
        bent.bend_t0 = (mid.0 - o.0) * up.0 + (mid.1 - o.1) * up.1;
        let taper = geometry::angle_diff_deg(l.angle as f64, r.angle as f64).abs();
        let width = pair_width(&l, &r);
        if taper > params.max_taper_deg as f64 || width < min_w || width > max_w {
            return;
        }
        self.verify(params, raw, &mut bent);
        if bent.score > c.score {
            self.candidates[i] = bent;
        }
    }

    /// Samples the smoothed plane along the pair's axis and fills the
    /// candidate's verification fields, ranking score and confidence.
    ///
    /// At each of 32 stations along the axis, across it: the interior is the
    /// median of 7 samples spread over 15–85 % of the width (a highlight or
    /// a dark rim inside the pipe does not move it); each side's *far*
    /// exterior is the mean of samples 3 px to 3 px + 40 % of the width
    /// beyond the edge. A station is good when the interior differs from
    /// both far exteriors, in the pair's sense, by at least `min_contrast`:
    /// a step to the bed on both sides. A tile between two grout lines fails
    /// (beyond the grout lies another tile), as does a lone edge.
    fn verify(&self, params: &RobustParams, raw: &Raw, c: &mut Candidate) {
        const STATIONS: usize = 32;
        let img = &self.smooth;
        let (w, h) = (img.width(), img.height());
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let stations = c.stations();
        // The direction across the axis, the same at every station.
        let m = stations.across();
        let reach = (w as f32).hypot(h as f32) / 2.0;
        let sample = |x: f32, y: f32| sample_centred(img, cx, cy, x, y);
        let raw_at = |x: f32, y: f32| raw.at(cx, cy, x, y);
        let mut raw_ext = 0f32;
        let (mut wmin, mut wmax) = (f32::MAX, 0f32);
        // Width at the lowest and the highest station with an edge in the
        // frame (stations run up the image).
        let (mut w_bottom, mut w_top) = (None::<f32>, 0f32);
        let mut valid = 0usize;
        let mut good = 0usize;
        let mut good_flags = 0u64;
        let mut widths = [0f32; STATIONS];
        let mut contrasts = [0f32; STATIONS];
        // Station index of the first and last valid station.
        let (mut first_valid, mut last_valid) = (None::<usize>, 0usize);
        // The longest run of good stations (one failing station bridged).
        let (mut run, mut best_run) = (None::<(usize, usize)>, None::<(usize, usize)>);
        let mut profile = [0f32; 9];
        let mut profiled = 0usize;
        for (s, station_width) in widths.iter_mut().enumerate() {
            let t = -reach + (s as f32 + 0.5) * (2.0 * reach / STATIONS as f32);
            // The station's point and where its cross-line p + u·m meets
            // each edge line.
            let ((px, py), ul, ur) = stations.at(t);
            let width = ur - ul;
            if width <= 1.0 {
                continue;
            }
            let at = |u: f32| sample(px + u * m.0, py + u * m.1);
            if at(ul).is_some() || at(ur).is_some() {
                wmin = wmin.min(width);
                wmax = wmax.max(width);
                w_bottom.get_or_insert(width);
                w_top = width;
            }
            *station_width = width;
            let mut inner = [0f32; 7];
            let mut ok = true;
            for (k, v) in inner.iter_mut().enumerate() {
                match at(ul + (0.15 + 0.7 * k as f32 / 6.0) * width) {
                    Some(x) => *v = x,
                    None => ok = false,
                }
            }
            let far = 3.0 + 0.4 * width;
            let side = |from: f32, dir: f32| -> Option<f32> {
                let mut sum = 0.0;
                for k in 0..4 {
                    sum += at(from + dir * (3.0 + (far - 3.0) * k as f32 / 3.0))?;
                }
                Some(sum / 4.0)
            };
            let (Some(sl), Some(sr)) = (side(ul, -1.0), side(ur, 1.0)) else {
                continue;
            };
            if !ok {
                continue;
            }
            let mut sorted = inner;
            sorted.sort_unstable_by(f32::total_cmp);
            let i_in = sorted[3];
            let cmin = (c.sign * (i_in - sl)).min(c.sign * (i_in - sr));
            contrasts[valid] = cmin;
            first_valid.get_or_insert(s);
            last_valid = s;
            valid += 1;
            if cmin >= params.min_contrast {
                good += 1;
                good_flags |= 1u64 << s;
                run = match run {
                    Some((a, b)) if s <= b + 2 => Some((a, s)),
                    _ => Some((s, s)),
                };
                if let Some((a, b)) = run {
                    if best_run.is_none_or(|(x, y)| b - a > y - x) {
                        best_run = Some((a, b));
                    }
                }
            }
            if cmin >= params.min_contrast {
                // Cross profile over the whole interior, rims included.
                // Sampled in the frame's own grey levels (the normalised
                // plane clamps a dark pipe flat).
                let raw_u = |u: f32| raw_at(px + u * m.0, py + u * m.1);
                let mut row = [0f32; 9];
                let all = row.iter_mut().enumerate().all(|(k, v)| {
                    raw_u(ul + (0.06 + 0.88 * k as f32 / 8.0) * width)
                        .map(|x| *v = x)
                        .is_some()
                });
                let ext = raw_u(ul - 3.0 - 0.2 * width).zip(raw_u(ur + 3.0 + 0.2 * width));
                if let (true, Some((el, er))) = (all, ext) {
                    for (p, r) in profile.iter_mut().zip(row) {
                        *p += r;
                    }
                    raw_ext += (el + er) / 2.0;
                    profiled += 1;
                }
            }
        }
        // Too little of the pair is inside the frame to judge (a corner).
        let spacing = 2.0 * reach / STATIONS as f32;
        // Edges that converge (the two sides of a rope seen at a slant) or
        // spread far more than perspective makes a pipe's do, within the frame
        // (`max_width_ratio`, or `max_perspective_ratio` the way round that
        // perspective makes them).
        let (min_w, max_w) = width_range(params, w);
        // A forward-down camera sees a pipe on the floor narrow towards the
        // top of the frame (farther away): more spread is allowed that way
        // round, for a pair within 60° of the vertical.
        let perspective = mean_angle(c.left.angle, c.right.angle).abs() <= 60.0 && w_bottom.is_some_and(|b| w_top < b);
        let ratio = if perspective {
            params.max_perspective_ratio
        } else {
            params.max_width_ratio
        };
        let taper_ok = wmin >= 0.7 * min_w && wmax <= 1.3 * max_w && wmax <= ratio * wmin;
        if !taper_ok || valid < 4 || (valid as f32) * spacing < params.min_visible_length * w.min(h) as f32 {
            c.confidence = 0.0;
            c.score = 0.0;
            return;
        }
        // Contrast where the pipe shows: the 70th percentile over the
        // stations (a pipe buried over half its length still shows).
        c.good_rows = match best_run {
            Some((a, b)) => {
                let y_at = |st: usize, half: f32| {
                    stations.mid.1 + (-reach + (st as f32 + 0.5 + half) * spacing) * stations.up.1
                };
                let (ya, yb) = (y_at(a, -0.5), y_at(b, 0.5));
                [ya.min(yb), ya.max(yb)]
            }
            None => [0.0, 0.0],
        };
        // Ropes and thin lines: too narrow where the pair verifies (its
        // edges may converge or spread elsewhere).
        if let Some((a, b)) = best_run {
            if widths[(a + b) / 2] < min_w {
                c.confidence = 0.0;
                c.score = 0.0;
                return;
            }
        }
        let cs = &mut contrasts[..valid];
        cs.sort_unstable_by(f32::total_cmp);
        c.contrast = cs[(valid * 7) / 10];
        c.good_fraction = good as f32 / valid as f32;
        // A pipe that ends inside the frame (it enters across the border
        // and stops): judged on its own stretch, when that stretch starts at
        // the border, reaches below the middle row, is long enough, and
        // nothing of it shows beyond.
        let mut ends_in_frame = None;
        if let (Some((a, b)), Some(fv)) = (best_run, first_valid) {
            let run_len = (b - a + 1) as f32 * spacing;
            let at_border = a <= fv + 1 || b + 1 >= last_valid;
            let good_in_run = (a..=b).filter(|&s| good_flags & (1u64 << s) != 0).count();
            // Seen from a forward-down camera, a pipe on the floor that ends
            // in view comes from the near field: its stretch reaches below
            // the middle row (a stretch in the upper half only is more often
            // a lane rope or the far wall).
            if at_border
                && c.good_rows[1] > 0.0
                && good_in_run + 1 >= good
                && run_len >= params.min_end_length * w.min(h) as f32
                && good_in_run as f32 / (b - a + 1) as f32 > c.good_fraction
            {
                c.good_fraction = good_in_run as f32 / (b - a + 1) as f32;
                ends_in_frame = Some(run_len);
                c.ends_in_frame = ends_in_frame;
            }
        }
        // Cylinder shading: a pipe lit from above is brighter along its middle
        // than at its rims; a painted stripe is flat.
        let prof = profile.map(|v| v / profiled.max(1) as f32);
        let mut smooth3 = [0f32; 7];
        for (k, v) in smooth3.iter_mut().enumerate() {
            *v = (prof[k] + prof[k + 1] + prof[k + 2]) / 3.0;
        }
        let (lo, hi) = smooth3
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let mut sorted = prof;
        sorted.sort_unstable_by(f32::total_cmp);
        let raw_contrast = (sorted[4] - raw_ext / profiled.max(1) as f32).abs();
        c.shading = if profiled == 0 {
            0.0
        } else {
            (hi - lo) / raw_contrast.max(1.0)
        };
        let length_l = ends_in_frame.unwrap_or_else(|| visible_length(&c.left, w, h));
        let length_r = ends_in_frame.unwrap_or_else(|| visible_length(&c.right, w, h));
        let (votes_l, votes_r) = if c.bend == 0.0 {
            (
                self.line_votes(&c.left, c.sign > 0.0),
                self.line_votes(&c.right, c.sign < 0.0),
            )
        } else {
            self.curve_votes(c)
        };
        let cov_l = votes_l as f32 / (2.0 * length_l.max(1.0));
        let cov_r = votes_r as f32 / (2.0 * length_r.max(1.0));
        c.coverage = cov_l.min(cov_r);
        let sat = |v: f32, full: f32| (v / full).clamp(0.0, 1.0);
        // Ranking: more verified length, more contrast, better-covered edges.
        // A flat band (a painted stripe) is trusted less than a shaded one.
        let shaded = 0.5 + 0.5 * sat(c.shading, params.full_shading);
        // An interior that varies across by more than its step to the bed
        // is not one object (several ripples, a rope and its shadow).
        let shaded = shaded * ramp(c.shading, params.uneven_shading, params.uneven_penalty);
        c.score = c.good_fraction * c.contrast.max(0.0) * c.coverage.clamp(0.0, 1.0).sqrt() * shaded;
        c.confidence = sat(c.good_fraction, params.full_good_fraction)
            * sat(c.contrast, 3.0 * params.min_contrast).sqrt()
            * sat(c.coverage, 0.3).sqrt()
            * shaded;
    }

    /// How regularly the interior of `c` repeats along its axis at a tile's
    /// pitch: the grout lines between the tiles of a painted lane stripe
    /// cross it at the pitch of the floor's grid, and show through the paint
    /// even where the turbid floor beside it hides them; a pipe's interior
    /// (shading, growth, snow) does not repeat.
    ///
    /// Rules: along the axis, every 1 px (half resolution) inside the frame,
    /// the mean of the frame's own grey levels in `raw`'s projection, and
    /// with `other` (another projection's plane weights, as
    /// [`BlockSampler::weights`](project::BlockSampler::weights)) in that
    /// one's too (the result is then the larger of the two profiles' values;
    /// both read the same blocks)
    /// (unclamped: the normalised plane clips a dark lane flat) at 5 points
    /// over 20–80 % of the width, each interpolated bilinearly between the
    /// four nearest half-resolution blocks (with the nearest block instead, a
    /// thin highlight along a pipe at a small angle to the vertical steps
    /// from one block column to the next every 1/tan(angle) stations, a
    /// comb the rule took for grout: 0.88 on seed 1 frame 0068's pipe in
    /// the brightness projection, 0 interpolated). The profile is band-passed: its running
    /// mean over ±[`PERIOD_SMOOTH`] steps less its running mean over
    /// ±[`PERIOD_DETREND`] (keeps grout lines blurred by the water, drops
    /// single snow specks and the illumination's drift). The result is the
    /// largest, over lags L in [`PERIOD_LAGS`] (tile pitches of 24–96 px in
    /// the frame; the generator's are 30–90 px), of the smaller of the
    /// profile's normalised autocorrelations at L and 2L (a periodic comb
    /// keeps both; texture correlated over a few steps keeps neither); 0
    /// when fewer than [`PERIOD_MIN_STATIONS`] stations fall inside the
    /// frame, when 2L leaves fewer than 32 overlapping steps, or when the
    /// band-passed profile's RMS is under [`PERIOD_MIN_RMS`] grey levels (a
    /// smooth interior's residual is noise and quantisation, whatever its
    /// shape).
    fn interior_period(&self, raw: &Raw, other: Option<&[f32; 3]>, c: &Candidate) -> f32 {
        let (w, h) = (self.proj.width(), self.proj.height());
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let stations = c.stations();
        let m = stations.across();
        let reach = (w as f32).hypot(h as f32) / 2.0;
        let mut profile = [0f32; AXIS_MAX_STEPS];
        let mut profile_other = [0f32; AXIS_MAX_STEPS];
        let mut n = 0;
        let mut t = -reach;
        'stations: while t <= reach && n < AXIS_MAX_STEPS {
            let ((px, py), ul, ur) = stations.at(t);
            t += 1.0;
            let width = ur - ul;
            if width <= 2.0 {
                continue;
            }
            let (mut sum, mut sum_other) = (0.0, 0.0);
            for k in 0..5 {
                let u = ul + (0.2 + 0.15 * k as f32) * width;
                let (x, y) = (px + u * m.0 + cx, py + u * m.1 + cy);
                match raw.blocks.at_bilinear_pair(x, y, other) {
                    Some((v, v_other)) => {
                        sum += v;
                        sum_other += v_other;
                    }
                    None => continue 'stations,
                }
            }
            profile[n] = sum / 5.0;
            profile_other[n] = sum_other / 5.0;
            n += 1;
        }
        if n < PERIOD_MIN_STATIONS {
            return 0.0;
        }
        let own = Self::comb_strength(&profile[..n]);
        match other {
            Some(_) => own.max(Self::comb_strength(&profile_other[..n])),
            None => own,
        }
    }

    /// How strongly `profile` (one value per half-resolution px along a
    /// band's axis, at most [`AXIS_MAX_STEPS`]) repeats at a tile's pitch:
    /// the rules of [`interior_period`](Self::interior_period) after the
    /// sampling.
    fn comb_strength(profile: &[f32]) -> f32 {
        let n = profile.len().min(AXIS_MAX_STEPS);
        // Running means by prefix sums.
        let mut prefix = [0f32; AXIS_MAX_STEPS + 1];
        for k in 0..n {
            prefix[k + 1] = prefix[k] + profile[k];
        }
        let box_mean = |k: usize, r: usize| {
            let (a, b) = (k.saturating_sub(r), (k + r + 1).min(n));
            (prefix[b] - prefix[a]) / (b - a) as f32
        };
        let mut band = [0f32; AXIS_MAX_STEPS];
        for (k, v) in band[..n].iter_mut().enumerate() {
            *v = box_mean(k, PERIOD_SMOOTH) - box_mean(k, PERIOD_DETREND);
        }
        let band = &band[..n];
        let rms = (band.iter().map(|v| v * v).sum::<f32>() / n as f32).sqrt();
        if rms < PERIOD_MIN_RMS {
            return 0.0;
        }
        // Normalised autocorrelation at every lag from the shortest L to
        // twice the longest (sums of squares by prefix sums, products in 8
        // lanes so they vectorise).
        let mut squares = [0f32; AXIS_MAX_STEPS + 1];
        for k in 0..n {
            squares[k + 1] = squares[k] + band[k] * band[k];
        }
        let (lo, hi) = PERIOD_LAGS;
        let mut acf = [f32::NAN; 2 * PERIOD_LAGS.1 + 1];
        for (lag, r) in acf.iter_mut().enumerate().take(2 * hi + 1).skip(lo) {
            if lag + 32 > n {
                break;
            }
            let (a, b) = (&band[..n - lag], &band[lag..]);
            let mut lanes = [0f32; 8];
            let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
            let tail: f32 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
            for (xa, xb) in ca.zip(cb) {
                for i in 0..8 {
                    lanes[i] += xa[i] * xb[i];
                }
            }
            let ab = lanes.iter().sum::<f32>() + tail;
            let (aa, bb) = (squares[n - lag], squares[n] - squares[lag]);
            if aa > 0.0 && bb > 0.0 {
                *r = ab / (aa * bb).sqrt();
            }
        }
        // Lags left NaN (too long for the profile, or a flat one) are skipped.
        (lo..=hi)
            .filter(|&lag| !acf[lag].is_nan() && !acf[2 * lag].is_nan())
            .map(|lag| acf[lag].min(acf[2 * lag]))
            .fold(0f32, f32::max)
    }

    /// How much the floor's texture runs on through the band of `c`.
    ///
    /// Along the axis, every [`THROUGH_STEP`] px (half resolution) inside
    /// the frame, three means of the unsmoothed projection across it: the
    /// interior (5 samples over 20–80 % of the width) and each side (3
    /// samples from 2 px to 2 px + 25 % of the width beyond the edge). Each
    /// profile is high-passed (minus its running mean over 9 steps); the
    /// result is the Pearson correlation of the interior's with one side's,
    /// the side whose correlation is larger in magnitude (a band inside a
    /// lane stripe has the lane on one side and the tiles on the other,
    /// whose responses to the grout are of opposite sign), or 0 with fewer
    /// than 16 steps or no texture.
    fn floor_through(&self, c: &Candidate) -> f32 {
        let img = &self.proj;
        let (w, h) = (img.width(), img.height());
        let stations = c.stations();
        let m = stations.across();
        let reach = (w as f32).hypot(h as f32) / 2.0;
        let mut inner = [0f32; AXIS_MAX_STEPS];
        let mut outer_l = [0f32; AXIS_MAX_STEPS];
        let mut outer_r = [0f32; AXIS_MAX_STEPS];
        let mut n = 0;
        let mut t = -reach;
        while t <= reach && n < AXIS_MAX_STEPS {
            let ((px, py), ul, ur) = stations.at(t);
            t += THROUGH_STEP;
            let width = ur - ul;
            if width <= 2.0 {
                continue;
            }
            let mean = |from: f32, to: f32, k: usize| mean_across(img, (px, py), m, from, to, k);
            let far = 2.0 + 0.25 * width;
            let (Some(i), Some(l), Some(r)) = (
                mean(ul + 0.2 * width, ul + 0.8 * width, 5),
                mean(ul - far, ul - 2.0, 3),
                mean(ur + 2.0, ur + far, 3),
            ) else {
                continue;
            };
            inner[n] = i;
            outer_l[n] = l;
            outer_r[n] = r;
            n += 1;
        }
        if n < 16 {
            return 0.0;
        }
        let high_pass = |v: &mut [f32]| {
            let mut out = [0f32; AXIS_MAX_STEPS];
            for k in 0..v.len() {
                let (a, b) = (k.saturating_sub(4), (k + 5).min(v.len()));
                let mean = v[a..b].iter().sum::<f32>() / (b - a) as f32;
                out[k] = v[k] - mean;
            }
            v.copy_from_slice(&out[..v.len()]);
        };
        high_pass(&mut inner[..n]);
        high_pass(&mut outer_l[..n]);
        high_pass(&mut outer_r[..n]);
        let corr = |outer: &[f32]| {
            let (mut sio, mut sii, mut soo) = (0f32, 0f32, 0f32);
            for (i, o) in inner[..n].iter().zip(outer) {
                sio += i * o;
                sii += i * i;
                soo += o * o;
            }
            if sii <= 1e-3 || soo <= 1e-3 {
                0.0
            } else {
                sio / (sii * soo).sqrt()
            }
        };
        let (l, r) = (corr(&outer_l[..n]), corr(&outer_r[..n]));
        if l.abs() >= r.abs() {
            l
        } else {
            r
        }
    }

    /// How many of this pass's peak lines ([`Candidate::inner_lines`]) lie
    /// inside the band of `c` and along it.
    ///
    /// Rules: a peak counts when its angle (brought to the side of the ±90°
    /// wrap where `c`'s left edge is) is within [`INNER_ANGLE_DEG`] of the
    /// pair's mean angle, its votes are at least [`INNER_VOTES`] times the
    /// weaker edge's, and its position across the band (from the left edge,
    /// along the pair's mean normal) is more than [`INNER_MARGIN_PX`] inside
    /// both edges. Either polarity counts.
    fn interior_lines(&self, c: &Candidate) -> u32 {
        let width = pair_width(&c.left, &c.right);
        let along = mean_angle(c.left.angle, c.right.angle);
        let mut n = 0;
        for p in &self.peaks {
            let l = LineHalf {
                angle: p.angle_deg(),
                rho: p.rho,
            }
            .beside(c.left.angle);
            if (l.angle - along).abs() > INNER_ANGLE_DEG || (p.votes as f32) < INNER_VOTES * c.votes as f32 {
                continue;
            }
            let u = pair_width(&c.left, &l);
            if u > INNER_MARGIN_PX && u < width - INNER_MARGIN_PX {
                n += 1;
            }
        }
        n
    }

    /// Whether the band of `c` repeats beside itself, as ripple troughs do.
    ///
    /// The cross profile of the smoothed plane, averaged along the axis
    /// (every [`REPEAT_STEP`] px inside the frame), over ±(3.5 widths + 6 px)
    /// of the axis (at most 96 bins each side) in bins of a twelfth of the
    /// width (at least 1 px). A band's contrast at centre u is its
    /// interior mean (|v − u| ≤ 0.35 w) against each flank's mean (0.5 w + 2
    /// to 0.9 w + 2 px beyond the centre), in the pair's sense, the smaller
    /// of the two. The result is the smaller over the two sides of the best
    /// band centred at least one width from the axis, divided by the pair's
    /// own contrast at u = 0 (the one side that has room, near the border);
    /// 0 when that contrast is not positive or neither side has room.
    fn repeats(&self, c: &Candidate) -> f32 {
        const MAX_HALF: usize = 96;
        let img = &self.smooth;
        let (w, h) = (img.width(), img.height());
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let ((dx, dy), mid) = c.axis();
        let m = (-dy, dx);
        let wd = pair_width(&c.left, &c.right).abs();
        if wd < 2.0 {
            return 0.0;
        }
        // Bins of `bin` px (about a twelfth of the width), `half` each side.
        let bin = (wd / 12.0).round().max(1.0);
        let half = (((3.5 * wd + 6.0) / bin).ceil() as usize).min(MAX_HALF);
        let mut sum = [0f32; 2 * MAX_HALF + 1];
        let mut cnt = [0u16; 2 * MAX_HALF + 1];
        let reach = (w as f32).hypot(h as f32) / 2.0;
        let mut t = -reach;
        while t <= reach {
            let (px, py) = (mid.0 + t * dx + cx, mid.1 + t * dy + cy);
            t += REPEAT_STEP;
            if px < 0.0 || py < 0.0 || px >= w as f32 || py >= h as f32 {
                continue;
            }
            for k in 0..=2 * half {
                let u = (k as f32 - half as f32) * bin;
                let (x, y) = ((px + u * m.0).round(), (py + u * m.1).round());
                if x >= 0.0 && y >= 0.0 && x < w as f32 && y < h as f32 {
                    sum[k] += img.get(x as usize, y as usize) as f32;
                    cnt[k] += 1;
                }
            }
        }
        let n = 2 * half + 1;
        // Prefix sums of the bin means (bins seen fewer than 4 times are missing).
        let mut pre = [0f32; 2 * MAX_HALF + 2];
        let mut seen = [0u16; 2 * MAX_HALF + 2];
        for k in 0..n {
            let (v, ok) = if cnt[k] >= 4 {
                (sum[k] / cnt[k] as f32, 1)
            } else {
                (0.0, 0)
            };
            pre[k + 1] = pre[k] + v;
            seen[k + 1] = seen[k] + ok;
        }
        // Mean over the bins whose centres lie in [from, to] px.
        let mean = |from: f32, to: f32| -> Option<f32> {
            let (a, b) = (
                (from / bin).round() + half as f32,
                (to / bin).round() + half as f32 + 1.0,
            );
            if a < 0.0 || b > n as f32 || b <= a {
                return None;
            }
            let (a, b) = (a as usize, b as usize);
            let k = seen[b] - seen[a];
            (k as usize == b - a).then(|| (pre[b] - pre[a]) / k as f32)
        };
        let band = |u: f32| -> Option<f32> {
            let inner = mean(u - 0.35 * wd, u + 0.35 * wd)?;
            let left = mean(u - 0.9 * wd - 2.0, u - 0.5 * wd - 2.0)?;
            let right = mean(u + 0.5 * wd + 2.0, u + 0.9 * wd + 2.0)?;
            Some((c.sign * (inner - left)).min(c.sign * (inner - right)))
        };
        let Some(own) = band(0.0).filter(|&b| b > 0.0) else {
            return 0.0;
        };
        // The best band on one side; `None` when the frame leaves no room
        // for one there.
        let side = |dir: f32| -> Option<f32> {
            let mut best = None::<f32>;
            let mut u = wd;
            while u <= half as f32 * bin {
                if let Some(b) = band(dir * u) {
                    best = Some(best.map_or(b, |x| x.max(b)));
                }
                u += bin;
            }
            best
        };
        let beside = match (side(-1.0), side(1.0)) {
            (Some(l), Some(r)) => l.min(r),
            (Some(v), None) | (None, Some(v)) => v,
            (None, None) => 0.0,
        };
        beside.max(0.0) / own
    }

    /// What the strip between `inner`'s edge and `outer`'s edge on one side
    /// (the right one when `right_strip`) looks like, where the two share
    /// their other edge. Three means over stations every [`THROUGH_STEP`]
    /// px along the axis where all samples fall inside the frame: I of
    /// `inner`'s interior (20–80 % of its width), S of the strip (25–75 %
    /// of it) and E of the bed beyond `outer`'s edge (3 px to 3 px + the
    /// strip's width), each taken in the smoothed plane and, with
    /// `min_hue_gap`, in the frame's colour (the 2×2 blocks behind its
    /// pixels, `sums`).
    ///
    /// - `level`: (S − E) / (I − E) in the smoothed plane; `None` when I and
    ///   E differ by under 2 grey levels in the pair's sense.
    /// - `hue`: the same in chromaticity (each channel's share of the
    ///   three's sum, a point in 3-D): S − E projected on I − E, over
    ///   |I − E|²; `None` without `min_hue_gap` or when |I − E| is under
    ///   it.
    ///
    /// Both `None` with fewer than 8 such stations.
    fn strip(
        &self,
        sums: &project::BlockSums,
        outer: &Candidate,
        inner: &Candidate,
        right_strip: bool,
        min_hue_gap: Option<f32>,
    ) -> Strip {
        let img = &self.smooth;
        let (w, h) = (img.width(), img.height());
        // The outer band's stations, crossed with the inner band's edges.
        let stations = Stations {
            left: (inner.left.normal(), inner.left.rho),
            right: (inner.right.normal(), inner.right.rho),
            ..outer.stations()
        };
        let m = stations.across();
        let reach = (w as f32).hypot(h as f32) / 2.0;
        let outer_n = if right_strip {
            (outer.right.normal(), outer.right.rho)
        } else {
            (outer.left.normal(), outer.left.rho)
        };
        // The plane's mean (`mean_across`) and the blocks' colour means
        // summed at the same `k` points from `a` to `b` px across the
        // station through `p` (the blocks are the plane's pixels).
        let colours = min_hue_gap.and(sums.rgb_planes());
        let data = img.data();
        let sample = |p: (f32, f32), a: f32, b: f32, k: usize| -> Option<(f32, [f32; 3])> {
            let (mut sum, mut colour) = (0f32, [0f32; 3]);
            for idx in points_across((w, h), p, m, a, b, k) {
                let idx = idx?;
                sum += data[idx] as f32;
                for (s, plane) in colour.iter_mut().zip(colours.iter().flatten()) {
                    *s += plane[idx] as f32 * 0.25;
                }
            }
            Some((sum / k as f32, colour))
        };
        let (mut level, mut colour) = ([0f32; 3], [[0f32; 3]; 3]);
        let mut n = 0usize;
        let mut t = -reach;
        while t <= reach {
            let ((px, py), il, ir) = stations.at(t);
            t += THROUGH_STEP;
            // The strip runs from the inner band's edge to the outer's; `dir`
            // points from the inner band out across the strip.
            let to = crossing(outer_n.0, outer_n.1, (px, py), m);
            let (from, dir) = if right_strip { (ir, 1.0) } else { (il, -1.0) };
            let strip = dir * (to - from);
            if ir - il <= 2.0 || strip <= 1.0 {
                continue;
            }
            let p = (px, py);
            let (Some(i), Some(s), Some(e)) = (
                sample(p, il + 0.2 * (ir - il), il + 0.8 * (ir - il), 5),
                sample(p, from + dir * 0.25 * strip, from + dir * 0.75 * strip, 3),
                sample(p, to + dir * 3.0, to + dir * (3.0 + strip), 3),
            ) else {
                continue;
            };
            for (k, (v, c)) in [i, s, e].into_iter().enumerate() {
                level[k] += v;
                for (a, x) in colour[k].iter_mut().zip(c) {
                    *a += x;
                }
            }
            n += 1;
        }
        if n < 8 {
            return Strip::default();
        }
        let [i, s, e] = level.map(|v| v / n as f32);
        let span = outer.sign * (i - e);
        let [ci, cs, ce] = colour;
        Strip {
            level: (span >= 2.0).then(|| outer.sign * (s - e) / span),
            hue: min_hue_gap.and_then(|gap| hue_between(ci, cs, ce, gap)),
        }
    }

    /// The votes a bent band's two edges would have in a curved
    /// accumulator, as the line accumulator counts them (smoothed along ρ:
    /// 2 per edge point within half a pixel of the curve, 1 within 1.5 px),
    /// counting the points whose gradient lies within [`lines::SPREAD`] +
    /// ½ degrees of the curve's local normal in the edge's sense; left, right.
    fn curve_votes(&self, c: &Candidate) -> (u32, u32) {
        let (w, h) = (self.smooth.width(), self.smooth.height());
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let st = c.stations();
        let (up, m) = (st.up, st.across());
        let cos_tol = (lines::SPREAD as f32 + 0.5).to_radians().cos();
        // Each edge across the axis at t: a + b·t + bend·(t + t0)².
        let edge = |e: ((f32, f32), f32)| {
            let (a, b) = st.edge_across(e);
            (a, b, e.0)
        };
        let edges = [edge(st.left), edge(st.right)];
        let (ox, oy) = (cx + st.mid.0, cy + st.mid.1);
        let mut votes = [0u32; 2];
        for p in &self.points {
            let (x, y) = (p.x - ox, p.y - oy);
            let (t, u) = (x * up.0 + y * up.1, x * m.0 + y * m.1);
            let tt = t + c.bend_t0;
            let u = u - c.bend * tt * tt;
            let (dl, dr) = (
                (u - edges[0].0 - edges[0].1 * t).abs(),
                (u - edges[1].0 - edges[1].1 * t).abs(),
            );
            let (k, d) = if dl <= dr { (0, dl) } else { (1, dr) };
            if d > 1.5 {
                continue;
            }
            // The curve's normal at t: the line's normal turned by the
            // slope 2·bend·(t + t0) of the bend.
            let slope = 2.0 * c.bend * tt;
            let n = edges[k].2;
            let (qx, qy) = (n.0 - slope * up.0, n.1 - slope * up.1);
            let along = (p.gx * qx + p.gy * qy) / ((p.gx * p.gx + p.gy * p.gy) * (qx * qx + qy * qy)).sqrt().max(1e-9);
            // Towards +m on a rising edge, towards −m on a falling one.
            let sense = if (c.sign > 0.0) == (k == 0) { 1.0 } else { -1.0 };
            if sense * along >= cos_tol {
                votes[k] += if d <= 0.5 { 2 } else { 1 };
            }
        }
        (votes[0], votes[1])
    }

    /// Votes the accumulator holds for `line` with the given polarity
    /// (relative to the line's own normal), after folding the line back into
    /// the accumulator's angle range (which flips ρ and the polarity).
    fn line_votes(&self, line: &LineHalf, rising: bool) -> u32 {
        let (mut angle, mut rho, mut rising) = (line.angle, line.rho, rising);
        if angle.round() >= 90.0 {
            (angle, rho, rising) = (angle - 180.0, -rho, !rising);
        } else if angle.round() < -90.0 {
            (angle, rho, rising) = (angle + 180.0, -rho, !rising);
        }
        let pol = if rising { Polarity::Rising } else { Polarity::Falling };
        self.voter.votes(pol, (angle.round() as i32 + 90) as usize, rho)
    }

    /// Refines the chosen pair's edges near the middle row and writes the
    /// measurement into `det` (full-resolution pixels).
    fn finish(
        &mut self,
        params: &RobustParams,
        sums: &project::BlockSums,
        c: &Candidate,
        width: usize,
        height: usize,
        det: &mut Detection,
    ) {
        let (w, h) = (self.smooth.width(), self.smooth.height());
        let band = params.refine_band * h as f32;
        let mut edges_full = [[0f64; 4]; 2];
        // A bent band starts from its curves' tangents at the middle row.
        let mut start = [c.left, c.right];
        if c.bend != 0.0 {
            let st = c.stations();
            for (k, (line, e)) in [(c.left, st.left), (c.right, st.right)].iter().enumerate() {
                // a + b·t + bend·(t + t0)² as a parabola in t.
                let (a, b) = st.edge_across(*e);
                let (a, b) = (a + c.bend * c.bend_t0 * c.bend_t0, b + 2.0 * c.bend * c.bend_t0);
                if let Some(t) = bend::middle_row_tangent(st.mid, st.up, st.across(), [a, b, c.bend], line.angle) {
                    start[k] = t;
                }
            }
        }
        let mut fitted = start;
        for (k, line) in start.iter().enumerate() {
            let rising = (c.sign > 0.0) == (k == 0);
            fitted[k] = self.refit(line, rising, band, w, h).unwrap_or(*line);
        }
        // A bending pipe: follow its band from the verified stretch to the
        // middle row (`walk_band`) when that stretch does not reach it.
        let walk_band = params.walk_band * h as f32;
        let [top, bottom] = c.good_rows;
        // A walk from a stretch that does not reach the middle row is kept
        // only when it is a plausible continuation of that stretch: its axis
        // passes within half a width of where the walk started and turns
        // by at most `WALK_MAX_TURN_DEG` (a walk that wandered onto a patch
        // edge or across ripples does neither).
        // How far a walk's tangent turns from the straight fit, degrees.
        let turn = |a: &WalkedAxis| {
            let straight = mean_angle(fitted[0].angle, fitted[1].angle);
            angle_gap_deg(a.up.0.atan2(-a.up.1).to_degrees(), straight)
        };
        let continues = |a: &WalkedAxis| {
            let (ex, ey) = (a.start.0 - a.point.0, a.start.1 - a.point.1);
            let miss = (ex * a.up.1 - ey * a.up.0).abs();
            turn(a) <= WALK_MAX_TURN_DEG && miss <= 0.5 * a.width
        };
        let walked = if bottom < -walk_band {
            // Verified above the middle row only: walk down to it.
            self.walk_band(params, c, walk_band, bottom, true).filter(continues)
        } else if top > walk_band {
            // Below it only: walk up.
            self.walk_band(params, c, walk_band, top, false).filter(continues)
        } else if bottom > 3.0 * walk_band && top > -2.0 * walk_band {
            // Verified across the middle row but ending just above it: the
            // pipe may bend there, which shows when the band is followed up
            // from the near (lower) part. Kept only when its tangent turns
            // away from the straight fit.
            self.walk_band(params, c, walk_band, 3.0 * walk_band, false)
                .filter(|a| turn(a) > WALK_MIN_TURN_DEG)
        } else {
            None
        };
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        // Elsewhere, both edges fitted as parabolas (`bend`) give the
        // tangent at the middle row where their points reach past it. The
        // walk goes first: it follows the band at the middle row itself,
        // where a parabola through a straight leg and an elbow (a corner)
        // would stay with the straight leg.
        let bent = if params.fit_bends && walked.is_none() {
            bend::fit_bend(&mut self.corridor, &fitted[0], &fitted[1], c.sign, band as f64)
        } else {
            None
        };
        if let Some(lines) = bent {
            fitted = lines;
        }
        // A cast shadow beside the pipe taken into the band: the edge moves
        // in to the pipe's own, stronger step (`trim_shadows`; not on a
        // walked band, whose edges are each the strongest step near it).
        let mut trimmed = [false; 2];
        if params.trim_shadows && walked.is_none() {
            for k in 0..2 {
                if let Some(step) = self.shadow_step(sums, params, &fitted[k], &fitted[1 - k], band) {
                    fitted[k] = step;
                    trimmed[k] = true;
                }
            }
        }
        for (k, line) in fitted.iter().enumerate() {
            let rising = (c.sign > 0.0) == (k == 0);
            let seg = match walked {
                // The bend's axis at the middle row, the edges half its width
                // to either side, drawn over the band rows.
                Some(WalkedAxis {
                    point: (px, py),
                    up: (dx, dy),
                    width: wd,
                    ..
                }) => {
                    let side = if k == 0 { -0.5 } else { 0.5 } * wd;
                    let (ex, ey) = (px + cx - dy * side, py + cy + dx * side);
                    let reach = 2.0 * walk_band / dy.abs().max(0.2);
                    [ex - reach * dx, ey - reach * dy, ex + reach * dx, ey + reach * dy]
                }
                None if bent.is_some() || trimmed[k] => {
                    // The tangent at the edge's middle-row crossing (a
                    // trimmed edge has no edge points of its own to span).
                    let a = line.angle.to_radians();
                    let (dx, dy) = (a.sin(), -a.cos());
                    let (px, py) = (line.rho / a.cos() + cx, cy);
                    let reach = 2.0 * walk_band / dy.abs().max(0.2);
                    [px + reach * dx, py + reach * dy, px - reach * dx, py - reach * dy]
                }
                None => self.support_extent(line, rising, w, h),
            };
            // Half-resolution pixel i covers full-resolution pixels 2i and 2i+1: centre 2i + 0.5.
            edges_full[k] = seg.map(|v| v as f64 * 2.0 + 0.5);
        }
        det.found = true;
        det.confidence = c.confidence;
        det.edges = [Segment::from_array(edges_full[0]), Segment::from_array(edges_full[1])];
        match geometry::measure_from_edges(edges_full[0], edges_full[1], width, height) {
            Some(m) => {
                det.angle_deg = m.angle_deg as f32;
                det.offset_px = m.offset_px as f32;
                det.width_px = m.width_px as f32;
            }
            None => {
                // Horizontal: the axis never meets the middle row.
                det.angle_deg = 90.0;
                det.offset_px = f32::NAN;
                det.width_px = (pair_width(&c.left, &c.right) * 2.0).abs();
            }
        }
    }

    /// The edge a cast shadow hides: `line`, one edge of a band whose other
    /// edge is `other`, moved inward to the pipe's own rim, or `None` when
    /// the band has no shadow to trim.
    ///
    /// Everything is read in the frame's own levels (the mean of its
    /// channels over each 2×2 block), not in the pass's projection, which
    /// may stretch a dark pipe and its shadow to one clipped level or show
    /// hue rather than brightness; the colour is the block's. Only a band
    /// darker than the bed is trimmed: a shadow is darker than the bed, so
    /// it joins the band of a dark pipe (bed, shadow, pipe: a staircase of
    /// two falling steps), while beside a bright pipe it is a band of the
    /// other sense, and inside a shaded bright pipe a highlight's rim makes
    /// the same staircase.
    ///
    /// Rules: the mean profile across `line` (1 px samples, nearest pixel,
    /// from [`SHADOW_BED_PX`] outside it to half the band's width inside)
    /// is taken over stations every 2 px along it within `band` of the
    /// point where it crosses the middle row (its foot from the centre when
    /// it runs within 17° of horizontal); the band's width is the distance
    /// from that point to `other` along the line's normal. Every sample
    /// needs at least [`SHADOW_MIN_STATIONS`] stations inside the plane.
    /// The bed (E) is the mean 3–7 px outside the edge; the band is darker than the bed when
    /// its mean from 25 % to 50 % of the width inside is at least 2 levels
    /// under E. The step at `u` px inward is the central difference,
    /// falling inward counted positive. The strongest step from
    /// [`SHADOW_MIN_STRIP_PX`] to [`SHADOW_MAX_STRIP`] of the width inward
    /// replaces the edge when
    /// - it is at least [`SHADOW_MIN_STEP`] grey levels, and at least
    ///   [`SHADOW_STEP_RATIO`] times the strongest step within 2 px of the
    ///   edge itself (a pipe's occluding rim is sharper than the penumbra at
    ///   a shadow's far edge);
    /// - the strip it cuts off (S, from 1.5 px inside the edge to 1.5 px
    ///   before the step) lies between E and the interior past the step (I,
    ///   2 px to 2 px + 20 % of the width past it): `(E − S) / (E − I)`
    ///   within [`SHADOW_LEVEL`], with I at least 2 levels under E;
    /// - the strip is flat: the means of its two halves differ by at most
    ///   [`SHADOW_MAX_RAMP`] of |S − E| (a cylinder's shaded side ramps);
    /// - the strip is not of the interior's colour: its chromaticity,
    ///   projected from E's towards I's (as [`Candidate::part`] reads a
    ///   strip), is below [`RobustParams::part_hue`]'s lower end, when the
    ///   chromaticities of I and E are [`RobustParams::part_min_hue_gap`]
    ///   apart or more (a shadow is the bed's colour).
    ///
    /// The step's position is refined to a sub-pixel peak (a parabola through
    /// its neighbours) and the line moved there at its own angle.
    fn shadow_step(
        &self,
        sums: &project::BlockSums,
        params: &RobustParams,
        line: &LineHalf,
        other: &LineHalf,
        band: f32,
    ) -> Option<LineHalf> {
        let img = &self.smooth;
        let (w, h) = (img.width(), img.height());
        let n = line.normal();
        let q = if n.0.abs() >= 0.3 {
            (line.rho / n.0, 0.0)
        } else {
            (n.0 * line.rho, n.1 * line.rho)
        };
        let to_other = crossing(other.normal(), other.rho, q, n);
        let width = to_other.abs();
        let inside = (0.5 * width) as usize;
        if !to_other.is_finite() || width < 2.0 * SHADOW_MIN_STRIP_PX + 4.0 {
            return None;
        }
        let len = (SHADOW_BED_PX + inside + 1).min(SHADOW_PROFILE);
        let m = (n.0 * to_other.signum(), n.1 * to_other.signum());
        let along = (-n.1, n.0);
        // The frame's colour planes: there once its blocks are summed, which
        // every detection does before it measures.
        let planes = sums.rgb_planes()?;
        let mut level = [0f32; SHADOW_PROFILE];
        let mut colour = [[0f32; 3]; SHADOW_PROFILE];
        let mut count = [0u32; SHADOW_PROFILE];
        let mut t = -band;
        while t <= band {
            let p = (q.0 + t * along.0, q.1 + t * along.1);
            t += 2.0;
            let from = -(SHADOW_BED_PX as f32);
            let to = from + (len - 1) as f32;
            for (i, idx) in points_across((w, h), p, m, from, to, len).enumerate() {
                let Some(idx) = idx else { continue };
                // The frame's own level: the mean of its channels over the
                // 2×2 block (each plane holds the block's sum).
                for (a, plane) in colour[i].iter_mut().zip(planes) {
                    *a += plane[idx] as f32;
                }
                level[i] += planes.iter().map(|p| p[idx] as f32).sum::<f32>() / 12.0;
                count[i] += 1;
            }
        }
        if count[..len].iter().any(|&k| k < SHADOW_MIN_STATIONS) {
            return None;
        }
        for i in 0..len {
            level[i] /= count[i] as f32;
            colour[i] = colour[i].map(|v| v / count[i] as f32);
        }
        // Index of `u` px inward; the step at an index, falling inward
        // counted positive (the band is darker than the bed, tested below).
        let at = |u: f32| (u + SHADOW_BED_PX as f32).round() as usize;
        let step = |i: usize| level[i - 1] - level[i + 1];
        let own = (at(-2.0)..=at(2.0)).map(step).fold(f32::MIN, f32::max);
        let last = at(SHADOW_MAX_STRIP * width).min(len - 3);
        let (mut bi, mut bv) = (0usize, f32::MIN);
        for i in at(SHADOW_MIN_STRIP_PX)..=last {
            if step(i) > bv {
                (bi, bv) = (i, step(i));
            }
        }
        if bi == 0 || bv < SHADOW_MIN_STEP || bv < SHADOW_STEP_RATIO * own.max(1.0) {
            return None;
        }
        let u = bi as f32 - SHADOW_BED_PX as f32;
        let mean = |a: f32, b: f32| {
            let i = at(a).min(len - 1);
            let j = at(b).clamp(i, len - 1);
            let k = (j - i + 1) as f32;
            let l = level[i..=j].iter().sum::<f32>() / k;
            let mut c = [0f32; 3];
            for x in &colour[i..=j] {
                for (s, v) in c.iter_mut().zip(x) {
                    *s += v / k;
                }
            }
            (l, c)
        };
        let (e, ce) = mean(-7.0, -3.0);
        // Only a band darker than the bed in the frame's own levels.
        if mean(0.25 * width, 0.5 * width).0 > e - 2.0 {
            return None;
        }
        let strip_end = (u - 1.5).max(1.5);
        let (s, cs) = mean(1.5, strip_end);
        let (i, ci) = mean(u + 2.0, u + 2.0 + 0.2 * width);
        let span = e - i;
        if span < 2.0 || !(SHADOW_LEVEL.0..=SHADOW_LEVEL.1).contains(&((e - s) / span)) {
            return None;
        }
        // A shadow is flat across; a shaded cylinder's side ramps.
        let half = 0.5 * (1.5 + strip_end);
        let (near, far) = (mean(1.5, half).0, mean(half, strip_end).0);
        if (far - near).abs() > SHADOW_MAX_RAMP * (s - e).abs() {
            return None;
        }
        if hue_between(ci, cs, ce, params.part_min_hue_gap).is_some_and(|hue| hue >= params.part_hue.0) {
            return None;
        }
        let u = parabola_peak(u, step(bi - 1), bv, step(bi + 1));
        Some(LineHalf {
            angle: line.angle,
            rho: line.rho + to_other.signum() * u,
        })
    }

    /// `line` (an accumulator peak's) fitted to its own edge points: one
    /// scan gathers the edge points within 6 px of it whose gradient agrees
    /// with its polarity within 12°; then three rounds of total-least-squares
    /// fits on those within 3, 2 and 1.5 px of the previous round's line,
    /// so that a line a bin or two off gathers its points from the middle
    /// outwards. The peak's line is kept when a round has fewer than 16
    /// points or turns it by more than 3°. Each peak is fitted once per
    /// frame (cached in `self.refined`).
    fn refined_line(&mut self, line: &LineHalf, rising: bool) -> LineHalf {
        if let Some(&(_, _, r)) = self.refined.iter().find(|(l, up, _)| l == line && *up == rising) {
            return r;
        }
        let (w, h) = (self.smooth.width(), self.smooth.height());
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let (nx, ny) = line.normal();
        let cos_tol = 12f32.to_radians().cos();
        let mut near = std::mem::take(&mut self.near);
        near.clear();
        for p in &self.points {
            let (x, y) = (p.x - cx, p.y - cy);
            if (x * nx + y * ny - line.rho).abs() > 6.0 {
                continue;
            }
            let along = (p.gx * nx + p.gy * ny) / p.gx.hypot(p.gy).max(1e-6);
            if (rising && along >= cos_tol) || (!rising && along <= -cos_tol) {
                near.push((x, y));
            }
        }
        let mut fit = std::mem::take(&mut self.fit);
        let mut out = *line;
        for tol in [3.0, 2.0, 1.5] {
            let (mx, my) = out.normal();
            fit.clear();
            fit.extend(near.iter().filter(|&&(x, y)| (x * mx + y * my - out.rho).abs() <= tol));
            match (fit.len() >= 16).then(|| fit_line(&fit, &out)).flatten() {
                Some(r) if angle_gap_deg(r.angle, line.angle) <= 3.0 => out = r,
                _ => break,
            }
        }
        self.fit = fit;
        self.near = near;
        self.refined.push((*line, rising, out));
        out
    }

    /// Total-least-squares fit of the edge points within 2 px of `line` whose
    /// gradient agrees with it, restricted to rows within `band` of the middle
    /// row when at least 12 such points exist, in up to [`REFIT_ROUNDS`]
    /// rounds: each gathers the points within 2 px of the previous round's
    /// line (a round with fewer than 12 keeps the previous line; a round that
    /// returns its own line ends them, as every later one would too). On a
    /// bending pipe the accumulator's line is a chord, which meets the edge
    /// far from the middle row; the rounds turn it towards the edge's
    /// tangent there. With fewer than 12 points near the middle row, one fit
    /// over the whole frame (at least 2 points).
    fn refit(&mut self, line: &LineHalf, rising: bool, band: f32, w: usize, h: usize) -> Option<LineHalf> {
        let mut out = self.refit_within(line, rising, band, 2.0, 12, w, h);
        if out.is_none() {
            return if band == f32::MAX {
                None
            } else {
                self.refit_within(line, rising, f32::MAX, 2.0, 2, w, h)
            };
        }
        for _ in 1..REFIT_ROUNDS {
            let Some(l) = out else { break };
            match self.refit_within(&l, rising, band, 2.0, 12, w, h) {
                // A round that returns its own line has converged: the next
                // would gather the same points again.
                Some(next) if next != l => out = Some(next),
                _ => break,
            }
        }
        out
    }

    /// The fit of [`refit`](Self::refit) on the points within `tol` px of
    /// `line` and `band` rows of the middle row, `None` with fewer than
    /// `min_points`.
    #[allow(clippy::too_many_arguments)]
    fn refit_within(
        &mut self,
        line: &LineHalf,
        rising: bool,
        band: f32,
        tol: f32,
        min_points: usize,
        w: usize,
        h: usize,
    ) -> Option<LineHalf> {
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let (nx, ny) = line.normal();
        let cos_tol = 12f32.to_radians().cos();
        let gather = |fit: &mut Vec<(f32, f32)>, band: f32| {
            fit.clear();
            for p in &self.points {
                let (x, y) = (p.x - cx, p.y - cy);
                if (x * nx + y * ny - line.rho).abs() > tol || (p.y - cy).abs() > band {
                    continue;
                }
                let g = p.gx.hypot(p.gy);
                let along = (p.gx * nx + p.gy * ny) / g.max(1e-6);
                if (rising && along >= cos_tol) || (!rising && along <= -cos_tol) {
                    fit.push((x, y));
                }
            }
        };
        let mut fit = std::mem::take(&mut self.fit);
        gather(&mut fit, band);
        let out = if fit.len() >= min_points {
            fit_line(&fit, line)
        } else {
            None
        };
        self.fit = fit;
        out
    }

    /// Follows a bending pipe from the stretch of candidate `c` verified over
    /// the centred rows `c.good_rows` to the middle row, along the band
    /// itself, and returns its axis there as a point and an upward unit
    /// direction (centred half-resolution coordinates) with its width;
    /// `None` when the band is lost before the middle row or the pair is
    /// nearly horizontal.
    ///
    /// Rules: the walk starts on the axis at `start_y` (the end of the
    /// verified stretch nearest the middle row, or a row below the middle
    /// when the stretch crosses it), heading toward it, with the pair's
    /// width (kept: the reported width is the verified stretch's). Each step advances [`WALK_STEP`] px along the current
    /// direction and looks across it, up to 0.6 widths either side, for the
    /// centre where a band of the current width differs most from both of its
    /// flanks in the pair's sense (the interior is the middle 70 % of the
    /// band, each flank 3 px to 3 px + 40 % of the width beyond its edge, as
    /// in the verification), then moves it to midway between the two
    /// edges, each the strongest step of the pair's sense within a quarter
    /// width of where that band puts it. A centre whose contrast reaches `min_contrast`
    /// and [`WALK_CONTRAST`] times the candidate's contrast is accepted; up to [`WALK_MAX_MISSES`] failing steps in
    /// a row are bridged on the extrapolated line. The direction is the
    /// total-least-squares fit through the last [`WALK_SPAN`] accepted
    /// centres. The walk ends `band` rows past the middle row (at most 256
    /// steps); the axis there is the fit through the accepted centres within
    /// `band` rows of the middle row (at least 3).
    fn walk_band(
        &self,
        params: &RobustParams,
        c: &Candidate,
        band: f32,
        start_y: f32,
        down: bool,
    ) -> Option<WalkedAxis> {
        let img = &self.smooth;
        let (w, h) = (img.width(), img.height());
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let sample = |x: f32, y: f32| sample_centred(img, cx, cy, x, y);
        // "Up along the axis", as in the verification.
        let ((ux, uy), mid) = c.axis();
        if uy.abs() < 0.2 {
            return None;
        }
        let t0 = (start_y - mid.1) / uy;
        let start = (mid.0 + t0 * ux, mid.1 + t0 * uy);
        let mut centre = start;
        // Walking toward the middle row: down (+y) from above it, up from below.
        let mut dir = if down == (uy > 0.0) { (ux, uy) } else { (-ux, -uy) };
        let width = pair_width(&c.left, &c.right).abs();
        if width < 2.0 {
            return None;
        }
        // Contrast of a band of width `wd` centred `u` across from `p`.
        let contrast = |p: (f32, f32), m: (f32, f32), u: f32, wd: f32| -> Option<f32> {
            let at = |v: f32| sample(p.0 + v * m.0, p.1 + v * m.1);
            let mut inner = 0.0;
            for k in 0..5 {
                inner += at(u + (-0.35 + 0.175 * k as f32) * wd)?;
            }
            inner /= 5.0;
            let far = 0.4 * wd;
            let flank = |dirn: f32| -> Option<f32> {
                let edge = u + dirn * wd / 2.0;
                let mut sum = 0.0;
                for k in 0..4 {
                    sum += at(edge + dirn * (3.0 + far * k as f32 / 3.0))?;
                }
                Some(sum / 4.0)
            };
            let (l, r) = (flank(-1.0)?, flank(1.0)?);
            Some((c.sign * (inner - l)).min(c.sign * (inner - r)))
        };
        // As strong as the verified stretch, within a factor: a walk that
        // wanders off onto ripples or grout finds far less contrast.
        let accept = params.min_contrast.max(WALK_CONTRAST * c.contrast);
        let mut centres: [(f32, f32); 256] = [(0.0, 0.0); 256];
        let mut n = 0usize;
        let mut misses = 0usize;
        for _ in 0..256 {
            let p = (centre.0 + WALK_STEP * dir.0, centre.1 + WALK_STEP * dir.1);
            if (down && p.1 > band) || (!down && p.1 < -band) {
                break;
            }
            let m = (-dir.1, dir.0);
            let reach = 0.6 * width;
            let mut best = (f32::MIN, 0.0f32);
            let mut u = -reach;
            while u <= reach {
                if let Some(v) = contrast(p, m, u, width) {
                    if v > best.0 {
                        best = (v, u);
                    }
                }
                u += 1.0;
            }
            if best.0 < accept {
                misses += 1;
                if misses > WALK_MAX_MISSES {
                    return None;
                }
                centre = p;
                continue;
            }
            misses = 0;
            // The centre between the two edges: each the strongest step of
            // the pair's sense within a quarter width of where the band
            // puts it (central differences, parabolic sub-pixel peak).
            let at = |v: f32| sample(p.0 + v * m.0, p.1 + v * m.1);
            let edge = |guess: f32, into: f32| -> Option<f32> {
                let q = (width / 4.0).max(2.0);
                let step = |u: f32| -> Option<f32> { Some(into * c.sign * (at(u + 1.0)? - at(u - 1.0)?)) };
                let (mut bu, mut bv) = (guess, f32::MIN);
                let mut u = (guess - q).round();
                while u <= guess + q {
                    if let Some(v) = step(u) {
                        if v > bv {
                            (bu, bv) = (u, v);
                        }
                    }
                    u += 1.0;
                }
                Some(parabola_peak(bu, step(bu - 1.0)?, bv, step(bu + 1.0)?))
            };
            let u = match (edge(best.1 - width / 2.0, 1.0), edge(best.1 + width / 2.0, -1.0)) {
                (Some(l), Some(r)) if r > l => 0.5 * (l + r),
                _ => best.1,
            };
            centre = (p.0 + u * m.0, p.1 + u * m.1);
            centres[n] = centre;
            n += 1;
            let from = n.saturating_sub(WALK_SPAN);
            if n - from >= 3 {
                if let Some((_, d)) = fit_axis(&centres[from..n]) {
                    // Keep walking forward.
                    dir = if d.0 * dir.0 + d.1 * dir.1 >= 0.0 {
                        d
                    } else {
                        (-d.0, -d.1)
                    };
                }
            }
        }
        // The centres near the middle row, compacted in place (no allocation).
        let mut k = 0;
        for i in 0..n {
            if centres[i].1.abs() <= band {
                centres[k] = centres[i];
                k += 1;
            }
        }
        if k < 3 {
            return None;
        }
        let (point, d) = fit_axis(&centres[..k])?;
        let up = if d.1 <= 0.0 { d } else { (-d.0, -d.1) };
        Some(WalkedAxis {
            start,
            point,
            up,
            width,
        })
    }

    /// The part of `line` (half-res) covered by its supporting edge points,
    /// as a segment [x1, y1, x2, y2] in half-res pixel coordinates.
    fn support_extent(&self, line: &LineHalf, rising: bool, w: usize, h: usize) -> [f32; 4] {
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let (nx, ny) = line.normal();
        let (dx, dy) = (ny, -nx); // up along the line
        let (mut tmin, mut tmax) = (f32::MAX, f32::MIN);
        for p in &self.points {
            let (x, y) = (p.x - cx, p.y - cy);
            if (x * nx + y * ny - line.rho).abs() > 2.0 || ((p.gx * nx + p.gy * ny) > 0.0) != rising {
                continue;
            }
            let t = x * dx + y * dy;
            tmin = tmin.min(t);
            tmax = tmax.max(t);
        }
        if tmin > tmax {
            tmin = 0.0;
            tmax = 0.0;
        }
        let foot = (nx * line.rho + cx, ny * line.rho + cy);
        [
            foot.0 + tmin * dx,
            foot.1 + tmin * dy,
            foot.0 + tmax * dx,
            foot.1 + tmax * dy,
        ]
    }
}

/// A bending pipe's axis at the middle row, from `Pass::walk_band`
/// (centred half-resolution coordinates).
#[derive(Clone, Copy, Debug)]
struct WalkedAxis {
    /// Where the walk started, on the verified stretch's axis.
    start: (f32, f32),
    /// A point on the axis near the middle row.
    point: (f32, f32),
    /// Unit direction along the axis, pointing up the image.
    up: (f32, f32),
    /// The band's width, pixels.
    width: f32,
}

/// Step of the walk along a bending pipe (`Pass::walk_band`), half-resolution pixels.
const WALK_STEP: f32 = 3.0;
/// Two candidates of different passes lie on the same edges when each edge
/// of one is within this angle (degrees) and [`CROSS_RHO_PX`] of the
/// other's ([`RobustParams::cross_support`]).
pub const CROSS_ANGLE_DEG: f32 = 3.0;
/// The distance part of that rule, px at half resolution.
pub const CROSS_RHO_PX: f32 = 4.0;
/// [`Candidate::inner_lines`]: a peak runs along the band when within this
/// of its mean angle, degrees.
pub const INNER_ANGLE_DEG: f32 = 4.0;
/// [`Candidate::inner_lines`]: the smallest votes counted, relative to the
/// band's weaker edge.
pub const INNER_VOTES: f32 = 0.5;
/// [`Candidate::inner_lines`]: how far inside both edges a line must lie,
/// px at half resolution (the edges' own neighbouring peaks stay out).
pub const INNER_MARGIN_PX: f32 = 3.0;
/// [`RobustParams::prefer_outer`]: how far apart in angle an inner band's
/// edge and the outer band's on the same side may be, degrees (the two
/// projections' lines of one pipe differ by a few).
const NESTED_ANGLE_DEG: f32 = 6.0;
/// [`RobustParams::prefer_outer`]: how far inside the outer band's edges
/// the inner band's must lie, half-resolution px.
const NESTED_INSIDE_PX: f32 = 2.0;
/// Most steps of 1 half-resolution px along a band's axis that the axis
/// profiles of [`Pass::floor_through`] and [`Pass::interior_period`] hold
/// (the half-resolution diagonal of a 640×480 frame is 400).
const AXIS_MAX_STEPS: usize = 512;
/// How many of the best candidates of a pass [`Pass::floor_through`] measures.
const FLOOR_CHECKED: usize = 3;
/// Step along the axis of [`Pass::repeats`]' profile, half-resolution px.
const REPEAT_STEP: f32 = 8.0;
/// `Pass::interior_period`: the lags tried (half-resolution px; tile
/// pitches of 24–96 px in the frame), the band-pass's two half-widths
/// (steps), the fewest stations and the least RMS of the band-passed
/// profile (grey levels).
const PERIOD_LAGS: (usize, usize) = (12, 48);
const PERIOD_SMOOTH: usize = 2;
const PERIOD_DETREND: usize = 12;
const PERIOD_MIN_STATIONS: usize = 64;
const PERIOD_MIN_RMS: f32 = 3.0;
/// Step along the axis of [`Pass::floor_through`]'s profiles, half-resolution px.
const THROUGH_STEP: f32 = 2.0;
/// Rounds of [`Pass::refit`] (the first fit on the accumulator's line included).
const REFIT_ROUNDS: usize = 4;
/// [`Pass::shadow_step`]: the profile's longest length (samples), the bed's
/// reach outside the edge (px), the fewest stations behind a sample, the
/// narrowest strip (px) and the widest (a fraction of the band's width).
const SHADOW_PROFILE: usize = 160;
const SHADOW_BED_PX: usize = 8;
const SHADOW_MIN_STATIONS: u32 = 8;
const SHADOW_MIN_STRIP_PX: f32 = 3.0;
const SHADOW_MAX_STRIP: f32 = 0.4;
/// [`Pass::shadow_step`]: the weakest inner step (grey levels over 2 px) and
/// how much stronger than the edge's own it must be.
const SHADOW_MIN_STEP: f32 = 6.0;
const SHADOW_STEP_RATIO: f32 = 1.3;
/// [`Pass::shadow_step`]: the largest change between the strip's two
/// halves, as a fraction of its step from the bed, and the range of its
/// level between the bed's (0) and the interior's (1).
const SHADOW_MAX_RAMP: f32 = 0.5;
const SHADOW_LEVEL: (f32, f32) = (0.15, 0.92);
/// A nested band must leave at least this fraction of the outer band's
/// width as the strip, and be at least `STAIR_MIN_INNER` of it.
const STAIR_MIN_STRIP: f32 = 0.12;
const STAIR_MIN_INNER: f32 = 0.4;
/// The nested band's inner edge needs this fraction of the votes of the
/// outer band's edge it stands in for.
const STAIR_MIN_VOTES: f32 = 0.8;
/// A lane twin's edges run within this angle of the band's, degrees
/// ([`Candidate::lane_twin`]).
const LANE_TWIN_ANGLE_DEG: f32 = 2.0;
/// A lane twin's width differs from the band's by at most this fraction of it.
const LANE_TWIN_WIDTH: f32 = 0.15;
/// A lane twin scores at least this fraction of the band's score.
const LANE_TWIN_SCORE: f32 = 0.5;
/// A band is judged as part of a wider one ([`RobustParams::part_hue`]) when
/// it is at least this fraction of the wider band's width (and narrower by
/// at least `STAIR_MIN_STRIP` of it).
const PART_MIN_INNER: f32 = 0.2;

/// The strip between two nested bands sharing one edge, as
/// `Pass::strip` measures it.
#[derive(Clone, Copy, Debug, Default)]
struct Strip {
    /// Its level between the bed's (0) and the inner band's (1).
    level: Option<f32>,
    /// Its chromaticity between the bed's (0) and the inner band's (1).
    hue: Option<f32>,
}

/// A walk's centre needs this fraction of the verified stretch's contrast.
const WALK_CONTRAST: f32 = 0.5;
/// A walk started inside a verified stretch that crosses the middle row
/// replaces the straight fit only when its tangent differs by more than
/// this, degrees.
const WALK_MIN_TURN_DEG: f32 = 8.0;
/// Largest turn of a walk from a stretch that ends short of the middle row, degrees.
const WALK_MAX_TURN_DEG: f32 = 60.0;
/// Failing steps in a row the walk bridges before it gives up.
const WALK_MAX_MISSES: usize = 3;
/// The walk's direction is fitted through this many of its last centres.
const WALK_SPAN: usize = 8;

/// Marks in `keep` (length `w`; 1 = edge point) the pixels of row `y`
/// (2 ≤ y < h − 2, columns 2..w − 2; the others are set to 0) whose
/// magnitude `mag` (|gx| + |gy|) is at least `thresh` and a maximum along the
/// gradient: of its two neighbours ±off in the gradient's sector, chosen by
/// tan 22.5° ≈ 424/1024 (horizontal when |gy|·1024 < |gx|·424, vertical when
/// |gx|·1024 < |gy|·424, else the diagonal that gx and gy's signs point
/// along), it must exceed the one before and at least equal the one after
/// (so a two-pixel plateau keeps one pixel). All four sectors are compared
/// and then selected, without branches, so the loop vectorises.
fn nms_row(mag: &[u16], gx: &[i16], gy: &[i16], w: usize, y: usize, thresh: u16, keep: &mut [u8]) {
    let n = w - 4;
    let row = |dy: usize, dx: usize| &mag[(y + dy - 1) * w + dx..][..n];
    let (ul, u, ur) = (row(0, 1), row(0, 2), row(0, 3));
    let (l, m, r) = (row(1, 1), row(1, 2), row(1, 3));
    let (dl, d, dr) = (row(2, 1), row(2, 2), row(2, 3));
    let gxr = &gx[y * w + 2..][..n];
    let gyr = &gy[y * w + 2..][..n];
    let out = &mut keep[2..][..n];
    for x in 0..n {
        let v = m[x];
        let (ax, ay) = (gxr[x].unsigned_abs() as u32, gyr[x].unsigned_abs() as u32);
        // 0/1 flags, combined arithmetically so the loop stays branch-free.
        // (Horizontal and vertical exclude each other.)
        let horizontal = u8::from(ay * 1024 < ax * 424);
        let vertical = u8::from(ax * 1024 < ay * 424);
        let diagonal = 1 - horizontal - vertical;
        let same_sign = u8::from((gxr[x] > 0) == (gyr[x] > 0));
        let h_max = u8::from(v > l[x]) & u8::from(v >= r[x]);
        let v_max = u8::from(v > u[x]) & u8::from(v >= d[x]);
        // Offset w + 1 (down-right) when the signs agree, else w − 1.
        let d_same = u8::from(v > ul[x]) & u8::from(v >= dr[x]);
        let d_other = u8::from(v > ur[x]) & u8::from(v >= dl[x]);
        let d_max = (same_sign & d_same) | ((1 - same_sign) & d_other);
        let is_max = (horizontal & h_max) | (vertical & v_max) | (diagonal & d_max);
        out[x] = u8::from(v >= thresh) & is_max;
    }
    keep[..2].fill(0);
    keep[w - 2..].fill(0);
}

/// The angle (modulo 90°, in −90..0) of a tile grid in `proj`, if there is
/// one.
///
/// Rules: Sobel gradients of the plane (before despeckling, so thin grout
/// lines count), every second pixel of every second row, magnitude
/// |gx| + |gy|; those of at least twice the median magnitude (and at least
/// 16) vote their gradient angle (1° bins over 180°), one vote each (so a
/// few strong stripe edges do not outweigh the many faint grout pixels). A
/// grid is two perpendicular directions at once: the weaker of the
/// strongest 5° window θ and the window at θ + 90° must hold at least
/// 4.5 % of all votes and at least 30 % of the stronger. A lone pipe,
/// ripples or rocks give one direction or none. `gx`, `gy` are scratch.
fn tile_grid(proj: &Plane, gx: &mut edges::I16Plane, gy: &mut edges::I16Plane) -> Option<f32> {
    let (w, h) = (proj.width(), proj.height());
    edges::sobel3x3(proj, gx, gy, edges::SobelBorder::Replicate);
    let (gxd, gyd) = (gx.data(), gy.data());
    let mut mags = [0u32; 512];
    for y in (1..h.saturating_sub(1)).step_by(2) {
        for x in (1..w.saturating_sub(1)).step_by(2) {
            let i = y * w + x;
            let m = (gxd[i].unsigned_abs() + gyd[i].unsigned_abs()) as usize;
            mags[(m >> 2).min(511)] += 1;
        }
    }
    let median = (median_bin(&mags) << 2) + 2;
    let strong = (2 * median).max(16) as u32;
    let mut hist = [0f32; 180];
    for y in (1..h.saturating_sub(1)).step_by(2) {
        for x in (1..w.saturating_sub(1)).step_by(2) {
            let i = y * w + x;
            let m = gxd[i].unsigned_abs() as u32 + gyd[i].unsigned_abs() as u32;
            if m >= strong {
                let a = lines::gradient_angle_deg(gyd[i] as f32, gxd[i] as f32);
                hist[(a.round() as i32).rem_euclid(180) as usize] += 1.0;
            }
        }
    }
    let sum: f32 = hist.iter().sum();
    if sum <= 0.0 {
        return None;
    }
    let window = |b: usize| (0..5).map(|k| hist[(b + 178 + k) % 180]).sum::<f32>();
    let (best, peak) = (0..180)
        .map(|b| (b, window(b)))
        .fold((0, 0.0), |acc, x| if x.1 > acc.1 { x } else { acc });
    let across = window((best + 90) % 180);
    let (lo, hi) = (peak.min(across), peak.max(across));
    if lo >= 0.045 * sum && lo >= 0.3 * hi {
        // Gradient angle b is a line's normal: the line angle (from the
        // vertical) equals the normal's angle from the x axis.
        Some((best % 90) as f32 - 90.0)
    } else {
        None
    }
}

/// The hint in half-resolution units.
#[derive(Clone, Copy, Debug)]
struct HintHalf {
    angle: f32,
    offset: f32,
    angle_tol: f32,
    offset_tol: f32,
}

impl HintHalf {
    /// Whether a pair's axis lies inside the window.
    fn contains(&self, left: &LineHalf, right: &LineHalf) -> bool {
        let a = mean_angle(left.angle, right.angle);
        if geometry::angle_diff_deg(a as f64, self.angle as f64).abs() > self.angle_tol as f64 {
            return false;
        }
        let cos = a.to_radians().cos();
        if cos.abs() < 0.05 {
            return false;
        }
        let offset = (left.rho + right.rho) / 2.0 / cos;
        (offset - self.offset).abs() * cos.abs() <= self.offset_tol
    }
}

fn half_res_hint(h: &SearchHint, width: usize, height: usize) -> HintHalf {
    // Full-res offset from centre (W−1)/2 ↔ half-res offset from (W/2−1)/2: x_full = 2 x_half + 0.5.
    let (cxf, _) = geometry::image_centre(width, height);
    let (cxh, _) = geometry::image_centre(width / 2, height / 2);
    let x_half = ((cxf + h.offset_px as f64) - 0.5) / 2.0;
    HintHalf {
        angle: h.angle_deg,
        offset: (x_half - cxh) as f32,
        angle_tol: h.angle_tol_deg.max(1.0),
        offset_tol: (h.offset_tol_px / 2.0).max(2.0),
    }
}

/// Orders two lines so that the first is on the left (smaller ρ along the
/// common normal); returns (left, right, polarity of the left one), or `None`
/// when their normals disagree by more than 90°.
fn order_pair(a: LineHalf, a_pol: Polarity, b: LineHalf) -> Option<(LineHalf, LineHalf, Polarity)> {
    let other = if a_pol == Polarity::Rising {
        Polarity::Falling
    } else {
        Polarity::Rising
    };
    // Lines near ±90° may sit on either side of the wrap; bring b next to a.
    let b = b.beside(a.angle);
    // Flipping a line's normal swaps its polarity.
    let b_pol = if (b.angle - a.angle).abs() > 90.0 { a_pol } else { other };
    if b_pol == a_pol {
        return None;
    }
    if a.rho <= b.rho {
        Some((a, b, a_pol))
    } else {
        Some((b, a, other))
    }
}

/// The sub-pixel position of a peak of value `peak` at `at`, its
/// neighbours 1 px to either side `left` and `right`: the vertex of the
/// parabola through the three, or `at` itself when they do not bend down.
fn parabola_peak(at: f32, left: f32, peak: f32, right: f32) -> f32 {
    let den = left - 2.0 * peak + right;
    if den < 0.0 {
        at + 0.5 * (left - right) / den
    } else {
        at
    }
}

/// Where the colour `strip` lies between `bed`'s (0) and `inner`'s (1) in
/// chromaticity (each channel's share of the three's sum, a point in 3-D):
/// S − E projected on I − E, over |I − E|²; `None` when |I − E| is under
/// `min_gap`. The colours are sums or means of the three channels, in any
/// one scale.
fn hue_between(inner: [f32; 3], strip: [f32; 3], bed: [f32; 3], min_gap: f32) -> Option<f32> {
    let chroma = |c: [f32; 3]| {
        let sum = (c[0] + c[1] + c[2]).max(1e-3);
        c.map(|x| x / sum)
    };
    let (ci, cs, ce) = (chroma(inner), chroma(strip), chroma(bed));
    let d = [ci[0] - ce[0], ci[1] - ce[1], ci[2] - ce[2]];
    let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    (dd.sqrt() >= min_gap).then(|| ((cs[0] - ce[0]) * d[0] + (cs[1] - ce[1]) * d[1] + (cs[2] - ce[2]) * d[2]) / dd)
}

/// Perpendicular distance between two nearly parallel lines, measured at the
/// foot of the centre on their mean axis.
fn pair_width(left: &LineHalf, right: &LineHalf) -> f32 {
    let a = mean_angle(left.angle, right.angle).to_radians();
    let (nx, ny) = (a.cos(), a.sin());
    // Point on each line nearest the centre, projected on the mean normal.
    let (l, r) = (left.normal(), right.normal());
    let pl = (l.0 * left.rho * nx + l.1 * left.rho * ny) / (l.0 * nx + l.1 * ny).max(1e-3);
    let pr = (r.0 * right.rho * nx + r.1 * right.rho * ny) / (r.0 * nx + r.1 * ny).max(1e-3);
    pr - pl
}

/// The value of `img` at the pixel nearest the centred position (x, y),
/// (`cx`, `cy`) being the plane's centre; `None` outside the plane.
fn sample_centred(img: &Plane, cx: f32, cy: f32, x: f32, y: f32) -> Option<f32> {
    index_centred((img.width(), img.height()), cx, cy, x, y).map(|i| img.data()[i] as f32)
}

/// The row-major index in a `w`×`h` plane of the pixel nearest to centred
/// coordinates (`x`, `y`) (`cx`, `cy`: the plane's centre), `None` outside
/// the plane: the rule of [`sample_centred`] and [`points_across`].
fn index_centred((w, h): (usize, usize), cx: f32, cy: f32, x: f32, y: f32) -> Option<usize> {
    let (xi, yi) = ((x + cx).round(), (y + cy).round());
    (xi >= 0.0 && yi >= 0.0 && xi < w as f32 && yi < h as f32).then(|| yi as usize * w + xi as usize)
}

/// Where the cross line `p + u·m` meets the line of unit normal `n` and
/// offset `rho` (n·x = ρ): the `u` of the crossing, px along `m`.
fn crossing(n: (f32, f32), rho: f32, p: (f32, f32), m: (f32, f32)) -> f32 {
    (rho - (n.0 * p.0 + n.1 * p.1)) / (n.0 * m.0 + n.1 * m.1)
}

/// The mean of `img` at `k` ≥ 2 points evenly spaced from `from` to `to` px
/// along the cross line `p + u·m` (centred coordinates, nearest pixel);
/// `None` when one of them falls outside the plane.
fn mean_across(img: &Plane, p: (f32, f32), m: (f32, f32), from: f32, to: f32, k: usize) -> Option<f32> {
    let mut sum = 0.0;
    for i in points_across((img.width(), img.height()), p, m, from, to, k) {
        sum += img.data()[i?] as f32;
    }
    Some(sum / k as f32)
}

/// The row-major indices in a `w`×`h` plane of the `k` ≥ 2 points of
/// [`mean_across`]: evenly spaced from `from` to `to` px along the cross
/// line `p + u·m` (centred coordinates, nearest pixel, as
/// [`sample_centred`]); `None` for a point outside the plane.
fn points_across(
    (w, h): (usize, usize),
    p: (f32, f32),
    m: (f32, f32),
    from: f32,
    to: f32,
    k: usize,
) -> impl Iterator<Item = Option<usize>> {
    let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
    (0..k).map(move |i| {
        let u = from + (to - from) * i as f32 / (k - 1) as f32;
        index_centred((w, h), cx, cy, p.0 + u * m.0, p.1 + u * m.1)
    })
}

/// The order in which candidates are verified: those in the search hint's
/// window first, then more votes on the weaker edge, then more on the
/// stronger edge, then [`lines_order`]. A total order, so the verified set
/// and its order do not depend on the sort algorithm (an unstable sort broke
/// ties between equal vote counts differently when the candidate type
/// changed size).
fn candidate_order(x: &Candidate, y: &Candidate) -> std::cmp::Ordering {
    y.in_hint
        .cmp(&x.in_hint)
        .then(y.votes.cmp(&x.votes))
        .then(y.votes_strong.cmp(&x.votes_strong))
        .then_with(|| lines_order(x, y))
}

/// The last tie-breaker of every sort of candidates: the left line's ρ,
/// then its angle, then the right line's ρ and angle, each ascending
/// (`f32::total_cmp`).
fn lines_order(x: &Candidate, y: &Candidate) -> std::cmp::Ordering {
    let key = |c: &Candidate| [c.left.rho, c.left.angle, c.right.rho, c.right.angle];
    key(x)
        .iter()
        .zip(&key(y))
        .map(|(a, b)| a.total_cmp(b))
        .find(|o| o.is_ne())
        .unwrap_or(std::cmp::Ordering::Equal)
}

/// A penalty factor: 1 up to `onset`, falling linearly to `penalty` at
/// `full` and staying there.
fn ramp(v: f32, (onset, full): (f32, f32), penalty: f32) -> f32 {
    1.0 - (1.0 - penalty) * ((v - onset) / (full - onset)).clamp(0.0, 1.0)
}

/// |a − b| for line angles (degrees, modulo 180°), in 0..=90.
fn angle_gap_deg(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

fn mean_angle(a: f32, b: f32) -> f32 {
    (a + (a + geometry::angle_diff_deg(b as f64, a as f64) as f32)) / 2.0
}

/// Whether `cands[i]` has a lane twin among `cands` (the rule is on
/// [`Candidate::lane_twin`]). Widths are compared at the centre
/// ([`pair_width`]); a candidate with no score has none.
fn has_lane_twin(cands: &[Candidate], i: usize) -> bool {
    let a = &cands[i];
    if a.score <= 0.0 {
        return false;
    }
    let wa = pair_width(&a.left, &a.right).abs();
    let parallel = |x: &LineHalf, y: &LineHalf| {
        geometry::angle_diff_deg(x.angle as f64, y.angle as f64).abs() <= LANE_TWIN_ANGLE_DEG as f64
    };
    cands.iter().any(|b| {
        b.score >= LANE_TWIN_SCORE * a.score
            && b.sign == a.sign
            && parallel(&a.left, &b.left)
            && parallel(&a.right, &b.right)
            && (pair_width(&b.left, &b.right).abs() - wa).abs() <= LANE_TWIN_WIDTH * wa
            && !overlaps(a, b)
    })
}

/// Two candidates share an edge or their interiors overlap.
fn overlaps(a: &Candidate, b: &Candidate) -> bool {
    a.left.near(&b.left, 6.0, 4.0) || a.right.near(&b.right, 6.0, 4.0) || {
        geometry::angle_diff_deg(a.left.angle as f64, b.left.angle as f64).abs() < 10.0
            && a.left.rho < b.right.rho
            && b.left.rho < a.right.rho
    }
}

/// Whether `inner` lies inside `outer` ([`RobustParams::prefer_outer`]):
/// with all four lines brought beside `outer`'s left edge across the ±90°
/// wrap ([`LineHalf::beside`]) and each pair ordered by ρ, each of
/// `inner`'s edges within [`NESTED_ANGLE_DEG`] of `outer`'s on its side and
/// at least [`NESTED_INSIDE_PX`] inside it, and `inner`'s ρ gap under half
/// of `outer`'s.
fn nested_in(inner: &Candidate, outer: &Candidate) -> bool {
    let beside = |c: &Candidate| {
        let (a, b) = (c.left.beside(outer.left.angle), c.right.beside(outer.left.angle));
        if a.rho <= b.rho {
            (a, b)
        } else {
            (b, a)
        }
    };
    let ((il, ir), (ol, or)) = (beside(inner), beside(outer));
    (il.angle - ol.angle).abs() < NESTED_ANGLE_DEG
        && (ir.angle - or.angle).abs() < NESTED_ANGLE_DEG
        && il.rho > ol.rho + NESTED_INSIDE_PX
        && ir.rho < or.rho - NESTED_INSIDE_PX
        && ir.rho - il.rho < 0.5 * (or.rho - ol.rho)
}

/// Length of `line`'s intersection with the w×h plane.
fn visible_length(line: &LineHalf, w: usize, h: usize) -> f32 {
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let (nx, ny) = line.normal();
    let (px, py) = (cx + (nx * line.rho) as f64, cy + (ny * line.rho) as f64);
    match geometry::clip_line(px, py, ny as f64, -nx as f64, w, h) {
        Some(s) => ((s[2] - s[0]).hypot(s[3] - s[1])) as f32,
        None => 0.0,
    }
}

/// Total-least-squares axis through points: their mean and the unit
/// direction of the principal axis (sign arbitrary); `None` with fewer than
/// 2 points or when they coincide.
fn fit_axis(pts: &[(f32, f32)]) -> Option<((f32, f32), (f32, f32))> {
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f32;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |(a, b), &(x, y)| (a + x, b + y));
    let (mx, my) = (mx / n, my / n);
    let (mut sxx, mut sxy, mut syy) = (0f32, 0f32, 0f32);
    for &(x, y) in pts {
        let (u, v) = (x - mx, y - my);
        sxx += u * u;
        sxy += u * v;
        syy += v * v;
    }
    if sxx + syy < 1e-6 {
        return None;
    }
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some(((mx, my), (theta.cos(), theta.sin())))
}

/// Total-least-squares line through centred points (x, y); `None` with fewer
/// than 2 points. The result's normal is turned to agree with `like`.
fn fit_line(pts: &[(f32, f32)], like: &LineHalf) -> Option<LineHalf> {
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0f64, 0f64), |(a, b), &(x, y)| (a + x as f64, b + y as f64));
    let (mx, my) = (mx / n, my / n);
    let (mut sxx, mut sxy, mut syy) = (0f64, 0f64, 0f64);
    for &(x, y) in pts {
        let (u, v) = (x as f64 - mx, y as f64 - my);
        sxx += u * u;
        sxy += u * v;
        syy += v * v;
    }
    // Direction = principal axis; normal perpendicular to it.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (dx, dy) = (theta.cos(), theta.sin());
    let (mut nx, mut ny) = (-dy, dx);
    let (lx, ly) = like.normal();
    if nx * lx as f64 + ny * ly as f64 <= 0.0 {
        nx = -nx;
        ny = -ny;
    }
    // Keep the normal in the same half-plane convention as `like` (cos ≥ 0 or as given).
    let angle = ny.atan2(nx).to_degrees();
    let rho = mx * nx + my * ny;
    Some(LineHalf {
        angle: angle as f32,
        rho: rho as f32,
    })
}

/// The noise of a plane, in its grey levels: the median absolute difference
/// between horizontal neighbours over every 4th row (the smallest whole
/// level that half of them reach) × 1.4826 / √2, which is the standard
/// deviation of Gaussian pixel noise. Steps and texture barely move it (they
/// are a minority of the differences). 0 for a plane narrower than 2 pixels.
fn plane_noise(p: &Plane) -> f32 {
    let (w, h) = (p.width(), p.height());
    let mut hist = [0u32; 256];
    for y in (0..h).step_by(4) {
        let row = &p.data()[y * w..(y + 1) * w];
        for x in row.windows(2) {
            hist[(x[0] as i32 - x[1] as i32).unsigned_abs() as usize] += 1;
        }
    }
    1.4826 * median_bin(&hist) as f32 / std::f32::consts::SQRT_2
}

/// The median bin of a histogram: the first bin at which the running count
/// reaches half the total (0 for an empty histogram).
fn median_bin(hist: &[u32]) -> usize {
    let total: u32 = hist.iter().sum();
    let mut acc = 0;
    hist.iter()
        .position(|&n| {
            acc += n;
            2 * acc >= total
        })
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_noise_is_the_pixel_noise_and_not_the_steps_of_a_scene() {
        // Gaussian noise of σ 10 (Box–Muller on a fixed LCG) on a flat
        // level, then the same noise on bands 20 px wide stepping by 60
        // levels: both read 10 within a grey level; without noise, 0.
        let mut state = 12345u64;
        let mut uniform = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (w, h) = (320, 240);
        let mut flat = vec![0u8; w * h];
        let mut bands = vec![0u8; w * h];
        let mut clean = vec![0u8; w * h];
        for (i, ((f, b), c)) in flat.iter_mut().zip(bands.iter_mut()).zip(clean.iter_mut()).enumerate() {
            let g = (-2.0 * uniform().ln()).sqrt() * (2.0 * std::f64::consts::PI * uniform()).cos();
            let level = if (i % w / 20) % 2 == 0 { 90.0 } else { 150.0 };
            *f = (120.0 + 10.0 * g).round().clamp(0.0, 255.0) as u8;
            *b = (level + 10.0 * g).round().clamp(0.0, 255.0) as u8;
            *c = level as u8;
        }
        let noise = |d: Vec<u8>| plane_noise(&Plane::from_vec(w, h, d).unwrap());
        let (f, b) = (noise(flat), noise(bands));
        assert!((f - 10.0).abs() < 1.0, "flat: {f}");
        assert!((b - 10.0).abs() < 1.0, "bands: {b}");
        assert_eq!(noise(clean), 0.0);
        let narrow = Plane::from_vec(1, 240, vec![7u8; 240]).unwrap();
        assert_eq!(plane_noise(&narrow), 0.0, "a plane 1 px wide");
    }

    #[test]
    fn beside_brings_a_line_across_the_wrap_with_its_rho_negated() {
        let l = LineHalf {
            angle: -88.0,
            rho: 10.0,
        };
        assert_eq!(
            l.beside(89.0),
            LineHalf {
                angle: 92.0,
                rho: -10.0
            }
        );
        assert_eq!(l.beside(-80.0), l);
        let r = LineHalf { angle: 87.0, rho: -4.0 };
        assert_eq!(r.beside(-89.0), LineHalf { angle: -93.0, rho: 4.0 });
    }

    #[test]
    fn nested_in_takes_a_narrow_band_inside_a_wide_one_on_either_side_of_the_wrap() {
        let outer = band((20.0, -30.0), (22.0, 30.0), 1.0, 0.0, 0.0);
        // Inside, under half the width, edges within 6°.
        assert!(nested_in(&band((24.0, -10.0), (24.0, 5.0), 1.0, 0.0, 0.0), &outer));
        // Not under half the width; touching the outer edge; 7° off.
        assert!(!nested_in(&band((20.0, -20.0), (22.0, 15.0), 1.0, 0.0, 0.0), &outer));
        assert!(!nested_in(&band((20.0, -29.0), (22.0, -10.0), 1.0, 0.0, 0.0), &outer));
        assert!(!nested_in(&band((27.0, -10.0), (27.0, 5.0), 1.0, 0.0, 0.0), &outer));
        assert!(!nested_in(&outer, &band((24.0, -10.0), (24.0, 5.0), 1.0, 0.0, 0.0)));
        // A horizontal pipe: the outer band's lines at +89°, the inner's at
        // −89° (the same direction across the wrap, ρ negated).
        let outer = band((89.0, -30.0), (89.0, 30.0), 1.0, 0.0, 0.0);
        assert!(nested_in(&band((-89.0, -5.0), (-89.0, 10.0), 1.0, 0.0, 0.0), &outer));
        assert!(!nested_in(&band((-89.0, -25.0), (-89.0, 40.0), 1.0, 0.0, 0.0), &outer));
    }

    /// The rule of [`nms_row`], pixel by pixel with branches.
    fn nms_reference(mag: &[u16], gx: &[i16], gy: &[i16], w: usize, i: usize, thresh: u16) -> bool {
        let (ax, ay) = (gx[i].unsigned_abs() as u32, gy[i].unsigned_abs() as u32);
        let off = if ay * 1024 < ax * 424 {
            1
        } else if ax * 1024 < ay * 424 {
            w
        } else if (gx[i] > 0) == (gy[i] > 0) {
            w + 1
        } else {
            w - 1
        };
        mag[i] >= thresh && mag[i] > mag[i - off] && mag[i] >= mag[i + off]
    }

    fn band(left: (f32, f32), right: (f32, f32), sign: f32, score: f32, confidence: f32) -> Candidate {
        Candidate {
            left: LineHalf {
                angle: left.0,
                rho: left.1,
            },
            right: LineHalf {
                angle: right.0,
                rho: right.1,
            },
            sign,
            score,
            confidence,
            ..Default::default()
        }
    }

    #[test]
    fn support_is_the_best_score_on_the_same_two_edges_of_either_sign() {
        let pass = Pass {
            candidates: vec![
                // Same edges, opposite sign, within the tolerances: counts.
                band((11.0, -20.0), (12.5, 23.5), -1.0, 7.0, 0.6),
                band((10.0, -21.0), (10.0, 20.0), 1.0, 5.0, 0.6),
                // One edge shared only (a half of the band): does not count.
                band((10.0, -20.0), (10.0, 2.0), 1.0, 30.0, 0.9),
                // Beyond the angle tolerance on one edge: does not count.
                band((10.0, -20.0), (10.0 + CROSS_ANGLE_DEG, 20.0), 1.0, 40.0, 0.9),
                // The same edges but not verified (past `verified`): does not count.
                band((10.0, -20.0), (10.0, 20.0), 1.0, 50.0, 0.9),
            ],
            verified: 4,
            ..Default::default()
        };
        let c = band((10.0, -20.0), (10.0, 20.0), 1.0, 20.0, 0.8);
        assert_eq!(pass.support_for(&c), 7.0);
        let elsewhere = band((-40.0, 60.0), (-40.0, 90.0), 1.0, 20.0, 0.8);
        assert_eq!(pass.support_for(&elsewhere), 0.0);
    }

    #[test]
    fn rank_puts_reportable_first_then_score_plus_weighted_support_then_own_score() {
        let p = RobustParams::default();
        let strong_alone = band((0.0, -10.0), (0.0, 10.0), 1.0, 40.0, 0.9);
        let seen_twice = band((0.0, -10.0), (0.0, 10.0), 1.0, 30.0, 0.9);
        assert!(rank(&seen_twice, 15.0, &p) > rank(&strong_alone, 0.0, &p));
        assert!(rank(&seen_twice, 5.0, &p) < rank(&strong_alone, 0.0, &p));
        let unsure = band((0.0, -10.0), (0.0, 10.0), 1.0, 90.0, p.min_confidence - 0.01);
        assert!(rank(&unsure, 90.0, &p) < rank(&seen_twice, 0.0, &p));
        let off = RobustParams {
            cross_support: 0.0,
            ..p.clone()
        };
        assert!(rank(&seen_twice, 15.0, &off) < rank(&strong_alone, 0.0, &off));
        // One band in both passes: each winner's support is the other's
        // score, the sums tie, and the one its own pass scored higher wins.
        let clear = band((0.0, -10.0), (0.0, 10.0), 1.0, 90.0, 0.9);
        let faint = band((0.0, -10.0), (0.0, 10.0), 1.0, 35.0, 0.9);
        let (a, b) = (rank(&clear, faint.score, &p), rank(&faint, clear.score, &p));
        assert_eq!(a.1, b.1);
        assert!(a > b);
    }

    #[test]
    fn candidates_are_ordered_the_same_whatever_order_they_come_in() {
        let with_votes = |left_rho: f32, votes: u32, strong: u32, in_hint: bool| Candidate {
            votes,
            votes_strong: strong,
            in_hint,
            ..band((5.0, left_rho), (5.0, left_rho + 30.0), 1.0, 0.0, 0.0)
        };
        let want = [
            with_votes(40.0, 10, 10, true),
            with_votes(-30.0, 50, 90, false),
            with_votes(-60.0, 50, 70, false),
            with_votes(-50.0, 50, 70, false),
            with_votes(10.0, 50, 70, false),
            with_votes(0.0, 20, 20, false),
        ];
        // Every rotation and its reverse, sorted, gives `want`.
        for k in 0..want.len() {
            for reverse in [false, true] {
                let mut v = want.to_vec();
                v.rotate_left(k);
                if reverse {
                    v.reverse();
                }
                v.sort_unstable_by(candidate_order);
                let got: Vec<f32> = v.iter().map(|c| c.left.rho).collect();
                let expected: Vec<f32> = want.iter().map(|c| c.left.rho).collect();
                assert_eq!(got, expected, "rotation {k}, reversed {reverse}");
            }
        }
        // The last tie-breaker (also of the sort by score): the left line's ρ first.
        let (a, b) = (with_votes(-5.0, 1, 1, false), with_votes(5.0, 1, 1, false));
        assert_eq!(lines_order(&a, &b), std::cmp::Ordering::Less);
        assert_eq!(lines_order(&b, &a), std::cmp::Ordering::Greater);
        assert_eq!(lines_order(&a, &a), std::cmp::Ordering::Equal);
    }

    #[test]
    fn nms_row_follows_its_rule_on_every_pixel() {
        let (w, h) = (37, 11);
        // A small LCG: gradients of every sign and sector, plateaus included.
        let mut state = 12345u32;
        let mut next = |m: u32| {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (state >> 16) % m
        };
        let gx: Vec<i16> = (0..w * h).map(|_| next(41) as i16 - 20).collect();
        let gy: Vec<i16> = (0..w * h).map(|_| next(41) as i16 - 20).collect();
        let mag: Vec<u16> = gx
            .iter()
            .zip(&gy)
            .map(|(a, b)| a.unsigned_abs() + b.unsigned_abs())
            .collect();
        let mut keep = vec![9u8; w];
        let mut kept = 0;
        for y in 2..h - 2 {
            nms_row(&mag, &gx, &gy, w, y, 12, &mut keep);
            for (x, &k) in keep.iter().enumerate() {
                let want = (2..w - 2).contains(&x) && nms_reference(&mag, &gx, &gy, w, y * w + x, 12);
                assert_eq!(k == 1, want, "pixel ({x}, {y})");
                kept += usize::from(want);
            }
        }
        assert!(kept > 10, "the data should have maxima ({kept})");
    }
}
