//! The robust detector's scene rules, each on a pair of painted frames that
//! differ only in what the rule looks at: the floor's texture running on
//! through a band or hidden under it, a band alone or one of a periodic
//! set, a lane stripe with its tiles' grout across it or a plain band (in
//! the band's own projection or only in the other), a slanted pipe with a
//! thin highlight along it, a pipe with a broad highlight along its middle, a
//! band spanning several ripple crests or a shaded pipe, a pipe that ends in
//! view from the near field or from the far field,
//! a pipe and a rope, a pipe with its cast shadow or with a lit side of
//! its own colour, a pipe narrowing
//! towards the top of the frame (perspective) or towards the bottom, a
//! bending pipe measured by its tangent at the middle row, and a faint
//! pipe and a rope with soft edges under strong noise; a pipe between
//! two lane stripes of one width.
//!
//! The frames are drawn here (not by the synthetic generator) so that each
//! test controls its scene exactly: a flat floor with a little seeded noise,
//! bands along an axis at `angle` degrees from the vertical through
//! (centre x + `offset`, centre y), and a cylinder's shading across a pipe.

use pipetrack_common::{FrameBuf, PixelFormat};
use pipetrack_vision::robust::{Candidate, RobustDetector, RobustParams};

const W: usize = 640;
const H: usize = 480;

/// A grey frame being painted, values 0–255 before the final rounding.
struct Canvas {
    v: Vec<f32>,
}

/// Across and along coordinates of pixel (x, y) for an axis at `angle`
/// degrees from the vertical through (centre x + `offset`, centre y):
/// `across` grows to the right of the axis, `along` down the image.
fn axis_coords(x: usize, y: usize, angle: f32, offset: f32) -> (f32, f32) {
    let (cx, cy) = ((W as f32 - 1.0) / 2.0 + offset, (H as f32 - 1.0) / 2.0);
    let a = angle.to_radians();
    let (dx, dy) = (x as f32 - cx, y as f32 - cy);
    (dx * a.cos() + dy * a.sin(), -dx * a.sin() + dy * a.cos())
}

impl Canvas {
    fn floor(level: f32) -> Self {
        Canvas { v: vec![level; W * H] }
    }

    /// Lines of `value`, `width` px wide, every `period` px in x and in y.
    fn grout(&mut self, period: usize, width: usize, value: f32) {
        for y in 0..H {
            for x in 0..W {
                if x % period < width || y % period < width {
                    self.v[y * W + x] = value;
                }
            }
        }
    }

    /// Adds a smooth mottle of about ±`amp` grey levels (three plane waves
    /// at unrelated wavelengths of 23–61 px and directions).
    fn mottle(&mut self, amp: f32) {
        for y in 0..H {
            for x in 0..W {
                let (x, y) = (x as f32, y as f32);
                let m = (x * 0.103 + y * 0.041).sin() + (x * -0.037 + y * 0.089).sin() + (x * 0.071 - y * 0.122).sin();
                self.v[y as usize * W + x as usize] += amp / 3.0 * m;
            }
        }
    }

    /// A band of `width` px across the axis, over the stretch of the axis
    /// with `along` in `[from, to]`; each pixel's value is `f(u)`, u the
    /// position across the band from 0 (left edge) to 1 (right edge), and
    /// pixels where `keep` says so are left alone.
    #[allow(clippy::too_many_arguments)]
    fn band(
        &mut self,
        angle: f32,
        offset: f32,
        width: f32,
        from: f32,
        to: f32,
        f: impl Fn(f32) -> f32,
        keep: impl Fn(usize, usize) -> bool,
    ) {
        for y in 0..H {
            for x in 0..W {
                let (across, along) = axis_coords(x, y, angle, offset);
                let u = across / width + 0.5;
                if (0.0..=1.0).contains(&u) && along >= from && along <= to && !keep(x, y) {
                    self.v[y * W + x] = f(u);
                }
            }
        }
    }

    /// Adds seeded Gaussian noise of standard deviation `sigma` grey levels
    /// to every pixel (Box–Muller on [`lcg`] from `seed`; pick seeds other
    /// than `frame`'s).
    fn noise(&mut self, sigma: f32, seed: u64) {
        let mut state = seed;
        let mut uniform = move || ((lcg(&mut state) >> 11) as f32 + 0.5) / (1u64 << 53) as f32;
        for v in &mut self.v {
            let g = (-2.0 * uniform().ln()).sqrt() * (std::f32::consts::TAU * uniform()).cos();
            *v += sigma * g;
        }
    }

    /// The painted frame with seeded noise of ±3 grey levels, as RGB8.
    fn frame(&self) -> FrameBuf {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut data = Vec::with_capacity(W * H * 3);
        for &v in &self.v {
            let noise = ((lcg(&mut state) >> 33) % 7) as f32 - 3.0;
            let g = (v + noise).round().clamp(0.0, 255.0) as u8;
            data.extend_from_slice(&[g, g, g]);
        }
        FrameBuf::from_vec(W as u32, H as u32, PixelFormat::Rgb8, data).unwrap()
    }
}

/// One step of the painted frames' generator (Knuth's 64-bit LCG): advances
/// `state` and returns it.
fn lcg(state: &mut u64) -> u64 {
    *state = state
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1_442_695_040_888_963_407);
    *state
}

/// The three painted planes (red, green, blue) as one RGB8 frame, with the
/// same seeded noise as [`Canvas::frame`], alike on all three channels.
fn rgb_frame(planes: [&Canvas; 3]) -> FrameBuf {
    let [r, g, b] = planes.map(|c| c.frame().view().data().to_vec());
    let data = (0..W * H).flat_map(|i| [r[3 * i], g[3 * i], b[3 * i]]).collect();
    FrameBuf::from_vec(W as u32, H as u32, PixelFormat::Rgb8, data).unwrap()
}

/// A cylinder lit from above-left: bright along the middle, darker rims.
fn cylinder(base: f32, amp: f32) -> impl Fn(f32) -> f32 {
    move |u| base + amp * (1.0 - (2.0 * u - 0.8).powi(2)).max(0.0)
}

/// The verified candidates (of either pass) at the band at (`angle`,
/// `offset`): measured within 4° and 15 px of it.
fn candidates_near(det: &RobustDetector, angle: f64, offset: f64) -> impl Iterator<Item = Candidate> + '_ {
    (0..det.passes())
        .flat_map(|k| det.candidates(k).iter().copied())
        .filter(move |c| {
            c.measure(W, H).is_some_and(|m| {
                pipetrack_common::geometry::angle_diff_deg(m.angle_deg, angle).abs() <= 4.0
                    && (m.offset_px - offset).abs() <= 15.0
            })
        })
}

/// The best-scoring of [`candidates_near`] the band at (`angle`,
/// `offset`), if any.
fn candidate_at(det: &RobustDetector, angle: f64, offset: f64) -> Option<Candidate> {
    candidates_near(det, angle, offset).max_by(|a, b| a.score.total_cmp(&b.score))
}

#[test]
fn a_band_the_floor_grout_runs_through_is_floor_and_one_that_hides_it_is_a_pipe() {
    // A tiled floor; a dark band along the grid, 60 px wide, once painted
    // with the grout crossing it (a lane stripe) and once lying over it.
    let (angle, offset, width) = (0.0, -80.0, 60.0);
    let mut lane = Canvas::floor(170.0);
    lane.grout(40, 3, 120.0);
    lane.band(
        angle,
        offset,
        width,
        -1e4,
        1e4,
        |_| 60.0,
        |x, y| x % 40 < 3 || y % 40 < 3,
    );
    let mut pipe = Canvas::floor(170.0);
    pipe.grout(40, 3, 120.0);
    pipe.band(angle, offset, width, -1e4, 1e4, |_| 60.0, |_, _| false);
    let mut det = RobustDetector::new(RobustParams::default());
    det.detect(&lane.frame().view(), None);
    let lane_c = candidate_at(&det, angle as f64, offset as f64).expect("the lane stripe is a candidate");
    det.detect(&pipe.frame().view(), None);
    let pipe_c = candidate_at(&det, angle as f64, offset as f64).expect("the band is a candidate");
    assert!(lane_c.floor_checked && pipe_c.floor_checked);
    assert!(
        lane_c.through.abs() >= 0.45,
        "grout through the lane: |through| {}",
        lane_c.through
    );
    assert!(
        pipe_c.through.abs() <= 0.2,
        "grout hidden under the band: |through| {}",
        pipe_c.through
    );
    assert!(lane_c.score < 0.5 * pipe_c.score, "{lane_c:?}\n{pipe_c:?}");
}

#[test]
fn a_band_among_parallel_copies_repeats_and_a_lone_band_does_not() {
    // Troughs 30 px wide every 70 px across the whole frame (ripples), and
    // the middle one alone.
    let (angle, width) = (20.0f32, 30.0);
    let trough = |u: f32| 150.0 - 70.0 * (std::f32::consts::PI * u).sin();
    let mut ripples = Canvas::floor(150.0);
    for k in -6..=6 {
        ripples.band(angle, k as f32 * 70.0, width, -1e4, 1e4, trough, |_, _| false);
    }
    let mut lone = Canvas::floor(150.0);
    lone.band(angle, 0.0, width, -1e4, 1e4, trough, |_, _| false);
    let mut det = RobustDetector::new(RobustParams::default());
    det.detect(&ripples.frame().view(), None);
    let rip = candidate_at(&det, angle as f64, 0.0).expect("the middle trough is a candidate");
    let lone_det = {
        let mut d = RobustDetector::new(RobustParams::default());
        let out = d.detect(&lone.frame().view(), None);
        let c = candidate_at(&d, angle as f64, 0.0).expect("the lone trough is a candidate");
        (out, c)
    };
    assert!(rip.floor_checked, "{rip:?}");
    assert!(rip.repeat >= 0.7, "repeat among ripples {}", rip.repeat);
    assert!(lone_det.1.repeat <= 0.2, "repeat of a lone band {}", lone_det.1.repeat);
    assert!(rip.confidence < lone_det.1.confidence, "{rip:?}\n{:?}", lone_det.1);
    assert!(lone_det.0.found, "the lone shaded band is reported: {:?}", lone_det.0);
}

#[test]
fn a_pipe_that_ends_in_view_is_judged_on_its_stretch_when_it_comes_from_the_near_field() {
    // A shaded pipe entering across the left border and ending 20 px below
    // the middle row (near field), and its mirror image entering across the
    // left border and ending 20 px above it (far field): same length.
    let (offset, width) = (100.0f32, 50.0);
    let cy = (H as f32 - 1.0) / 2.0;
    let mut near = Canvas::floor(90.0);
    near.band(65.0, offset, width, -1e4, 1e4, cylinder(150.0, 50.0), |_, y| {
        (y as f32) < cy + 20.0
    });
    let mut far = Canvas::floor(90.0);
    far.band(-65.0, offset, width, -1e4, 1e4, cylinder(150.0, 50.0), |_, y| {
        (y as f32) > cy - 20.0
    });
    let mut det = RobustDetector::new(RobustParams::default());
    det.detect(&near.frame().view(), None);
    let c = candidate_at(&det, 65.0, offset as f64).expect("the near pipe is a candidate");
    assert!(c.ends_in_frame.is_some(), "near field: {c:?}");
    det.detect(&far.frame().view(), None);
    let c = candidate_at(&det, -65.0, offset as f64).expect("the far pipe is a candidate");
    assert!(c.ends_in_frame.is_none(), "far field: {c:?}");
}

#[test]
fn a_band_with_grout_lines_across_it_at_a_tile_pitch_is_a_lane_stripe() {
    // A flat floor that shows no grid (turbid water hides the grout on the
    // light tiles); a dark band 60 px wide, once with lighter grout lines
    // across it every 50 px (the joints between a lane's dark tiles) and
    // once plain. Both are shaded alike, so only the repetition differs.
    let (angle, offset, width) = (10.0f32, -60.0f32, 60.0);
    let shade = cylinder(50.0, 20.0);
    let mut lane = Canvas::floor(170.0);
    lane.band(angle, offset, width, -1e4, 1e4, &shade, |_, _| false);
    let between_joints = |x, y| axis_coords(x, y, angle, offset).1.rem_euclid(50.0) >= 4.0;
    lane.band(angle, offset, width, -1e4, 1e4, |_| 100.0, between_joints);
    let mut pipe = Canvas::floor(170.0);
    pipe.band(angle, offset, width, -1e4, 1e4, &shade, |_, _| false);
    let mut det = RobustDetector::new(RobustParams::default());
    det.detect(&lane.frame().view(), None);
    let lane_c = candidate_at(&det, angle as f64, offset as f64).expect("the lane stripe is a candidate");
    let pipe_out = det.detect(&pipe.frame().view(), None);
    let pipe_c = candidate_at(&det, angle as f64, offset as f64).expect("the band is a candidate");
    assert!(lane_c.floor_checked && pipe_c.floor_checked);
    assert!(lane_c.period >= 0.5, "grout across the lane: period {}", lane_c.period);
    assert!(pipe_c.period <= 0.2, "a plain band: period {}", pipe_c.period);
    // The floor beside shows no grout, so the floor-through rule cannot
    // tell them apart.
    assert!(lane_c.through.abs() < 0.25, "{lane_c:?}");
    assert!(lane_c.confidence <= 0.25 * pipe_c.confidence, "{lane_c:?}\n{pipe_c:?}");
    assert!(pipe_out.found, "the plain shaded band is reported: {pipe_out:?}");
}

#[test]
fn grout_that_only_the_other_projection_shows_still_marks_a_lane_stripe() {
    // A band that differs from the floor in hue, not in brightness (red
    // paint on grey tiles: about the same luma), with neutral lighter grout
    // lines across it every 50 px that the turbid floor beside it does not
    // show. The hue projection, where the band's edges are, sees a flat
    // band; only the brightness projection sees the grout. The same band
    // without grout is the control.
    let (angle, offset, width) = (-12.0f32, 70.0f32, 60.0);
    let paint = |planes: [&mut Canvas; 3], grout: bool| {
        for (plane, level) in planes.into_iter().zip([180.0f32, 90.0, 90.0]) {
            plane.band(angle, offset, width, -1e4, 1e4, |_| level, |_, _| false);
            if grout {
                let joint = |x, y| axis_coords(x, y, angle, offset).1.rem_euclid(50.0) >= 4.0;
                plane.band(angle, offset, width, -1e4, 1e4, |_| level + 30.0, joint);
            }
        }
    };
    let floors = || [Canvas::floor(120.0), Canvas::floor(120.0), Canvas::floor(120.0)];
    let (mut lane, mut plain) = (floors(), floors());
    let [a, b, c] = &mut lane;
    paint([a, b, c], true);
    let [a, b, c] = &mut plain;
    paint([a, b, c], false);
    let (lane, plain) = (
        rgb_frame([&lane[0], &lane[1], &lane[2]]),
        rgb_frame([&plain[0], &plain[1], &plain[2]]),
    );
    let measure = |both: bool| {
        let mut det = RobustDetector::new(RobustParams {
            lane_period_both: both,
            ..Default::default()
        });
        det.detect(&lane.view(), None);
        let lane_c = candidate_at(&det, angle as f64, offset as f64).expect("the lane stripe is a candidate");
        det.detect(&plain.view(), None);
        let plain_c = candidate_at(&det, angle as f64, offset as f64).expect("the plain band is a candidate");
        assert!(lane_c.floor_checked && plain_c.floor_checked);
        (lane_c, plain_c)
    };
    let (own, _) = measure(false);
    assert!(own.period <= 0.2, "the band's own projection hides the grout: {own:?}");
    let (lane_c, plain_c) = measure(true);
    assert!(lane_c.period >= 0.5, "grout in the other projection: {lane_c:?}");
    assert!(plain_c.period <= 0.2, "a plain band: {plain_c:?}");
    assert!(
        lane_c.confidence <= 0.25 * plain_c.confidence,
        "{lane_c:?}\n{plain_c:?}"
    );
}

#[test]
fn a_thin_highlight_along_a_slanted_pipe_is_not_taken_for_grout() {
    // A bright cylinder 60 px wide at 5° from the vertical with a sharp
    // specular line 2 px wide along it, where one of the lane rule's five
    // sampling points across the band falls (35 % of the width): sampled
    // at the nearest half-resolution block, the line would step from one
    // block column to the next every 1/tan 5° ≈ 11 stations, a comb at a
    // tile's pitch.
    let (angle, offset, width) = (5.0f32, -40.0f32, 60.0);
    let mut c = Canvas::floor(90.0);
    let shade = cylinder(150.0, 40.0);
    c.band(
        angle,
        offset,
        width,
        -1e4,
        1e4,
        move |u| {
            if (u - 0.35).abs() * width < 1.0 {
                255.0
            } else {
                shade(u)
            }
        },
        |_, _| false,
    );
    let mut det = RobustDetector::new(RobustParams::default());
    let d = det.detect(&c.frame().view(), None);
    let pipe = candidate_at(&det, angle as f64, offset as f64).expect("the pipe is a candidate");
    assert!(pipe.floor_checked);
    assert!(pipe.period <= 0.2, "highlight taken for grout: {pipe:?}");
    assert!(d.found, "{d:?}");
}

#[test]
fn a_rope_narrower_than_the_smallest_pipe_is_not_reported() {
    // min_width is 3 % of the width (19 px at 640): a 12 px rope and a
    // 40 px pipe, both shaded, on the same floor.
    for (width, want) in [(12.0f32, false), (40.0, true)] {
        let mut c = Canvas::floor(100.0);
        c.band(-10.0, 50.0, width, -1e4, 1e4, cylinder(170.0, 50.0), |_, _| false);
        let mut det = RobustDetector::new(RobustParams::default());
        let d = det.detect(&c.frame().view(), None);
        assert_eq!(d.found, want, "width {width}: {d:?}");
    }
}

#[test]
fn a_pipe_beside_its_cast_shadow_is_reported_without_the_shadow() {
    // A dark pipe (50 px) on a bright floor with its shadow, a 25 px strip
    // of darkened floor, along its right side: the band of both (75 px) is
    // a candidate too, and the strip's level lies between the pipe's and
    // the floor's.
    // The floor is mottled (as sand is): on a flat floor the projection's
    // gain would make the pipe and the shadow both black.
    let (angle, width, shadow) = (10.0f32, 50.0f32, 25.0f32);
    let mut c = Canvas::floor(170.0);
    c.mottle(50.0);
    c.band(
        angle,
        (width + shadow) / 2.0,
        shadow,
        -1e4,
        1e4,
        |_| 130.0,
        |_, _| false,
    );
    c.band(angle, 0.0, width, -1e4, 1e4, cylinder(60.0, 20.0), |_, _| false);
    let mut det = RobustDetector::new(RobustParams::default());
    let d = det.detect(&c.frame().view(), None);
    // The band of both: centred 12.5 px right of the pipe's axis.
    let both_offset = (shadow / 2.0 / angle.to_radians().cos()) as f64;
    let both = (0..det.passes())
        .flat_map(|k| det.candidates(k).iter().copied())
        .find(|b| {
            b.measure(W, H)
                .is_some_and(|m| (m.width_px - 75.0).abs() <= 8.0 && (m.offset_px - both_offset).abs() <= 8.0)
        });
    let both = both.unwrap_or_else(|| panic!("the pipe-and-shadow band is a candidate: {:#?}", det.candidates(0)));
    assert!(both.stair > 0.15 && both.stair < 0.65, "strip level {}", both.stair);
    assert!(d.found, "{d:?}");
    assert!(
        (d.width_px - width).abs() <= 8.0,
        "reported width {} (pipe {width})",
        d.width_px
    );
    assert!(d.offset_px.abs() <= 8.0, "reported offset {}", d.offset_px);
}

#[test]
fn edges_may_spread_further_when_the_pipe_narrows_towards_the_top_as_perspective_makes_it() {
    // A shaded pipe 66 px wide at the bottom row and 30 px at the top (a
    // width ratio of about 2.5 inside the frame: more than
    // `max_width_ratio`, less than `max_perspective_ratio`), and the same
    // pipe upside down.
    for (bottom, top, want) in [(66.0f32, 30.0f32, true), (30.0, 66.0, false)] {
        let mut c = Canvas::floor(90.0);
        let angle = 8.0f32;
        for y in 0..H {
            for x in 0..W {
                let (across, along) = axis_coords(x, y, angle, 20.0);
                // `along` grows down the image: the width at along = ±H/2.
                let wd = top + (bottom - top) * (along / H as f32 + 0.5);
                let u = across / wd + 0.5;
                if (0.0..=1.0).contains(&u) {
                    c.v[y * W + x] = cylinder(150.0, 50.0)(u);
                }
            }
        }
        let mut det = RobustDetector::new(RobustParams::default());
        let d = det.detect(&c.frame().view(), None);
        assert_eq!(d.found, want, "bottom {bottom} px, top {top} px: {d:?}");
        if want {
            assert!(
                (d.angle_deg - angle).abs() <= 2.0 && (d.offset_px - 20.0).abs() <= 6.0,
                "{d:?}"
            );
        }
    }
}

#[test]
fn a_bending_pipe_is_measured_by_its_tangent_at_the_middle_row_not_by_its_chord() {
    // A shaded pipe whose centreline bends away from its tangent at the
    // middle row (lateral offset k·s²/2 at a distance s along it), seen only
    // above the row 60 px below the middle row (buried below): a straight
    // line through the edges seen is their chord, which leans about
    // k · 150 px ≈ 7° away from the tangent where the pipe crosses the
    // middle row. The reported angle and offset are the tangent's.
    let (angle, offset, width, k) = (20.0f32, -30.0f32, 50.0f32, 0.0008f32);
    let mut c = Canvas::floor(90.0);
    for y in 0..H {
        for x in 0..W {
            let (across, along) = axis_coords(x, y, angle, offset);
            let u = (across - 0.5 * k * along * along) / width + 0.5;
            if (0.0..=1.0).contains(&u) && along <= 60.0 {
                c.v[y * W + x] = cylinder(160.0, 50.0)(u);
            }
        }
    }
    let mut det = RobustDetector::new(RobustParams::default());
    let d = det.detect(&c.frame().view(), None);
    assert!(d.found, "{d:?}");
    assert!(
        (d.angle_deg - angle).abs() <= 2.0 && (d.offset_px - offset).abs() <= 6.0,
        "angle {} (tangent {angle}), offset {} (tangent {offset})",
        d.angle_deg,
        d.offset_px
    );
}

#[test]
fn a_strongly_bending_pipe_verifies_as_one_bent_band_along_its_whole_length() {
    // The generator's strongest bend (k = 0.0008/px) over the whole frame:
    // the centreline leaves its middle-row tangent by k·s²/2 ≈ 23 px at the
    // top and bottom rows, so any straight pair meets the edges over part
    // of their length only. Tried as a bent band (`bent_candidates`), the
    // pair is verified along the curve and its edge points counted along it.
    let (angle, offset, width, k) = (-15.0f32, 20.0f32, 44.0f32, 0.0008f32);
    let mut c = Canvas::floor(100.0);
    c.mottle(8.0);
    for y in 0..H {
        for x in 0..W {
            let (across, along) = axis_coords(x, y, angle, offset);
            let u = (across - 0.5 * k * along * along) / width + 0.5;
            if (0.0..=1.0).contains(&u) {
                c.v[y * W + x] = cylinder(165.0, 45.0)(u);
            }
        }
    }
    let frame = c.frame();
    let best = |bent_candidates: usize| {
        let mut det = RobustDetector::new(RobustParams {
            bent_candidates,
            ..RobustParams::default()
        });
        let d = det.detect(&frame.view(), None);
        (
            d,
            candidate_at(&det, angle as f64, offset as f64).expect("a candidate on the pipe"),
        )
    };
    let (straight_det, straight) = best(0);
    let (bent_det, bent) = best(3);
    eprintln!("straight {straight:?}\nbent {bent:?}");
    assert_eq!(straight.bend, 0.0);
    // The bend found is the pipe's (half resolution: k/2 per px, halved
    // again as the coefficient of s²), within 15 %.
    let want = 0.5 * (2.0 * k);
    assert!(
        (bent.bend.abs() - want).abs() <= 0.15 * want,
        "bend {} vs {want}",
        bent.bend
    );
    assert!(bent.good_fraction >= 0.95, "{bent:?}");
    assert!(
        bent.coverage >= 1.3 * straight.coverage,
        "coverage {} vs {}",
        bent.coverage,
        straight.coverage
    );
    assert!(
        bent.score > straight.score,
        "score {} vs {}",
        bent.score,
        straight.score
    );
    // Both report the tangent at the middle row (the measurement refits).
    for d in [straight_det, bent_det] {
        assert!(
            d.found && (d.angle_deg - angle).abs() <= 2.0 && (d.offset_px - offset).abs() <= 6.0,
            "{d:?}"
        );
    }
}

#[test]
fn a_highlight_along_a_pipe_gives_way_to_the_pipe_around_it() {
    // A yellow pipe, 120 px wide, on a grey-green floor of about its
    // brightness (its edges are a change of hue), with a bright specular
    // stripe 26 px wide along its middle (a change of brightness). Each
    // colour pass finds one of the two nested bands; the pipe is the outer.
    let (angle, offset, width, stripe) = (20.0f32, -60.0f32, 120.0f32, 26.0f32);
    let mut planes = [Canvas::floor(100.0), Canvas::floor(125.0), Canvas::floor(110.0)];
    for (plane, (pipe, shine)) in planes
        .iter_mut()
        .zip([(150.0f32, 245.0f32), (135.0, 245.0), (45.0, 225.0)])
    {
        plane.mottle(12.0);
        plane.band(angle, offset, width, -1e4, 1e4, |_| pipe, |_, _| false);
        plane.band(angle, offset, stripe, -1e4, 1e4, |_| shine, |_, _| false);
    }
    let frame = rgb_frame([&planes[0], &planes[1], &planes[2]]);
    let detect = |prefer_outer: bool| {
        let mut det = RobustDetector::new(RobustParams {
            prefer_outer,
            ..Default::default()
        });
        let d = det.detect(&frame.view(), None);
        // The scene: one pass's best band is the stripe, the other's the pipe.
        let mut widths: Vec<f64> = (0..det.passes())
            .filter_map(|k| det.candidates(k).first().and_then(|c| c.measure(W, H)))
            .map(|m| m.width_px)
            .collect();
        widths.sort_by(f64::total_cmp);
        assert!(
            widths.len() == 2 && (widths[0] - stripe as f64).abs() <= 6.0 && (widths[1] - width as f64).abs() <= 6.0,
            "the passes' best widths {widths:?}"
        );
        d
    };
    // Without the rule the stripe outranks the pipe (the scene tests the
    // rule); with it the pipe is reported.
    let off = detect(false);
    assert!(off.found && (off.width_px - stripe).abs() <= 6.0, "{off:?}");
    let on = detect(true);
    assert!(on.found, "{on:?}");
    assert!(
        (on.width_px - width).abs() <= 6.0,
        "reported width {} (pipe {width})",
        on.width_px
    );
    assert!(
        (on.offset_px - offset).abs() <= 4.0 && (on.angle_deg - angle).abs() <= 1.0,
        "{on:?}"
    );
}

#[test]
fn a_band_spanning_several_ripple_crests_is_not_one_pipe() {
    // Two bands 160 px wide, 30 grey levels above the floor: one with
    // ripple crests along it inside (a sinusoid across, 16 px period,
    // ±25 levels, as a patch of sand ripples lit brighter than the rest),
    // one shaded as a cylinder. The rippled one holds a line along it for
    // every crest's flank; the pipe's interior holds none. (The floor is
    // mottled: a flat one would make the projection's gain clip the band
    // flat.)
    let (angle, offset, width) = (15.0f32, 40.0f32, 160.0f32);
    let band = |ripples: bool| {
        let mut c = Canvas::floor(100.0);
        c.mottle(40.0);
        let f = move |u: f32| {
            if ripples {
                130.0 + 25.0 * (std::f32::consts::TAU * u * width / 16.0).sin()
            } else {
                cylinder(130.0, 30.0)(u)
            }
        };
        c.band(angle, offset, width, -1e4, 1e4, f, |_, _| false);
        c.frame()
    };
    let measure = |frame: &FrameBuf, penalty: f32| {
        let mut det = RobustDetector::new(RobustParams {
            inner_lines_penalty: penalty,
            ..Default::default()
        });
        det.detect(&frame.view(), None);
        let c = candidate_at(&det, angle as f64, offset as f64).expect("the band is a candidate");
        assert!(c.floor_checked, "{c:?}");
        c
    };
    let (rippled, pipe) = (band(true), band(false));
    let pipe_c = measure(&pipe, 0.5);
    assert!(pipe_c.inner_lines <= 2, "{pipe_c:?}");
    let with = measure(&rippled, 0.5);
    let without = measure(&rippled, 1.0);
    assert!(with.inner_lines >= 14, "{with:?}");
    assert!(
        (with.confidence - 0.5 * without.confidence).abs() <= 0.01,
        "{with:?}\n{without:?}"
    );
}

#[test]
fn a_faint_pipe_in_strong_noise_is_found_once_its_noisy_projection_is_smoothed_harder() {
    // Bands with soft edges (ramps across, as forward scatter blurs a
    // pipe's edges under water) under Gaussian noise of σ 20 grey levels:
    // the projection's noise is far over `noisy_plane`. A pipe 40 px wide
    // plus 12 px ramps, 12 levels above the floor: at σ 1.5 the noise
    // scatters the soft edges' gradient directions and no line gathers
    // their votes; at σ 4 they do. A rope 12 px wide plus 6 px ramps, 20
    // levels above, blurs at σ 4 to the width of a thin pipe (measured
    // about 21 px) and is reported there without `min_width_sigmas`; with
    // it (3 × 8 = 24 px) it is not. (A sharp-edged rope of that width and
    // 24 levels measures 29 px at σ 4 and is reported: the condition does
    // not catch every rope.)
    let (angle, offset) = (-12.0f32, 60.0f32);
    let scene = |width: f32, ramp: f32, step: f32| {
        let mut c = Canvas::floor(100.0);
        let total = width + 2.0 * ramp;
        let soft = move |u: f32| {
            let x = u * total;
            100.0 + step * (x / ramp).min((total - x) / ramp).clamp(0.0, 1.0)
        };
        c.band(angle, offset, total, -1e4, 1e4, soft, |_, _| false);
        c.noise(20.0, 0x2545_F491_4F6C_DD1D);
        c.frame()
    };
    let detect = |frame: &FrameBuf, params: RobustParams| RobustDetector::new(params).detect(&frame.view(), None);
    let near = |d: &pipetrack_common::Detection| {
        d.found && (d.angle_deg - angle).abs() <= 3.0 && (d.offset_px - offset).abs() <= 12.0
    };
    let pipe = scene(40.0, 12.0, 12.0);
    let d = detect(&pipe, RobustParams::default());
    assert!(near(&d), "pipe smoothed with sigma 4: {d:?}");
    let off = RobustParams {
        noisy_plane: f32::INFINITY,
        ..Default::default()
    };
    let d = detect(&pipe, off);
    assert!(!near(&d), "pipe smoothed with sigma 1.5: {d:?}");
    let rope = scene(12.0, 6.0, 20.0);
    let d = detect(&rope, RobustParams::default());
    assert!(!d.found, "rope, with min_width_sigmas: {d:?}");
    let unguarded = RobustParams {
        min_width_sigmas: 0.0,
        ..Default::default()
    };
    let d = detect(&rope, unguarded);
    assert!(near(&d) && d.width_px < 24.0, "rope, without min_width_sigmas: {d:?}");
}

#[test]
fn a_band_of_the_pipes_own_colour_beside_its_dark_half_makes_the_half_a_part_of_the_pipe() {
    // A greenish pipe on mottled sand, darker than the sand: a dark half
    // 50 px wide (shaded as a cylinder) and, along its right side, a strip
    // 25 px wide at a level between the half's and the sand's. Painted
    // twice, the strip's colour the only difference:
    // - the sand's, darkened (a cast shadow): the pipe is the dark half;
    // - the pipe's own (the pipe's lit side): the pipe is both, 75 px.
    // In the brightness pass both look alike: the strip's level between the
    // half's and the sand's makes the 75 px band a pipe with its shadow
    // (`stair`); only the strip's colour tells them apart (`part_hue`).
    // Each channel has its own noise (σ 12 levels), as a sensor's colour
    // noise in dim water: it leaves the hue pass too noisy to find the
    // whole pipe on its own (without colour noise it does, and the scene
    // would not test the rule).
    let (angle, half, strip) = (10.0f32, 50.0f32, 25.0f32);
    let (sand, pipe) = ([1.0f32, 0.9, 0.7], [0.75f32, 1.0, 0.85]);
    let scene = |strip_colour: [f32; 3]| {
        let planes: Vec<Canvas> = (0..3)
            .map(|k| {
                let mut c = Canvas::floor(170.0 * sand[k]);
                c.mottle(50.0 * sand[k]);
                let level = 130.0 * strip_colour[k];
                c.band(angle, (half + strip) / 2.0, strip, -1e4, 1e4, |_| level, |_, _| false);
                let shade = cylinder(60.0, 20.0);
                c.band(angle, 0.0, half, -1e4, 1e4, |u| pipe[k] * shade(u), |_, _| false);
                c.noise(12.0, 0x5851_F42D_4C95_7F2D + k as u64);
                c
            })
            .collect();
        rgb_frame([&planes[0], &planes[1], &planes[2]])
    };
    let detect = |frame: &FrameBuf, params: RobustParams| {
        let mut det = RobustDetector::new(params);
        let d = det.detect(&frame.view(), None);
        (d, det)
    };
    let off = RobustParams {
        part_hue: (f32::INFINITY, f32::INFINITY),
        ..Default::default()
    };
    // The band of both: centred 12.5 px right of the dark half's axis.
    let both_offset = strip / 2.0 / angle.to_radians().cos();
    let reports = |d: &pipetrack_common::Detection, width: f32, offset: f32| {
        d.found
            && (d.width_px - width).abs() <= 6.0
            && (d.offset_px - offset).abs() <= 4.0
            && (d.angle_deg - angle).abs() <= 1.0
    };

    // The best candidate of either pass within 6 px of a width and an offset.
    let band_at = |det: &RobustDetector, width: f32, offset: f32| {
        (0..det.passes())
            .flat_map(|k| det.candidates(k).iter().copied())
            .filter(|c| {
                c.measure(W, H).is_some_and(|m| {
                    (m.width_px - width as f64).abs() <= 6.0 && (m.offset_px - offset as f64).abs() <= 6.0
                })
            })
            .max_by(|a, b| a.score.total_cmp(&b.score))
    };

    let shadow = scene(sand);
    let (d, det) = detect(&shadow, RobustParams::default());
    assert!(reports(&d, half, 0.0), "pipe with its shadow: {d:?}");
    let both = band_at(&det, half + strip, both_offset).expect("the band of both is a candidate");
    assert!(both.stair > 0.15 && both.stair < 0.65, "{both:?}");
    let (d_off, _) = detect(&shadow, off.clone());
    assert!(reports(&d_off, half, 0.0), "pipe with its shadow, rule off: {d_off:?}");

    let lit = scene(pipe);
    let (d, det) = detect(&lit, RobustParams::default());
    assert!(reports(&d, half + strip, both_offset), "pipe with its lit side: {d:?}");
    let dark = band_at(&det, half, 0.0).expect("the dark half is a candidate");
    assert!(dark.part >= 0.7 && dark.part <= 1.5, "{dark:?}");
    // Without the rule the dark half is reported (the scene tests the rule).
    let (d_off, _) = detect(&lit, off);
    assert!(
        reports(&d_off, half, 0.0),
        "pipe with its lit side, rule off: {d_off:?}"
    );
}

#[test]
fn two_parallel_bands_of_one_width_are_lane_twins_and_give_way_to_a_lone_pipe() {
    // Two flat dark lane stripes (80 on a floor of 160), 60 px wide and
    // 460 px apart, and between them a fainter shaded pipe (120–140) at
    // another angle.
    let (lane_angle, lane_width, lanes) = (4.0f32, 60.0f32, [-230.0f32, 230.0]);
    let (pipe_angle, pipe_width) = (-20.0f32, 50.0f32);
    let mut c = Canvas::floor(160.0);
    c.mottle(10.0);
    for offset in lanes {
        c.band(lane_angle, offset, lane_width, -1e4, 1e4, |_| 80.0, |_, _| false);
    }
    c.band(pipe_angle, 0.0, pipe_width, -1e4, 1e4, cylinder(120.0, 20.0), |_, _| {
        false
    });
    let frame = c.frame();
    // The detection, the best verified candidate's angle, the best
    // candidate at the pipe, and whether each lane has a lane twin among
    // its candidates. (The frame is grey: one pass.)
    let run = |params: RobustParams| {
        let mut det = RobustDetector::new(params);
        let d = det.detect(&frame.view(), None);
        let first = det.candidates(0)[0]
            .measure(W, H)
            .expect("the best candidate crosses the middle row");
        let twin_at = |offset: f32| candidates_near(&det, lane_angle as f64, offset as f64).any(|c| c.lane_twin);
        let pipe = candidate_at(&det, pipe_angle as f64, 0.0);
        (d, first.angle_deg as f32, pipe, lanes.map(twin_at))
    };
    let (d, first, pipe, lane_twins) = run(RobustParams::default());
    let pipe = pipe.expect("the pipe is a candidate");
    assert!(!pipe.lane_twin, "{pipe:?}");
    assert_eq!(lane_twins, [true, true], "a lane twin at each lane");
    assert!((first - pipe_angle).abs() <= 3.0, "best candidate at {first} deg");
    assert!(d.found, "{d:?}");
    assert!(
        (d.angle_deg - pipe_angle).abs() <= 3.0 && d.offset_px.abs() <= 8.0,
        "reported {d:?}"
    );
    // Without the rule a lane stripe comes first.
    let off = RobustParams {
        lane_twin_penalty: 1.0,
        ..RobustParams::default()
    };
    let (_, first, _, _) = run(off);
    assert!(
        (first - lane_angle).abs() <= 3.0,
        "without the rule, best candidate at {first} deg"
    );
}

#[test]
fn a_bending_dark_pipe_loses_the_soft_shadow_beside_it_at_its_own_sharp_rim() {
    // A dark pipe (50 px) that bends gently, on a mottled floor (level
    // 150 ± 30), with its cast shadow along its left side: a 20 px strip at
    // level 105 whose outer edge is a soft penumbra (a 10 px ramp into the
    // floor), while the pipe's rim (level 45–60) is sharp. Without the trim
    // the band of pipe and shadow is reported (the `stair` rule does not
    // take it apart here); with it, the band is trimmed to the rim at the
    // middle row.
    let (angle, offset, width, shadow, k) = (-15.0f32, 20.0f32, 50.0f32, 20.0f32, 0.0008f32);
    let mut c = Canvas::floor(150.0);
    c.mottle(30.0);
    for y in 0..H {
        for x in 0..W {
            let (across, along) = axis_coords(x, y, angle, offset);
            // Across from the bent axis (offset k·along²/2): the pipe from
            // −width/2 to width/2, the shadow's flat part `shadow` px beyond
            // its left rim, then the penumbra.
            let a = across - 0.5 * k * along * along;
            let v = &mut c.v[y * W + x];
            if a.abs() <= width / 2.0 {
                *v = cylinder(45.0, 15.0)(a / width + 0.5);
            } else if a < -width / 2.0 {
                let beyond = -width / 2.0 - a;
                let dark = if beyond <= shadow {
                    1.0
                } else {
                    (1.0 - (beyond - shadow) / 10.0).max(0.0)
                };
                *v = *v * (1.0 - dark) + 105.0 * dark;
            }
        }
    }
    let frame = c.frame();
    let run = |trim_shadows: bool| {
        let mut det = RobustDetector::new(RobustParams {
            trim_shadows,
            ..RobustParams::default()
        });
        det.detect(&frame.view(), None)
    };
    let (trimmed, untrimmed) = (run(true), run(false));
    assert!(trimmed.found && untrimmed.found, "{trimmed:?} {untrimmed:?}");
    // Without the rule the shadow is measured as part of the pipe.
    assert!(
        untrimmed.width_px >= width + 0.5 * shadow,
        "untrimmed width {} (pipe {width}, shadow {shadow})",
        untrimmed.width_px
    );
    let horizontal = |w: f32| w / angle.to_radians().cos();
    assert!(
        (trimmed.width_px - width).abs() <= 8.0,
        "trimmed width {} (pipe {width}, {:.0} across the row)",
        trimmed.width_px,
        horizontal(width)
    );
    assert!(
        (trimmed.offset_px - offset).abs() <= 6.0 && (trimmed.angle_deg - angle).abs() <= 3.0,
        "trimmed angle {} offset {} (pipe {angle}, {offset})",
        trimmed.angle_deg,
        trimmed.offset_px
    );
}
