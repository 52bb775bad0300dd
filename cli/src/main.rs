//! `pipetrack`: the command line of the pipetrack pipeline follower.
//!
//! Subcommands: `detect` (the detector on image files), `track` (detector
//! and tracker over image files as consecutive frames), `eval` (accuracy on
//! synthetic frames and the labelled photos, beside the OpenCV yardstick),
//! `synth` (write synthetic frames with their truth), `bench` (speed against
//! the OpenCV yardstick on the same frames), `fake-legs`, `up` and `status`
//! (the running system), `sim` (the closed-loop simulator, the main job).

mod bench;
mod detect;
mod eval;
mod fake_legs;
mod inputs;
mod overlay;
mod record;
mod replay;
mod report;
mod sim;
mod synth;
mod track;
mod up;
mod view;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use pipetrack_vision::{Method, VisionParams};

#[derive(Parser)]
#[command(
    name = "pipetrack",
    version,
    about = "Find an underwater pipeline with one camera and follow it"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Detect the pipe in image files (and the frames of MCAP recordings), one result per frame, in order.
    Detect {
        /// Print one JSON object per image (the contract in docs/CONVENTIONS.md).
        #[arg(long)]
        json: bool,
        /// Detector: robust (default) or paper (the source study's chain).
        #[arg(long)]
        method: Option<Method>,
        /// Write each frame with the edges, axis and centre lines drawn into this folder.
        #[arg(long, value_name = "DIR")]
        overlay: Option<PathBuf>,
        /// Config file (TOML); its [vision] section sets the detector's parameters.
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Image files (PNG or JPEG; colour or grayscale; any size) or
        /// recordings (FILE.mcap: each recorded frame, named FILE.mcap#k).
        #[arg(required = true, value_name = "IMAGE")]
        images: Vec<PathBuf>,
    },
    /// Detect and track the pipe over image files taken as consecutive frames.
    Track(track::TrackArgs),
    /// Accuracy of a detector on synthetic frames and on labelled photos.
    Eval(eval::EvalArgs),
    /// Write synthetic frames (PNG) and their ground truth (truth.csv).
    Synth(synth::SynthArgs),
    /// Speed of the detectors and kernels beside the OpenCV yardstick, same frames, one thread.
    Bench(bench::BenchArgs),
    /// The fake leg controller on a new pseudo-terminal: prints the port's
    /// path, answers status, logs what it is told, until Ctrl-C or SIGTERM.
    FakeLegs(fake_legs::FakeLegsArgs),
    /// Run the four stages as supervised processes (restart on failure) until Ctrl-C.
    Up(up::UpArgs),
    /// Live and dead stages and their topic rates (non-zero exit when one is not live).
    Status(up::UpArgs),
    /// The closed-loop simulator: the four stage processes follow a pipe in
    /// a simulated pool or seabed; prints the run's figures.
    Sim(sim::SimArgs),
    /// Record the topics of a running pipetrack (or of `pipetrack sim`) to an MCAP file.
    Record(record::RecordArgs),
    /// A live web page of a running pipetrack (or of `pipetrack sim`): camera with overlays, charts, stage health.
    View(view::ViewArgs),
    /// Re-run vision and the tracker on a recording (made with --raw) and check that they reproduce its detections and track states.
    Replay(replay::ReplayArgs),
    /// The summary table and plots of a recording (PNG files and one self-contained HTML page).
    Report(report::ReportArgs),
}

/// Loads the `[vision]` section of a config file (defaults for what it omits).
fn vision_params(config: Option<&PathBuf>, method: Option<Method>) -> Result<VisionParams, String> {
    let mut params = match config {
        None => VisionParams::default(),
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            let table: toml::Table = text.parse().map_err(|e| format!("{}: {e}", path.display()))?;
            match table.get("vision") {
                None => VisionParams::default(),
                Some(v) => v
                    .clone()
                    .try_into()
                    .map_err(|e| format!("{}: [vision]: {e}", path.display()))?,
            }
        }
    };
    if let Some(m) = method {
        params.method = m;
    }
    Ok(params)
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".parse().expect("filter")),
        )
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Detect {
            json,
            method,
            overlay,
            config,
            images,
        } => vision_params(config.as_ref(), method).and_then(|params| {
            let failed = detect::run(&detect::DetectArgs {
                json,
                overlay,
                files: images,
                params,
            })?;
            if failed > 0 {
                Err(format!("{failed} file(s) failed"))
            } else {
                Ok(())
            }
        }),
        Command::Track(args) => track::run(&args).and_then(|failed| {
            if failed > 0 {
                Err(format!("{failed} file(s) failed"))
            } else {
                Ok(())
            }
        }),
        Command::Eval(args) => eval::run(&args),
        Command::Synth(args) => synth::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::FakeLegs(args) => fake_legs::run(&args),
        Command::Up(args) => up::up(&args),
        Command::Status(args) => up::status(&args),
        Command::Sim(args) => sim::run(&args),
        Command::Record(args) => record::run(&args),
        Command::View(args) => view::run(&args),
        Command::Replay(args) => replay::run(&args),
        Command::Report(args) => report::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pipetrack: {e}");
            ExitCode::FAILURE
        }
    }
}
