//! `pipetrack record`: the topics of a running pipetrack (or of `pipetrack
//! sim`) to an MCAP file ([`pipetrack_recorder`]).

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use pipetrack_common::stage::{StageArgs, TopicsConfig};

/// Arguments of `pipetrack record`.
#[derive(clap::Args, Debug)]
pub struct RecordArgs {
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE.mcap", default_value = "pipetrack.mcap")]
    pub out: PathBuf,
    /// Configuration file whose [topics] section says where the topics are
    /// (default: the default prefix, as `pipetrack up` without --config).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Topics to record (frames, detections, track, commands, legs,
    /// heartbeat, sim_truth); default all.
    #[arg(long, value_delimiter = ',', value_name = "TOPIC,...")]
    pub topics: Vec<String>,
    /// Stop after this many seconds (default: at Ctrl-C or SIGTERM).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// JPEG quality of the recorded frames (1–100).
    #[arg(long, default_value_t = 80)]
    pub jpeg_quality: u8,
    /// Record the frames' exact pixels (foxglove.RawImage) instead of JPEG,
    /// so that a replay reproduces the run (about 1.2 MB per 640×480 frame
    /// before zstd).
    #[arg(long)]
    pub raw: bool,
}

/// Records until Ctrl-C, SIGTERM or the duration; prints one line when the
/// subscriptions exist (`pipetrack record: recording …`, on stdout) and the
/// counters at the end (stderr).
pub fn run(args: &RecordArgs) -> Result<(), String> {
    pipetrack_common::iceoryx2::prelude::set_log_level(pipetrack_common::iceoryx2::prelude::LogLevel::Error);
    if let Some(bad) = args
        .topics
        .iter()
        .find(|t| !pipetrack_recorder::TOPICS.contains(&t.as_str()))
    {
        return Err(format!(
            "unknown topic {bad:?}; known: {}",
            pipetrack_recorder::TOPICS.join(", ")
        ));
    }
    let stage_args = StageArgs {
        config: args.config.clone(),
        sets: Vec::new(),
        check: false,
    };
    let topics = TopicsConfig::load(&stage_args)?;
    let mut opts = pipetrack_recorder::RecordOptions::new(args.out.clone());
    opts.topics = topics;
    opts.only = args.topics.clone();
    opts.jpeg_quality = args.jpeg_quality;
    opts.raw_images = args.raw;
    if let Some(path) = &args.config {
        opts.config_text =
            Some(std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?);
    }
    opts.duration = args.duration.map(Duration::from_secs_f64);
    let (prefix, out) = (opts.topics.prefix.clone(), args.out.display().to_string());
    let stats = pipetrack_recorder::record(
        &opts,
        &mut || {
            println!("pipetrack record: recording {prefix} to {out}");
            let _ = std::io::stdout().flush();
        },
        &|| false,
    )?;
    eprintln!(
        "pipetrack record: {} messages; frames: {} seen, {} written, {} dropped",
        stats.messages, stats.frames_seen, stats.frames_written, stats.frames_dropped
    );
    Ok(())
}
