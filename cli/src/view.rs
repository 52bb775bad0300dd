//! `pipetrack view`: a live web page of a running pipetrack (or of
//! `pipetrack sim`): the camera with the detections drawn over it, charts,
//! stage health ([`pipetrack_viewer`]).

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use pipetrack_common::stage::{StageArgs, TopicsConfig};

/// Arguments of `pipetrack view`.
#[derive(clap::Args, Debug)]
pub struct ViewArgs {
    /// Address to serve the page on (port 0: any free port; the line printed
    /// at start says which). Only this machine can reach 127.0.0.1; use the
    /// robot's address (or 0.0.0.0) to watch from elsewhere.
    #[arg(long, value_name = "HOST:PORT", default_value = "127.0.0.1:8080")]
    pub bind: String,
    /// Configuration file whose [topics] section says where the topics are
    /// (default: the default prefix, as `pipetrack up` without --config).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// JPEG frames per second at most.
    #[arg(long, default_value_t = 15.0)]
    pub fps: f64,
    /// JPEG quality (1–100).
    #[arg(long, default_value_t = 70)]
    pub jpeg_quality: u8,
    /// Stop after this many seconds (default: at Ctrl-C or SIGTERM).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
}

/// Serves until Ctrl-C, SIGTERM or the duration; prints one line when the
/// page is served and the subscriptions exist (`pipetrack view: serving
/// PREFIX on http://ADDR/`, on stdout) and the counters at the end (stderr).
pub fn run(args: &ViewArgs) -> Result<(), String> {
    pipetrack_common::iceoryx2::prelude::set_log_level(pipetrack_common::iceoryx2::prelude::LogLevel::Error);
    if !(args.fps > 0.0 && args.fps <= 60.0) {
        return Err(format!("--fps {} is not in (0, 60]", args.fps));
    }
    let stage_args = StageArgs {
        config: args.config.clone(),
        sets: Vec::new(),
        check: false,
    };
    let opts = pipetrack_viewer::ViewOptions {
        bind: args.bind.clone(),
        topics: TopicsConfig::load(&stage_args)?,
        max_fps: args.fps,
        jpeg_quality: args.jpeg_quality,
        duration: args.duration.map(Duration::from_secs_f64),
        ..pipetrack_viewer::ViewOptions::default()
    };
    let prefix = opts.topics.prefix.clone();
    let stats = pipetrack_viewer::serve(
        &opts,
        &mut |addr| {
            println!("pipetrack view: serving {prefix} on http://{addr}/");
            let _ = std::io::stdout().flush();
        },
        &|| false,
    )?;
    eprintln!(
        "pipetrack view: frames {} seen, {} sent as JPEG, {} skipped, {} missed; {} messages; {} requests",
        stats.frames_seen,
        stats.frames_encoded,
        stats.frames_skipped,
        stats.frames_missed,
        stats.messages,
        stats.requests
    );
    Ok(())
}
