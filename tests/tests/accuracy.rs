//! Detector accuracy on the committed sets.
//!
//! The project's targets (issue "The workspace and the pipe detector") are:
//! on the synthetic standard set, `robust` hits ≥ 95 % of pipe frames
//! (|angle error| ≤ 3°, |offset error| ≤ 12 px) with ≤ 5 % false detections;
//! on the real photos, every pipe found and no lane stripe reported. The
//! photos' target is met and asserted; the synthetic one is not met yet (see
//! the README's accuracy table), so these tests hold what it *does* achieve
//! there, level by level, as a floor that
//! a change may not break, and assert the comparisons that matter: `robust`
//! is far better than the source chain on the same frames.

use std::path::Path;

use pipetrack_eval::synthetic::{self, summarize, CaseResult, Summary};
use pipetrack_eval::{Outcome, Tolerance};
use pipetrack_vision::{Method, VisionParams};

fn params(method: Method) -> VisionParams {
    VisionParams {
        method,
        ..Default::default()
    }
}

fn level(results: &[CaseResult], name: &str) -> Summary {
    let prefix = format!("{name}/");
    summarize(results.iter().filter(|r| r.truth.group.starts_with(&prefix)))
}

#[test]
fn robust_holds_its_accuracy_on_the_synthetic_standard_set_and_beats_the_paper_chain() {
    let cases = || synthetic::synthetic_cases(300, 1);
    let robust = synthetic::evaluate(&params(Method::Robust), Tolerance::SYNTHETIC, cases(), |_| {});
    let paper = synthetic::evaluate(&params(Method::Paper), Tolerance::SYNTHETIC, cases(), |_| {});
    let (r, p) = (summarize(&robust), summarize(&paper));
    eprintln!("robust: {r:?}\npaper: {p:?}");
    assert_eq!((r.pipe_frames, r.no_pipe_frames), (255, 45));
    // Measured when this floor was set: 88.6 % hits (226 of 255), 4.4 %
    // false (2 of 45), after a cast shadow was trimmed off a dark band's
    // measured edge (`trim_shadows`; before it 87.5 %, after a band nested
    // in a wider one with a strip of its own colour between was made part
    // of it (`part_hue`; before it
    // 87.1 %, after a noisy projection was smoothed with σ 4
    // (`noisy_plane`, with `min_width_sigmas`; before it 86.3 %, after the
    // lane rule's period was also measured in
    // the other pass's projection (`lane_period_both`) and sampled
    // bilinearly; before them 85.9 % / 6.7 %; with 20 pairs verified per
    // pass instead of 12 85.9 %, before that 85.5 % / 6.7 %, after the
    // strongest pairs were also tried as bent
    // bands (`bent_candidates`; before it 84.3 % / 6.7 %, after the two
    // passes' winners were compared with the other pass's view of each
    // (`cross_support`) and a winner measured too narrow gave way to the
    // other pass's; before them 83.1 % / 6.7 %;
    // before the lane-stripe rule (`lane_period`) and the rule that a pipe
    // measured narrower than `min_width` is not reported 83.1 % / 11.1 %;
    // before the parabola fit of a bending
    // pipe's edges 82.7 % / 11.1 %; before the refit rounds 81.2 % /
    // 11.1 %; before the pipe-and-shadow rule and the perspective allowance
    // 77.6 % / 13.3 %))).
    assert!(r.hit_rate >= 0.88, "robust hit rate {:.3}", r.hit_rate);
    assert!(r.false_rate <= 0.05, "robust false detections {:.3}", r.false_rate);
    // Level by level (measured: easy 100 % / 0 %, medium 96.9 % / 0 %,
    // hard 87.5 % / 0 %, extreme 69.8 % / 16.7 %; before `trim_shadows`
    // medium 93.8 % and hard 85.9 %; before `part_hue`
    // extreme 68.3 %; before `noisy_plane`
    // extreme 65.1 %; with 20 pairs and before
    // `lane_period_both` hard 84.4 %; before the bent bands medium 92.2 %; before the
    // pass comparison 90.6 % and 82.8 %;
    // hard's one false detection before the width rule was a thin line
    // measured 19.1 px wide).
    let easy = level(&robust, "easy");
    assert!(easy.hit_rate >= 0.98 && easy.false_detections == 0, "easy: {easy:?}");
    let medium = level(&robust, "medium");
    assert!(
        medium.hit_rate >= 0.95 && medium.false_detections == 0,
        "medium: {medium:?}"
    );
    let hard = level(&robust, "hard");
    assert!(hard.hit_rate >= 0.85 && hard.false_detections == 0, "hard: {hard:?}");
    // By the pipe's shape (measured: straight 91.7 % of 157, gentle bend
    // 100 % of 36, strong bend 74.2 % of 62; before `trim_shadows` 91.1 %,
    // 97.2 % and 72.6 %; before `part_hue` strong
    // bends 71.0 %; before `noisy_plane`
    // straight 90.4 % and strong bends 69.4 %; with 12 pairs verified
    // straight 89.2 %; before the bent bands strong
    // bends 64.5 %; before the pass comparison
    // 88.5 %, 97.2 %, 61.3 %; before the lane and width
    // rules 87.9 %, 97.2 %, 62.9 %: two pool frames with a lane beside a
    // straight pipe won, a straight pipe ending in view on ripples and a
    // strong bend on a pool floor were lost; before the parabola fit
    // 88.5 %, 97.2 %, 59.7 %; each floor one frame below): strong bends are
    // the weak class.
    let shape = |name: &str| summarize(robust.iter().filter(|r| r.truth.shape == Some(name)));
    let [straight, gentle, strong] = synthetic::BEND_CLASSES.map(shape);
    assert_eq!(
        straight.pipe_frames + gentle.pipe_frames + strong.pipe_frames,
        255,
        "every pipe frame has a shape"
    );
    assert!(straight.hit_rate >= 0.90, "straight: {straight:?}");
    assert!(gentle.hit_rate >= 0.97, "gentle bends: {gentle:?}");
    assert!(strong.hit_rate >= 0.72, "strong bends: {strong:?}");
    // The source chain on the same frames (measured 23.5 % hits, 62.2 % false).
    assert!(
        r.hit_rate >= 2.5 * p.hit_rate,
        "robust {:.3} vs paper {:.3}",
        r.hit_rate,
        p.hit_rate
    );
    assert!(
        r.false_rate <= 0.5 * p.false_rate,
        "robust {:.3} vs paper {:.3}",
        r.false_rate,
        p.false_rate
    );
}

#[test]
fn robust_on_the_real_photos_finds_every_pipe_and_no_lane_stripe() {
    let labels = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/real/labels.csv");
    let cases: Vec<_> = synthetic::labelled_cases(&labels)
        .unwrap()
        .into_iter()
        .map(|c| c.unwrap())
        .collect();
    assert_eq!(cases.len(), 12);
    let results = synthetic::evaluate(&params(Method::Robust), Tolerance::REAL, cases, |_| {});
    let describe = |r: &CaseResult| {
        format!(
            "{}: {} (angle {:.1} offset {:.1} conf {:.2})",
            r.name,
            r.outcome.name(),
            r.detection.angle_deg,
            r.detection.offset_px,
            r.detection.confidence
        )
    };
    // Whatever it reports is right: no pipe where there is none (the two
    // lane-stripe photos), and every reported pipe within 8° / 25 px.
    let wrong: Vec<String> = results
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Wrong { .. } | Outcome::FalseDetection))
        .map(describe)
        .collect();
    assert!(wrong.is_empty(), "wrong answers:\n{}", wrong.join("\n"));
    // Every pipe photo found (the TV news still, a fouled pipe in strong
    // perspective behind a logo, since 20 pairs per pass are verified).
    let hits = results
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Hit { .. }))
        .count();
    assert!(
        hits == 10,
        "only {hits} of 10 real pipes found:\n{}",
        results.iter().map(describe).collect::<Vec<_>>().join("\n")
    );
}
