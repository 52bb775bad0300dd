//! Runs scenarios in one process (`run_inprocess`) and prints the table, and
//! optionally the JSON lines and the plots.
//!
//! `cargo run -p pipetrack-sim --release --example closed_loop -- [SCENARIO.toml ...] [--json] [--out DIR] [--duration S] [--motion FILE]`
//!
//! `--motion FILE`: the controller's settings from the `[motion]` section of
//! FILE (instead of the scenario's defaults; note `follow_surge_mps` then comes
//! from FILE too).
//!
//! With no scenario file it runs the built-in default. Plots go to
//! `DIR/<name>-top.png` and `DIR/<name>-heading.png`, the per-frame trace to
//! `DIR/<name>-trace.jsonl`.

use std::path::{Path, PathBuf};

use pipetrack_sim::{format_table, plot, run_inprocess, RunOptions, Scenario, World};

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut files, mut json, mut out, mut opts) = (Vec::new(), false, None::<PathBuf>, RunOptions::default());
    while let Some(a) = args.next() {
        match a.as_str() {
            "--json" => json = true,
            "--out" => out = args.next().map(PathBuf::from),
            "--duration" => opts.duration_s = args.next().and_then(|s| s.parse().ok()),
            "--motion" => {
                let text = std::fs::read_to_string(args.next().expect("--motion FILE")).expect("read --motion file");
                let m: pipetrack_motion::MotionConfig =
                    pipetrack_common::config::section_from_str(&text, "motion", "--motion").unwrap_or_else(|e| {
                        eprintln!("{e}");
                        std::process::exit(2)
                    });
                opts.motion = Some(m);
            }
            _ => files.push(a),
        }
    }
    let scenarios: Vec<Scenario> = if files.is_empty() {
        vec![Scenario::builtin_default()]
    } else {
        files
            .iter()
            .map(|f| {
                Scenario::load(Path::new(f)).unwrap_or_else(|e| {
                    eprintln!("{e}");
                    std::process::exit(2)
                })
            })
            .collect()
    };
    let mut reports = Vec::new();
    for sc in &scenarios {
        let r = run_inprocess(sc, &opts).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(1)
        });
        if json {
            println!("{}", r.to_json());
        }
        if let Some(dir) = &out {
            std::fs::create_dir_all(dir).expect("create output directory");
            let world = World::from_scenario(sc);
            plot::top_view(
                &world,
                &r.trace,
                &format!("{}: top view", sc.name),
                &dir.join(format!("{}-top.png", sc.name)),
            )
            .expect("top view");
            plot::heading(
                &r.trace,
                &format!("{}: heading", sc.name),
                &dir.join(format!("{}-heading.png", sc.name)),
            )
            .expect("heading plot");
            let lines: Vec<String> = r
                .trace
                .iter()
                .map(|t| serde_json::to_string(t).expect("json"))
                .collect();
            std::fs::write(dir.join(format!("{}-trace.jsonl", sc.name)), lines.join("\n") + "\n").expect("trace");
        }
        reports.push(r);
    }
    print!("{}", format_table(&reports));
}
