//! The frames of `pipetrack detect` and `pipetrack track`: image files,
//! and the recorded frames of MCAP files (`pipetrack record`), in order.
//!
//! Rules: a path ending in `.mcap` (any case) is a recording, read as a
//! stream ([`pipetrack_recorder::read::frames`]); each of its frames is one
//! input named `FILE.mcap#k` (k = the image's index in the file) and keeps
//! its recorded capture time. Any other path is one image. An unreadable
//! image or recording, or an undecodable recorded frame, is one failed
//! input; the next inputs still come.

use std::path::{Path, PathBuf};

use pipetrack_common::FrameBuf;

/// One input frame.
pub struct Input {
    /// The name printed in results (`file`).
    pub name: String,
    /// File stem for this input's overlay image.
    pub stem: String,
    /// The frame, or why there is none.
    pub frame: Result<FrameBuf, String>,
    /// Whether the frame came from a recording (its `meta.seq` and
    /// `meta.timestamp_ns` are the recorded ones).
    pub recorded: bool,
    /// Whether this is the last input from its path (for progress).
    pub ends_path: bool,
}

/// Whether `path` is a recording.
pub fn is_recording(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "frame".into())
}

/// The inputs of `paths`, in order.
pub fn inputs(paths: &[PathBuf]) -> impl Iterator<Item = Input> + '_ {
    paths.iter().flat_map(|path| -> Box<dyn Iterator<Item = Input>> {
        let shown = path.display().to_string();
        if !is_recording(path) {
            return Box::new(std::iter::once(Input {
                name: shown,
                stem: stem(path),
                frame: pipetrack_eval::load_frame(path),
                recorded: false,
                ends_path: true,
            }));
        }
        match pipetrack_recorder::read::frames(path) {
            Err(e) => Box::new(std::iter::once(Input {
                name: shown,
                stem: stem(path),
                frame: Err(e),
                recorded: true,
                ends_path: true,
            })),
            Ok(frames) => {
                let base = stem(path);
                let mut frames = frames.enumerate().peekable();
                Box::new(std::iter::from_fn(move || {
                    let (k, frame) = frames.next()?;
                    Some(Input {
                        name: format!("{shown}#{k}"),
                        stem: format!("{base}-{k:06}"),
                        frame: frame.map_err(|e| e.to_string()),
                        recorded: true,
                        ends_path: frames.peek().is_none(),
                    })
                }))
            }
        }
    })
}
