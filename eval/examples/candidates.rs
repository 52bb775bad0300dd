//! Diagnostics for the robust detector: every verified candidate of both
//! colour passes of one image, with its verification fields and its
//! unrefined measurement, beside the truth when a `truth.csv` (as written by
//! `pipetrack synth`) or `labels.csv` lies next to the image.
//!
//! `cargo run --release -p pipetrack-eval --example candidates -- IMAGE...`
//! prints every candidate and each pass's tile grid;
//! `-- --projections DIR IMAGE...` also writes each pass's half-resolution
//! projection to DIR as `<stem>.pass<k>.png`, and `-- [--projections DIR]
//! --peaks IMAGE...` lists each pass's accumulator peaks; `-- --classify IMAGE...`
//! prints one line per image: what became of the candidate nearest the truth.

use std::path::Path;

use pipetrack_vision::robust::RobustDetector;
use pipetrack_vision::VisionParams;

fn truth_of(image: &Path) -> Option<String> {
    let dir = image.parent()?;
    let name = image.file_name()?.to_str()?;
    ["truth.csv", "labels.csv"].iter().find_map(|f| {
        let text = std::fs::read_to_string(dir.join(f)).ok()?;
        text.lines()
            .find(|l| l.starts_with(&format!("{name},")))
            .map(str::to_owned)
    })
}

/// The truth's (angle, offset) when the row says there is a pipe.
fn truth_pipe(row: &str) -> Option<(f64, f64)> {
    let f: Vec<&str> = row.split(',').collect();
    (f.get(1)? == &"1").then_some(())?;
    Some((f.get(2)?.parse().ok()?, f.get(3)?.parse().unwrap_or(f64::NAN)))
}

/// A candidate's width, half-resolution px.
fn pair_w(c: &pipetrack_vision::robust::Candidate) -> f32 {
    (c.right.rho - c.left.rho).abs()
}

/// The chosen pass's best candidate's texture fields, for one line.
fn winner(detector: &RobustDetector) -> String {
    detector
        .candidates(detector.chosen_pass())
        .first()
        .map_or(String::new(), |c| {
            format!(
                "win th{:.2} rep{:.2} per{:.2} sh{:.2} c{:.0} w{:.0}",
                c.through,
                c.repeat,
                c.period,
                c.shading,
                c.contrast,
                pair_w(c)
            )
        })
}

/// One line per image: what became of the candidate nearest the truth.
fn classify(detector: &mut RobustDetector, path: &Path) -> Option<String> {
    let frame = pipetrack_eval::images::load_frame(path).ok()?;
    let row = truth_of(path)?;
    let det = detector.detect(&frame.view(), None);
    let group = row.rsplit(',').next().unwrap_or("").to_owned();
    let Some((ta, to)) = truth_pipe(&row) else {
        let win = winner(detector);
        return Some(format!(
            "{group:18} no-pipe found={} conf {:.2} {win}",
            det.found, det.confidence
        ));
    };
    let (w, h) = (frame.view().width(), frame.view().height());
    let hit = det.found
        && pipetrack_common::geometry::angle_diff_deg(det.angle_deg as f64, ta).abs() <= 3.0
        && (det.offset_px as f64 - to).abs() <= 12.0;
    let mut near = None;
    for k in 0..detector.passes() {
        for (i, c) in detector.candidates(k).iter().enumerate() {
            if let Some(m) = c.measure(w, h) {
                let da = pipetrack_common::geometry::angle_diff_deg(m.angle_deg, ta).abs();
                let dof = (m.offset_px - to).abs();
                if da <= 4.0 && dof <= 15.0 && near.is_none_or(|(_, _, s, _): (usize, usize, f32, f32)| c.score > s) {
                    near = Some((k, i, c.score, c.confidence));
                }
            }
        }
    }
    let best: Vec<String> = (0..detector.passes())
        .map(|k| {
            detector
                .candidates(k)
                .first()
                .map_or("-".into(), |c| format!("{:.1}/{:.2}", c.score, c.confidence))
        })
        .collect();
    let what = match near {
        _ if hit => "hit".to_string(),
        None => "no-true-candidate".into(),
        Some((_, _, s, _)) if s <= 0.0 => "true-zeroed".into(),
        Some((k, 0, _, cf)) if k == detector.chosen_pass() => format!("true-won-then-lost conf {cf:.2}"),
        Some((k, i, s, cf)) => {
            let f = |c: &pipetrack_vision::robust::Candidate| {
                format!(
                    "w{:.0} v{} g{:.2} c{:.0} cov{:.2} sh{:.2} gr{} th{:.2} s{:.1} cf{:.2}",
                    pipetrack_vision::robust::Candidate::measure(c, w, h).map_or(0.0, |m| m.width_px),
                    c.votes,
                    c.good_fraction,
                    c.contrast,
                    c.coverage,
                    c.shading,
                    c.grid_aligned as u8,
                    c.through,
                    c.score,
                    c.confidence
                )
            };
            let winner = detector
                .candidates(detector.chosen_pass())
                .first()
                .map(f)
                .unwrap_or_default();
            format!(
                "true-outscored pass {k} rank {i} score {s:.1} conf {cf:.2}\n      TRUE {}\n      WIN  {winner}",
                f(&detector.candidates(k)[i])
            )
        }
    };
    Some(format!(
        "{group:18} {what:48} found={} best {} {}",
        det.found,
        best.join(" "),
        winner(detector)
    ))
}

fn main() {
    let params = VisionParams::default();
    let mut detector = RobustDetector::new(params.robust.clone());
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--classify") {
        for arg in &args[1..] {
            if let Some(line) = classify(&mut detector, Path::new(arg)) {
                println!("{arg:32} {line}");
            }
        }
        return;
    }
    // `--projections DIR`: also write each pass's half-resolution
    // projection as DIR/<image stem>.pass<k>.png.
    let mut dump = None;
    if args.first().map(String::as_str) == Some("--projections") && args.len() > 1 {
        dump = Some(std::path::PathBuf::from(args[1].clone()));
        args.drain(..2);
    }
    // `--peaks`: also list each pass's accumulator peaks.
    let show_peaks = args.first().map(String::as_str) == Some("--peaks");
    if show_peaks {
        args.remove(0);
    }
    for arg in args.drain(..) {
        let path = Path::new(&arg);
        let frame = match pipetrack_eval::images::load_frame(path) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("{arg}: {e}");
                continue;
            }
        };
        let det = detector.detect(&frame.view(), None);
        println!("== {arg}");
        if let Some(t) = truth_of(path) {
            println!("truth   {t}");
        }
        println!(
            "result  found {} angle {:.1} offset {:.1} width {:.1} conf {:.2} (pass {})",
            det.found,
            det.angle_deg,
            det.offset_px,
            det.width_px,
            det.confidence,
            detector.chosen_pass()
        );
        for k in 0..detector.passes() {
            if let Some(dir) = &dump {
                let p = detector.projection(k);
                let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("frame");
                let out = dir.join(format!("{stem}.pass{k}.png"));
                let img = image::GrayImage::from_raw(p.width() as u32, p.height() as u32, p.data().to_vec());
                if let Some(Err(e)) = img.map(|i| i.save(&out)) {
                    eprintln!("{}: {e}", out.display());
                }
            }
            println!(
                "pass {k}: {} edge points, {} peaks, tile grid {:?}",
                detector.edge_points(k).len(),
                detector.peaks(k).len(),
                detector.tile_grid(k)
            );
            if show_peaks {
                let list: Vec<String> = detector
                    .peaks(k)
                    .iter()
                    .map(|p| format!("{}:{:.0}:{:?}:{}", p.angle_deg(), p.rho, p.polarity, p.votes))
                    .collect();
                println!("  peaks (angle:rho:polarity:votes) {}", list.join(" "));
            }
            for c in detector.candidates(k) {
                let m = c.measure(frame.view().width(), frame.view().height());
                let (a, o, w) = m.map_or((f64::NAN, f64::NAN, f64::NAN), |m| {
                    (m.angle_deg, m.offset_px, m.width_px)
                });
                println!(
                    "  angle {a:6.1} offset {o:7.1} width {w:6.1} sign {:+} votes {:4} good {:.2} contrast {:5.1} cov {:.2} shading {:.2} grid {} th {:.2} rep {:.2} per {:.2} stair {:.2} part {:.2} lane {} in {} ends {:?} rows [{:.0},{:.0}] score {:6.2} conf {:.2}",
                    c.sign, c.votes, c.good_fraction, c.contrast, c.coverage, c.shading, c.grid_aligned as u8, c.through, c.repeat, c.period, c.stair, c.part, c.lane_twin as u8, c.inner_lines, c.ends_in_frame.map(|v| v.round()),
                    c.good_rows[0], c.good_rows[1], c.score, c.confidence
                );
            }
        }
    }
}
