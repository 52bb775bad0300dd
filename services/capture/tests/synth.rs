//! Tests of the synthetic camera: determinism, truth against the rendered
//! mask, the standard set's mix, clean-vs-degraded, other frame sizes.

use pipetrack_capture::synth::{
    render, standard_set, Burial, Difficulty, FloorKind, Occluder, OccluderKind, PipeSpec, SceneSpec, Snow, SynthFrame,
};
use pipetrack_common::geometry::{angle_diff_deg, image_centre};

/// First and last mask column of row `y`, if the row has mask pixels.
fn run(out: &SynthFrame, w: usize, y: usize) -> Option<(usize, usize)> {
    let row = &out.mask[y * w..(y + 1) * w];
    let a = row.iter().position(|&m| m == 1)?;
    let b = w - 1 - row.iter().rev().position(|&m| m == 1)?;
    Some((a, b))
}

/// Middle-row measurements from the mask: (offset of the run midpoint,
/// run length) averaged over the two rows around y = (H−1)/2 (one row for
/// odd H).
fn mask_middle(out: &SynthFrame, w: usize, h: usize) -> (f64, f64) {
    let rows: Vec<usize> = if h.is_multiple_of(2) {
        vec![h / 2 - 1, h / 2]
    } else {
        vec![h / 2]
    };
    let (cx, _) = image_centre(w, h);
    let (mut mid, mut len) = (0.0, 0.0);
    for &y in &rows {
        let (a, b) = run(out, w, y).expect("mask on the middle row");
        mid += (a + b) as f64 / 2.0 - cx;
        len += (b - a + 1) as f64;
    }
    (mid / rows.len() as f64, len / rows.len() as f64)
}

/// Angle of the line fitted (least squares, x as a function of y) through
/// the run midpoints of rows `y0..=y1`.
fn mask_angle(out: &SynthFrame, w: usize, y0: usize, y1: usize) -> f64 {
    let pts: Vec<(f64, f64)> = (y0..=y1)
        .filter_map(|y| run(out, w, y).map(|(a, b)| (y as f64, (a + b) as f64 / 2.0)))
        .collect();
    assert!(pts.len() > (y1 - y0) / 2, "too few mask rows");
    let n = pts.len() as f64;
    let my = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let mx = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - my) * (p.1 - mx)).sum();
    let syy: f64 = pts.iter().map(|p| (p.0 - my) * (p.0 - my)).sum();
    let slope = sxy / syy; // dx/dy
                           // Going up the image (dy = −1) moves x by −slope.
    (-slope).atan().to_degrees()
}

fn psnr(a: &[u8], b: &[u8]) -> f64 {
    let mse = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum::<f64>()
        / a.len() as f64;
    10.0 * (255.0f64 * 255.0 / mse).log10()
}

#[test]
fn same_seed_same_bytes_different_seed_different() {
    for level in Difficulty::ALL {
        let spec = SceneSpec::random(42, level);
        let mut a = SynthFrame::new(640, 480);
        let mut b = SynthFrame::new(640, 480);
        render(&spec, &mut a);
        // Render something else into b first: buffer reuse must not leak.
        render(&SceneSpec::random(7, Difficulty::Extreme), &mut b);
        render(&spec, &mut b);
        assert_eq!(a.frame, b.frame, "{level:?}");
        assert_eq!(a.clean, b.clean);
        assert_eq!(a.mask, b.mask);
        assert_eq!(format!("{:?}", a.truth), format!("{:?}", b.truth));
        assert_eq!(SceneSpec::random(42, level), spec);

        let other = SceneSpec::random(43, level);
        assert_ne!(other, spec);
        render(&other, &mut b);
        assert_ne!(a.frame.data, b.frame.data);
    }
}

#[test]
fn straight_pipe_truth_matches_spec_and_mask() {
    let (w, h) = (640usize, 480usize);
    let cases = [
        (0.0, 0.0, 60.0),
        (25.0, -80.0, 40.0),
        (-40.0, 120.3, 90.0),
        (55.0, 30.7, 30.0),
        (-12.5, -190.0, 130.0),
    ];
    let mut out = SynthFrame::new(640, 480);
    for (angle, offset, width) in cases {
        let spec = SceneSpec::plain(640, 480, Some(PipeSpec::straight(angle, offset, width, 640, 480)));
        render(&spec, &mut out);
        let t = &out.truth;
        assert!(t.pipe_present);
        // Untapered and straight: the truth is the spec.
        assert!(angle_diff_deg(t.angle_deg, angle).abs() < 1e-6, "{t:?}");
        assert!((t.offset_px - offset).abs() < 1e-6, "{t:?}");
        assert!((t.width_px - width).abs() < 1e-6, "{t:?}");
        assert_eq!(t.visible_fraction, 1.0);
        assert!(t.edges.is_some());
        // The rendered mask agrees.
        let (mid, len) = mask_middle(&out, w, h);
        let cos = angle.to_radians().cos();
        assert!((mid - offset).abs() <= 1.0, "angle {angle}: mask mid {mid} vs {offset}");
        assert!(
            (len * cos - width).abs() <= 1.0,
            "angle {angle}: mask width {} vs {width}",
            len * cos
        );
        let fit = mask_angle(&out, w, 140, 340);
        assert!(angle_diff_deg(fit, angle).abs() < 0.5, "mask angle {fit} vs {angle}");
    }
}

#[test]
fn tapered_pipe_truth_is_the_middle_row_chord() {
    let (w, h) = (640usize, 480usize);
    let mut out = SynthFrame::new(640, 480);
    for (angle, offset, width) in [(0.0, 10.0, 80.0), (35.0, -60.0, 100.0), (-55.0, 90.0, 60.0)] {
        let mut p = PipeSpec::straight(angle, offset, width, 640, 480);
        p.taper = 0.0012;
        render(&SceneSpec::plain(640, 480, Some(p)), &mut out);
        let t = out.truth.clone();
        let (mid, len) = mask_middle(&out, w, h);
        assert!(
            (mid - t.offset_px).abs() <= 1.0,
            "{angle}: mask mid {mid} vs truth {}",
            t.offset_px
        );
        let cos = t.angle_deg.to_radians().cos();
        assert!(
            (len * cos - t.width_px).abs() <= 1.0,
            "{angle}: {} vs {}",
            len * cos,
            t.width_px
        );
        // The edges converge upward, so the truth angle is the axis angle.
        assert!(angle_diff_deg(t.angle_deg, angle).abs() < 0.5, "{t:?}");
        let fit = mask_angle(&out, w, 180, 300);
        assert!(
            angle_diff_deg(fit, t.angle_deg).abs() < 0.5,
            "mask angle {fit} vs {}",
            t.angle_deg
        );
        // Narrower toward the top.
        let top = run(&out, w, 100).map(|(a, b)| b - a).unwrap();
        let bottom = run(&out, w, 380).map(|(a, b)| b - a).unwrap();
        assert!(top < bottom);
    }
}

#[test]
fn curved_pipe_truth_is_the_tangent_at_the_middle_row() {
    let (w, h) = (640usize, 480usize);
    let mut out = SynthFrame::new(640, 480);
    for (angle, k) in [(20.0, 0.0008), (-30.0, -0.0008), (0.0, 0.0006)] {
        let mut p = PipeSpec::straight(angle, -40.0, 50.0, 640, 480);
        p.curvature = k;
        render(&SceneSpec::plain(640, 480, Some(p)), &mut out);
        let t = out.truth.clone();
        // The centreline's tangent at the anchor (on the middle row) is `angle`.
        assert!(angle_diff_deg(t.angle_deg, angle).abs() < 0.3, "{t:?}");
        assert!((t.offset_px + 40.0).abs() < 0.5, "{t:?}");
        assert!((t.width_px - 50.0).abs() < 0.5, "{t:?}");
        let (mid, len) = mask_middle(&out, w, h);
        assert!((mid - t.offset_px).abs() <= 1.0);
        assert!((len * t.angle_deg.to_radians().cos() - t.width_px).abs() <= 1.0);
        // Locally the mask follows the tangent …
        let near = mask_angle(&out, w, 215, 264);
        assert!(
            angle_diff_deg(near, t.angle_deg).abs() < 1.0,
            "near {near} vs {}",
            t.angle_deg
        );
        // … while far from the middle row it has turned (k > 0 bends toward
        // the right of up, so the top end leans further right): the curve is real.
        let top = mask_angle(&out, w, 0, 60);
        let turn = angle_diff_deg(top, t.angle_deg);
        assert!(
            turn.abs() > 5.0 && turn.signum() == k.signum(),
            "top {top} vs {}",
            t.angle_deg
        );
    }
}

#[test]
fn no_pipe_frames_have_empty_mask_and_no_truth() {
    let mut out = SynthFrame::new(640, 480);
    for (i, spec) in standard_set(40, 5).into_iter().filter(|s| s.pipe.is_none()).enumerate() {
        render(&spec, &mut out);
        assert!(out.mask.iter().all(|&m| m == 0), "frame {i}");
        assert!(!out.truth.pipe_present);
        assert!(out.truth.angle_deg.is_nan() && out.truth.offset_px.is_nan() && out.truth.width_px.is_nan());
        assert!(out.truth.edges.is_none());
        assert_eq!(out.truth.visible_fraction, 0.0);
    }
    // A pipe far outside the image is not present either.
    let spec = SceneSpec::plain(640, 480, Some(PipeSpec::straight(0.0, 2000.0, 50.0, 640, 480)));
    render(&spec, &mut out);
    assert!(!out.truth.pipe_present && out.mask.iter().all(|&m| m == 0));
}

#[test]
fn standard_set_has_the_documented_mix() {
    let n = 200;
    let set = standard_set(n, 11);
    assert_eq!(set.len(), n);
    let no_pipe = set.iter().filter(|s| s.pipe.is_none()).count();
    assert_eq!(no_pipe, 30); // exactly 15 %
    for level in Difficulty::ALL {
        assert_eq!(set.iter().filter(|s| s.level == level).count(), 50);
        for kind in FloorKind::ALL {
            let with = |pipe: bool| {
                set.iter()
                    .filter(|s| s.level == level && s.floor.kind() == kind && s.pipe.is_some() == pipe)
                    .count()
            };
            assert!(with(true) > 0, "{level:?} {kind:?} with pipe");
        }
        assert!(
            set.iter().any(|s| s.level == level && s.pipe.is_none()),
            "{level:?} without pipe"
        );
    }
    for kind in FloorKind::ALL {
        assert_eq!(set.iter().filter(|s| s.floor.kind() == kind).count(), 40);
        assert!(
            set.iter().any(|s| s.floor.kind() == kind && s.pipe.is_none()),
            "{kind:?} without pipe"
        );
    }
    // Every block of 20 holds each (level, floor) pair once.
    for block in set.chunks(20) {
        let mut pairs: Vec<(usize, usize)> = block
            .iter()
            .map(|s| {
                (
                    s.level as usize,
                    FloorKind::ALL.iter().position(|&k| k == s.floor.kind()).unwrap(),
                )
            })
            .collect();
        pairs.sort();
        pairs.dedup();
        assert_eq!(pairs.len(), 20);
    }
    // Pool frames have lane stripes or ropes somewhere in the set.
    assert!(set
        .iter()
        .any(|s| s.floor.tiles.as_ref().is_some_and(|t| t.lanes.is_some())));
    // Same call, same set; other seed, other set.
    assert_eq!(standard_set(n, 11), set);
    assert_ne!(standard_set(n, 12), set);
}

#[test]
fn standard_set_pipes_are_followable() {
    let mut out = SynthFrame::new(640, 480);
    for spec in standard_set(60, 3) {
        render(&spec, &mut out);
        let t = &out.truth;
        assert_eq!(t.pipe_present, spec.pipe.is_some());
        if let Some(p) = &spec.pipe {
            assert!(t.edges.is_some(), "{t:?}");
            assert!(t.angle_deg.abs() <= 61.0, "{t:?}");
            assert!(t.offset_px.abs() <= 205.0, "{t:?}");
            assert!((20.0..=145.0).contains(&t.width_px), "{t:?}");
            assert!((0.0..=1.0).contains(&t.visible_fraction));
            assert!(
                angle_diff_deg(t.angle_deg, p.angle_deg).abs() < 1.0,
                "{t:?} vs {}",
                p.angle_deg
            );
            // The mask is non-empty unless the pipe is almost entirely hidden.
            if t.visible_fraction > 0.2 {
                assert!(out.mask.contains(&1));
            }
        }
    }
}

#[test]
fn degraded_differs_from_clean_only_by_sensor_effects() {
    let mut out = SynthFrame::new(640, 480);
    // With noise, snow and JPEG off, the two images are identical.
    let mut spec = SceneSpec::random(9, Difficulty::Medium);
    spec.sensor.read_noise = 0.0;
    spec.sensor.shot_noise = 0.0;
    spec.sensor.snow = None;
    spec.sensor.jpeg_quality = None;
    render(&spec, &mut out);
    assert_eq!(out.frame, out.clean);

    // Snow alone only brightens, and only a few pixels.
    spec.sensor.snow = Some(Snow {
        count: 200,
        size_px: [1.0, 4.0],
        brightness: 0.4,
        blurred_fraction: 0.3,
    });
    render(&spec, &mut out);
    let changed = out
        .frame
        .data
        .iter()
        .zip(&out.clean.data)
        .filter(|(a, b)| a != b)
        .count();
    assert!(out.frame.data.iter().zip(&out.clean.data).all(|(a, b)| a >= b));
    assert!(changed > 0 && changed < out.frame.data.len() / 20, "{changed}");

    // Easy frames (noise, maybe JPEG): close to clean but not equal.
    for seed in 0..6 {
        render(&SceneSpec::random(seed, Difficulty::Easy), &mut out);
        let p = psnr(&out.frame.data, &out.clean.data);
        assert!(p.is_finite() && p > 35.0, "seed {seed}: PSNR {p}");
    }
    // Extreme frames are far noisier than Easy ones.
    render(&SceneSpec::random(0, Difficulty::Extreme), &mut out);
    let p = psnr(&out.frame.data, &out.clean.data);
    assert!(p.is_finite() && p < 35.0, "extreme PSNR {p}");
}

#[test]
fn other_frame_sizes_work() {
    for (w, h) in [(320u32, 240u32), (801, 601), (97, 64)] {
        let mut out = SynthFrame::new(640, 480); // resized by render
        let spec = SceneSpec::plain(w, h, Some(PipeSpec::straight(20.0, 5.0, 24.0, w, h)));
        render(&spec, &mut out);
        assert_eq!((out.frame.meta.width, out.frame.meta.height), (w, h));
        assert_eq!(out.frame.data.len(), (w * h * 3) as usize);
        assert_eq!(out.mask.len(), (w * h) as usize);
        let t = &out.truth;
        assert!(
            (t.offset_px - 5.0).abs() < 1e-6 && (t.width_px - 24.0).abs() < 1e-6,
            "{t:?}"
        );
        let (mid, len) = mask_middle(&out, w as usize, h as usize);
        assert!((mid - 5.0).abs() <= 1.0, "{w}x{h}: {mid}");
        assert!((len * 20f64.to_radians().cos() - 24.0).abs() <= 1.0);
        // Random scenes at this size render too, with followable pipes.
        for level in Difficulty::ALL {
            let spec = SceneSpec::random_with(3, level, w, h, None, Some(true));
            render(&spec, &mut out);
            assert!(out.truth.pipe_present && out.truth.edges.is_some());
            assert!(out.truth.offset_px.abs() <= 200.0 * w as f64 / 640.0 + 1.0);
        }
    }
}

#[test]
fn burial_and_occlusion_hide_the_pipe() {
    let (w, h) = (640usize, 480usize);
    let mut out = SynthFrame::new(640, 480);
    // A vertical pipe on column 320 (offset 0.5), buried for s in [−50, 70]
    // with 20-px ramps: the burial weight reaches 0.5 half a ramp outside
    // the stretch, so 140 of the 480 px of centreline in view are hidden.
    let mut p = PipeSpec::straight(0.0, 0.5, 40.0, 640, 480);
    p.burial = vec![Burial {
        from_px: -50.0,
        to_px: 70.0,
        ramp_px: 20.0,
    }];
    render(&SceneSpec::plain(640, 480, Some(p.clone())), &mut out);
    assert!(
        (out.truth.visible_fraction - 340.0 / 480.0).abs() < 0.01,
        "{}",
        out.truth.visible_fraction
    );
    let col: usize = (0..h).map(|y| out.mask[y * w + 320] as usize).sum();
    assert!((col as i64 - 340).abs() <= 3, "{col}");
    // Geometry truth is unchanged by burial.
    assert!((out.truth.offset_px - 0.5).abs() < 1e-6 && out.truth.pipe_present);

    // A rock on the pipe's middle.
    let mut spec = SceneSpec::plain(640, 480, Some(PipeSpec::straight(0.0, 0.5, 40.0, 640, 480)));
    spec.occluders.push(Occluder {
        kind: OccluderKind::Rock,
        centre: [320.0, 300.0],
        radius_px: [45.0, 45.0],
        angle_deg: 0.0,
        colour: [0.2, 0.2, 0.2],
        lumpiness_phase: 1.0,
    });
    render(&spec, &mut out);
    assert_eq!(out.mask[300 * w + 320], 0);
    assert_eq!(out.mask[100 * w + 320], 1);
    let v = out.truth.visible_fraction;
    assert!(v > 0.75 && v < 0.85, "{v}");
}

#[test]
fn extreme_contrast_is_a_fraction_of_easy() {
    // Michelson contrast between the visible pipe and the floor 10–30 px
    // beside it, on the clean image, averaged over frames.
    fn contrast(out: &SynthFrame) -> Option<f64> {
        let (w, h) = (out.clean.meta.width as usize, out.clean.meta.height as usize);
        let d = &out.clean.data;
        let g = |i: usize| (d[3 * i] as f64 + d[3 * i + 1] as f64 + d[3 * i + 2] as f64) / 3.0;
        let (mut sp, mut np, mut sf, mut nf) = (0.0, 0, 0.0, 0);
        for y in (0..h).step_by(4) {
            let Some((a, b)) = run(out, w, y) else { continue };
            let row = &out.mask[y * w..(y + 1) * w];
            for (x, &m) in row.iter().enumerate().take(b + 1).skip(a) {
                if m == 1 {
                    sp += g(y * w + x);
                    np += 1;
                }
            }
            let beside = (a.saturating_sub(30)..a.saturating_sub(10)).chain((b + 10).min(w)..(b + 30).min(w));
            for x in beside.filter(|&x| row[x] == 0) {
                sf += g(y * w + x);
                nf += 1;
            }
        }
        (np > 50 && nf > 50).then(|| {
            let (p, f) = (sp / np as f64, sf / nf as f64);
            (p - f).abs() / (p + f)
        })
    }
    let mut out = SynthFrame::new(640, 480);
    let mut mean = [0.0; 4];
    for (l, level) in Difficulty::ALL.into_iter().enumerate() {
        let v: Vec<f64> = (0..24)
            .filter_map(|i| {
                render(&SceneSpec::random_with(i, level, 640, 480, None, Some(true)), &mut out);
                contrast(&out)
            })
            .collect();
        mean[l] = v.iter().sum::<f64>() / v.len() as f64;
    }
    assert!(mean[0] > mean[1] && mean[1] > mean[2] && mean[2] > mean[3], "{mean:?}");
    let ratio = mean[3] / mean[0];
    assert!(
        (0.05..=0.3).contains(&ratio),
        "extreme/easy contrast {ratio} ({mean:?})"
    );
}
