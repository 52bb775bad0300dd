//! `pipetrack sim`: the closed-loop simulator with the four stage processes
//! ([`pipetrack_sim::run_live`]), or in one process with `--inprocess`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use pipetrack_sim::{format_table, plot, LiveOptions, LiveReport, Pacing, RunReport, Scenario, TraceSample, World};
use pipetrack_vision::Method;

/// Arguments of `pipetrack sim`.
#[derive(clap::Args, Debug)]
pub struct SimArgs {
    /// Scenario files (TOML, see sim/scenarios/); several run one after the
    /// other. Default: the built-in pool with a straight pipe in still water.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    pub scenario: Vec<PathBuf>,
    /// Simulated seconds (default: the scenario's duration_s).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Frames at the camera's rate on the wall clock, as on the robot.
    #[arg(long, conflicts_with = "fast")]
    pub realtime: bool,
    /// Lockstep: the next frame once the last frame's leg command is back
    /// (reproducible, faster than real time). The default.
    #[arg(long)]
    pub fast: bool,
    /// Print one JSON object per scenario instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write the plots (top view, actual vs ideal heading), the per-frame
    /// trace, the stages' configuration and logs here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Detector: robust (default) or paper.
    #[arg(long, default_value = "robust")]
    pub method: Method,
    /// Run the loop in this process with the stages' libraries instead of
    /// their binaries (the reference the multi-process run is checked against).
    #[arg(long)]
    pub inprocess: bool,
    /// Record the run to this MCAP file (`pipetrack record` as a separate
    /// process; not with --inprocess).
    #[arg(long, value_name = "FILE.mcap", conflicts_with = "inprocess")]
    pub record: Option<PathBuf>,
    /// With --record: record the frames' exact pixels (foxglove.RawImage)
    /// instead of JPEG, so that `pipetrack replay` can reproduce the run.
    #[arg(long, requires = "record")]
    pub record_raw: bool,
    /// Show the run live on a web page served on this address
    /// (`pipetrack view --bind ADDR` as a separate process, e.g.
    /// 127.0.0.1:8080; not with --inprocess).
    #[arg(long, value_name = "HOST:PORT", conflicts_with = "inprocess")]
    pub view: Option<String>,
    /// Directory of the pipetrack-<stage> binaries (default: beside this one).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
}

fn load(args: &SimArgs) -> Result<Vec<Scenario>, String> {
    if args.scenario.is_empty() {
        return Ok(vec![Scenario::builtin_default()]);
    }
    args.scenario
        .iter()
        .map(|p| Scenario::load(p).map_err(|e| e.to_string()))
        .collect()
}

fn write_outputs(dir: &Path, sc: &Scenario, trace: &[TraceSample]) -> Result<(), String> {
    let world = World::from_scenario(sc);
    let top = dir.join(format!("{}-top.png", sc.name));
    plot::top_view(&world, trace, &format!("{}: top view", sc.name), &top)
        .map_err(|e| format!("cannot write {}: {e}", top.display()))?;
    let heading = dir.join(format!("{}-heading.png", sc.name));
    plot::heading(trace, &format!("{}: actual vs ideal heading", sc.name), &heading)
        .map_err(|e| format!("cannot write {}: {e}", heading.display()))?;
    let mut lines = String::new();
    for t in trace {
        lines.push_str(&serde_json::to_string(t).map_err(|e| e.to_string())?);
        lines.push('\n');
    }
    let path = dir.join(format!("{}-trace.jsonl", sc.name));
    std::fs::write(&path, lines).map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    eprintln!("pipetrack sim: wrote {} and {}", top.display(), heading.display());
    Ok(())
}

/// A progress line on stderr when it is a terminal.
fn progress_bar(name: &str, duration: f64) -> Option<indicatif::ProgressBar> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = indicatif::ProgressBar::new((duration * 10.0).round() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix} [{bar:30}] {msg} ({elapsed})")
            .expect("template")
            .progress_chars("=> "),
    );
    bar.set_prefix(name.to_string());
    Some(bar)
}

/// Runs every scenario; prints the table (or JSON lines) on stdout.
pub fn run(args: &SimArgs) -> Result<(), String> {
    let scenarios = load(args)?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    let mut reports: Vec<RunReport> = Vec::new();
    let mut interrupted = None;
    for (i, sc) in scenarios.iter().enumerate() {
        let duration = args.duration.unwrap_or(sc.duration_s);
        let bar = progress_bar(&sc.name, duration);
        let mut progress = |t: f64, d: f64| {
            if let Some(b) = &bar {
                b.set_position((t * 10.0).round() as u64);
                b.set_message(format!("{t:.1} / {d:.0} s"));
            }
        };
        let (report, json) = if args.inprocess {
            let opts = pipetrack_sim::RunOptions {
                duration_s: args.duration,
                vision: crate::vision_params(None, Some(args.method))?,
                ..pipetrack_sim::RunOptions::default()
            };
            let r = pipetrack_sim::run_inprocess(sc, &opts).map_err(|e| e.to_string())?;
            let j = r.to_json();
            (r, j)
        } else {
            let work_dir = match &args.out {
                Some(d) => d.join(format!("{}-stages", sc.name)),
                None => std::env::temp_dir().join(format!("pipetrack-sim-{}-{}", std::process::id(), sc.name)),
            };
            let opts = LiveOptions {
                duration_s: args.duration,
                pacing: if args.realtime { Pacing::Realtime } else { Pacing::Fast },
                bin_dir: args.bin_dir.clone(),
                work_dir: work_dir.clone(),
                method: args.method.name().to_string(),
                record: args.record.as_ref().map(|p| {
                    if scenarios.len() > 1 {
                        p.with_file_name(format!(
                            "{}-{}.mcap",
                            p.file_stem().and_then(|s| s.to_str()).unwrap_or("run"),
                            sc.name
                        ))
                    } else {
                        p.clone()
                    }
                }),
                record_raw: args.record_raw,
                view: args.view.clone(),
                ..LiveOptions::default()
            };
            let r: LiveReport = pipetrack_sim::run_live(sc, &opts, &mut std::io::stderr(), &mut progress)?;
            if args.out.is_none() {
                // Nothing asked to keep the stages' config and logs.
                let _ = std::fs::remove_dir_all(&work_dir);
            }
            if r.live.interrupted {
                interrupted = Some(i);
            }
            let j = r.to_json();
            (r.run, j)
        };
        if let Some(b) = bar {
            b.finish_and_clear();
        }
        if args.json {
            println!("{json}");
        }
        if let Some(dir) = &args.out {
            write_outputs(dir, sc, &report.trace)?;
        }
        reports.push(report);
        if interrupted.is_some() {
            // A termination request stops the whole run, not one scenario.
            break;
        }
    }
    if !args.json {
        print!("{}", format_table(&reports));
    }
    match interrupted {
        Some(i) => Err(format!(
            "interrupted during scenario {}; {} later scenario(s) not run",
            scenarios[i].name,
            scenarios.len() - i - 1
        )),
        None => Ok(()),
    }
}
