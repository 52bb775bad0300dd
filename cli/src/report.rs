//! `pipetrack report FILE.mcap [--out DIR] [--json]`: the summary of a
//! recording on stdout (a table, or one JSON object) and, with `--out`, its
//! plots and a self-contained HTML page ([`pipetrack_report`]).

use std::path::PathBuf;

/// Arguments of `pipetrack report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// The recording (`pipetrack record`, `pipetrack sim --record`).
    #[arg(value_name = "FILE.mcap")]
    pub recording: PathBuf,
    /// Write the plots (PNG) and report.html into this folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the summary as one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Runs `pipetrack report`.
pub fn run(args: &ReportArgs) -> Result<(), String> {
    let run = pipetrack_report::Run::read(&args.recording)?;
    let summary = run.summary();
    if summary.frames == 0 {
        return Err(format!(
            "{}: no detections recorded (was `detections` among the recorded topics?)",
            args.recording.display()
        ));
    }
    if args.json {
        println!("{}", serde_json::to_string(&summary).map_err(|e| e.to_string())?);
    } else {
        print!("{}", summary.table());
    }
    if let Some(dir) = &args.out {
        let page = pipetrack_report::write_report(&run, &summary, dir)?;
        eprintln!(
            "pipetrack report: wrote {} and {} plots",
            page.display(),
            pipetrack_report::PLOTS.len()
        );
    }
    Ok(())
}
