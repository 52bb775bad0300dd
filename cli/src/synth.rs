//! `pipetrack synth`: synthetic frames with exact truth, as files.

use std::io::Write;
use std::path::PathBuf;

use pipetrack_capture::synth;

/// Options of `pipetrack synth`.
#[derive(clap::Args)]
pub struct SynthArgs {
    /// Folder to write into (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Number of frames (the standard mix across difficulty levels).
    #[arg(short, long, default_value_t = 24)]
    n: usize,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Writes `frameNNNN.png` and `truth.csv` (the label-file format of
/// docs/CONVENTIONS.md, with the scene's group in `notes`).
pub fn run(args: &SynthArgs) -> Result<(), String> {
    std::fs::create_dir_all(&args.out).map_err(|e| format!("cannot create {}: {e}", args.out.display()))?;
    let csv_path = args.out.join("truth.csv");
    let mut csv = std::fs::File::create(&csv_path).map_err(|e| format!("cannot create {}: {e}", csv_path.display()))?;
    let w = |csv: &mut std::fs::File, s: String| {
        csv.write_all(s.as_bytes())
            .map_err(|e| format!("cannot write truth.csv: {e}"))
    };
    w(
        &mut csv,
        "file,pipe_present,angle_deg,offset_px,width_px,notes\n".into(),
    )?;
    let bar = crate::detect::progress_bar(args.n);
    let mut frame = synth::SynthFrame::new(640, 480);
    for (i, spec) in synth::standard_set(args.n, args.seed).iter().enumerate() {
        synth::render(spec, &mut frame);
        let name = format!("frame{i:04}.png");
        pipetrack_eval::images::save_png(&frame.frame, &args.out.join(&name))?;
        let t = &frame.truth;
        let row = if t.pipe_present {
            format!(
                "{name},1,{:.3},{:.2},{:.2},{}\n",
                t.angle_deg,
                t.offset_px,
                t.width_px,
                pipetrack_eval::synthetic::scene_group(spec)
            )
        } else {
            format!("{name},0,,,,{}\n", pipetrack_eval::synthetic::scene_group(spec))
        };
        w(&mut csv, row)?;
        bar.inc(1);
    }
    bar.finish_and_clear();
    eprintln!("wrote {} frames and truth.csv to {}", args.n, args.out.display());
    Ok(())
}
