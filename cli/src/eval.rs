//! `pipetrack eval`: accuracy of the detectors on synthetic frames (exact
//! truth) and labelled photos, with the OpenCV yardstick on the same frames.

use std::path::{Path, PathBuf};

use pipetrack_eval::synthetic::{self, CaseResult, CaseTruth, Summary};
use pipetrack_eval::{judge, reference, Outcome, Tolerance};
use pipetrack_vision::{Method, VisionParams};
use serde::Serialize;

/// Options of `pipetrack eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Number of synthetic frames (the generator's standard mix; 0 for none).
    #[arg(long, default_value_t = 300)]
    synthetic: usize,
    /// Seeds of the synthetic sets, comma-separated (one set of `--synthetic`
    /// frames per seed; with more than one set in all, a summary table of
    /// every set follows the sets' own tables).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    seed: Vec<u64>,
    /// Label files of photo sets (labels.csv beside the images).
    #[arg(long, value_name = "CSV", default_value = "data/real/labels.csv")]
    labels: Vec<PathBuf>,
    /// Detectors to evaluate.
    #[arg(long, value_delimiter = ',', default_value = "robust,paper")]
    method: Vec<Method>,
    /// Also run the OpenCV yardstick (python3 with opencv-python-headless) on the same frames.
    #[arg(long)]
    reference: bool,
    /// Print one JSON object per (set, method) instead of tables.
    #[arg(long)]
    json: bool,
    /// Print every frame's outcome.
    #[arg(long)]
    details: bool,
    /// Config file whose [vision] section sets the parameters.
    #[arg(long)]
    config: Option<PathBuf>,
}

#[derive(Serialize)]
struct SummaryLine<'a> {
    set: &'a str,
    method: &'a str,
    group: &'a str,
    frames: usize,
    pipe_frames: usize,
    hits: usize,
    hit_rate: f64,
    no_pipe_frames: usize,
    false_detections: usize,
    false_rate: f64,
    angle_rms_deg: f64,
    offset_rms_px: f64,
    median_ms: f64,
}

/// Runs the evaluation and prints the tables.
pub fn run(args: &EvalArgs) -> Result<(), String> {
    let base = crate::vision_params(args.config.as_ref(), None)?;
    // (set, method, summary of all its frames) for the closing summary.
    let mut totals: Vec<(String, String, Summary)> = Vec::new();
    let mut keep = |set: &str, all: &[(String, Vec<CaseResult>)]| {
        for (method, results) in all {
            totals.push((set.to_string(), method.clone(), synthetic::summarize(results)));
        }
    };
    for &seed in args.seed.iter().filter(|_| args.synthetic > 0) {
        let set = format!("synthetic n={} seed={seed}", args.synthetic);
        let mut all = Vec::new();
        for &m in &args.method {
            let params = VisionParams {
                method: m,
                ..base.clone()
            };
            let bar = crate::detect::progress_bar(args.synthetic);
            bar.set_message(format!("{} on synthetic frames, seed {seed}", m.name()));
            let results = synthetic::evaluate(
                &params,
                Tolerance::SYNTHETIC,
                synthetic::synthetic_cases(args.synthetic, seed),
                |_| bar.inc(1),
            );
            bar.finish_and_clear();
            all.push((m.name().to_string(), results));
        }
        if args.reference {
            all.push(("opencv".into(), reference_on_synthetic(args.synthetic, seed)?));
        }
        report(&set, &all, args);
        keep(&set, &all);
    }
    for labels in &args.labels {
        let set = labels.display().to_string();
        let cases = synthetic::labelled_cases(labels)?;
        let mut all = Vec::new();
        for &m in &args.method {
            let params = VisionParams {
                method: m,
                ..base.clone()
            };
            let ok = cases.iter().filter_map(|c| c.as_ref().ok()).cloned();
            all.push((
                m.name().to_string(),
                synthetic::evaluate(&params, Tolerance::REAL, ok, |_| {}),
            ));
        }
        for (file, e) in cases.iter().filter_map(|c| c.as_ref().err()) {
            eprintln!("pipetrack: {file}: {e}");
        }
        if args.reference {
            let dir = labels.parent().unwrap_or(Path::new("."));
            let ok: Vec<_> = cases.iter().filter_map(|c| c.as_ref().ok()).collect();
            let files: Vec<PathBuf> = ok.iter().map(|(f, _, _)| dir.join(f)).collect();
            let refs = reference::run_reference(&files, 1)?;
            let results = ok
                .iter()
                .zip(refs)
                .map(|((name, _, truth), r)| reference_case(name, truth, &r, Tolerance::REAL))
                .collect();
            all.push(("opencv".into(), results));
        }
        report(&set, &all, args);
        keep(&set, &all);
    }
    let sets = totals
        .iter()
        .map(|(set, _, _)| set)
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    if sets > 1 && !args.json {
        print!("{}", summary_table(&totals));
    }
    Ok(())
}

/// The closing table of a run over several sets: one row per (set,
/// method), with its hits and false detections over all its frames.
fn summary_table(totals: &[(String, String, Summary)]) -> String {
    let mut out = format!(
        "\n== summary\n{:<30} {:<8} {:>6} {:>5} {:>8} {:>7} {:>6} {:>8}\n",
        "set", "method", "pipes", "hits", "hit rate", "no-pipe", "false", "false %"
    );
    for (set, method, s) in totals {
        out += &format!(
            "{:<30} {:<8} {:>6} {:>5} {:>8} {:>7} {:>6} {:>8}\n",
            set,
            method,
            s.pipe_frames,
            s.hits,
            percent(s.pipe_frames, s.hit_rate),
            s.no_pipe_frames,
            s.false_detections,
            percent(s.no_pipe_frames, s.false_rate)
        );
    }
    out
}

/// A rate as a percentage with one decimal, or "-" when it is over no
/// frames (`n` = 0).
fn percent(n: usize, v: f64) -> String {
    if n == 0 {
        "-".to_string()
    } else {
        format!("{:.1}%", 100.0 * v)
    }
}

/// Writes the synthetic set as PNG to a temporary folder, runs the yardstick
/// on it and judges its answers against the same truth.
fn reference_on_synthetic(n: usize, seed: u64) -> Result<Vec<CaseResult>, String> {
    let dir = std::env::temp_dir().join(format!("pipetrack-eval-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut files = Vec::new();
    let mut truths = Vec::new();
    for (name, frame, truth) in synthetic::synthetic_cases(n, seed) {
        let path = dir.join(format!("{name}.png"));
        pipetrack_eval::images::save_png(&frame, &path)?;
        files.push(path);
        truths.push((name, truth));
    }
    let refs = reference::run_reference(&files, 1);
    let _ = std::fs::remove_dir_all(&dir);
    let refs = refs?;
    Ok(truths
        .iter()
        .zip(refs)
        .map(|((name, truth), r)| reference_case(name, truth, &r, Tolerance::SYNTHETIC))
        .collect())
}

fn reference_case(name: &str, truth: &CaseTruth, r: &reference::ReferenceResult, tol: Tolerance) -> CaseResult {
    let mut detection = pipetrack_common::Detection {
        found: r.pipe_found,
        ..Default::default()
    };
    detection.angle_deg = r.angle_deg.unwrap_or(0.0) as f32;
    detection.offset_px = r.offset_px.unwrap_or(f64::NAN) as f32;
    detection.width_px = r.width_px.unwrap_or(0.0) as f32;
    detection.timings.us[0] = (r.ms.get("total").copied().unwrap_or(0.0) * 1000.0) as f32;
    let outcome = judge(&detection, truth.pipe, tol);
    CaseResult {
        name: name.to_string(),
        truth: truth.clone(),
        detection,
        outcome,
    }
}

fn report(set: &str, all: &[(String, Vec<CaseResult>)], args: &EvalArgs) {
    let mut groups: Vec<String> = all
        .iter()
        .flat_map(|(_, r)| r.iter().map(|c| c.truth.group.clone()))
        .collect();
    groups.sort();
    groups.dedup();
    if !args.json {
        println!("\n== {set}");
        println!(
            "{:<8} {:<22} {:>6} {:>6} {:>8} {:>7} {:>8} {:>8} {:>9} {:>8}",
            "method", "group", "frames", "pipes", "hit rate", "no-pipe", "false", "angle°rms", "offset rms", "med ms"
        );
    }
    for (method, results) in all {
        let mut rows: Vec<(String, Summary)> = vec![("all".into(), synthetic::summarize(results))];
        // Levels first ("hard" for "hard/pool"), then every group.
        let mut levels: Vec<&str> = groups
            .iter()
            .filter_map(|g| g.split_once('/').map(|(l, _)| l))
            .collect();
        levels.dedup();
        for l in levels {
            let prefix = format!("{l}/");
            rows.push((
                l.to_string(),
                synthetic::summarize(results.iter().filter(|r| r.truth.group.starts_with(&prefix))),
            ));
        }
        // Pipe frames by shape, where the truth gives it (pipe frames only,
        // so their false-detection column is empty).
        for shape in synthetic::BEND_CLASSES {
            if results.iter().any(|r| r.truth.shape == Some(shape)) {
                rows.push((
                    shape.to_string(),
                    synthetic::summarize(results.iter().filter(|r| r.truth.shape == Some(shape))),
                ));
            }
        }
        for g in &groups {
            rows.push((
                g.clone(),
                synthetic::summarize(results.iter().filter(|r| &r.truth.group == g)),
            ));
        }
        for (group, s) in &rows {
            if args.json {
                let line = SummaryLine {
                    set,
                    method,
                    group,
                    frames: s.frames,
                    pipe_frames: s.pipe_frames,
                    hits: s.hits,
                    hit_rate: s.hit_rate,
                    no_pipe_frames: s.no_pipe_frames,
                    false_detections: s.false_detections,
                    false_rate: s.false_rate,
                    angle_rms_deg: s.angle_rms_deg,
                    offset_rms_px: s.offset_rms_px,
                    median_ms: s.median_ms,
                };
                println!("{}", serde_json::to_string(&line).unwrap_or_default());
            } else {
                println!(
                    "{:<8} {:<22} {:>6} {:>6} {:>8} {:>7} {:>8} {:>8.2} {:>9.2} {:>8.3}",
                    method,
                    group,
                    s.frames,
                    s.pipe_frames,
                    percent(s.pipe_frames, s.hit_rate),
                    s.no_pipe_frames,
                    percent(s.no_pipe_frames, s.false_rate),
                    s.angle_rms_deg,
                    s.offset_rms_px,
                    s.median_ms
                );
            }
        }
        if args.details && !args.json {
            for r in results {
                let d = &r.detection;
                let extra = match r.outcome {
                    Outcome::Hit { angle_err, offset_err } | Outcome::Wrong { angle_err, offset_err } => {
                        format!(
                            "angle err {angle_err:+.1} offset err {}",
                            offset_err.map_or("-".into(), |e| format!("{e:+.1}"))
                        )
                    }
                    _ => String::new(),
                };
                // The pipe's shape where the truth gives it, last so the
                // columns before it stay where they were.
                let shape = r.truth.shape.map_or(String::new(), |s| format!(" [{s}]"));
                println!(
                    "  {method:<7} {:<12} {:<22} {:<7} conf {:.2} {extra}{shape}",
                    r.name,
                    r.truth.group,
                    r.outcome.name(),
                    d.confidence
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_summary_has_one_row_per_set_and_method_with_its_counts() {
        let s = |pipes, hits, none, false_detections| Summary {
            pipe_frames: pipes,
            hits,
            hit_rate: hits as f64 / pipes.max(1) as f64,
            no_pipe_frames: none,
            false_detections,
            false_rate: false_detections as f64 / none.max(1) as f64,
            ..Default::default()
        };
        let table = summary_table(&[
            ("synthetic n=300 seed=1".into(), "robust".into(), s(255, 215, 45, 3)),
            ("data/real/labels.csv".into(), "paper".into(), s(10, 1, 0, 0)),
        ]);
        let rows: Vec<Vec<&str>> = table.lines().skip(3).map(|l| l.split_whitespace().collect()).collect();
        assert_eq!(
            rows,
            vec![
                vec![
                    "synthetic",
                    "n=300",
                    "seed=1",
                    "robust",
                    "255",
                    "215",
                    "84.3%",
                    "45",
                    "3",
                    "6.7%"
                ],
                vec!["data/real/labels.csv", "paper", "10", "1", "10.0%", "0", "0", "-"],
            ]
        );
    }
}
