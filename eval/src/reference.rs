//! The OpenCV yardstick (`shared/reference/opencv_reference.py`), run as a
//! subprocess on the same image files, one thread.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Deserialize;

/// One image's result from the yardstick.
#[derive(Clone, Debug, Default, Deserialize)]
pub struct ReferenceResult {
    pub file: String,
    #[serde(default)]
    pub pipe_found: bool,
    pub angle_deg: Option<f64>,
    pub offset_px: Option<f64>,
    pub width_px: Option<f64>,
    /// Per-stage and `total` milliseconds (medians over the repeats).
    #[serde(default)]
    pub ms: std::collections::BTreeMap<String, f64>,
    pub error: Option<String>,
}

/// Where the yardstick script is: `$PIPETRACK_OPENCV_REFERENCE`, else
/// `shared/reference/opencv_reference.py` beside the project root.
pub fn script_path() -> PathBuf {
    if let Ok(p) = std::env::var("PIPETRACK_OPENCV_REFERENCE") {
        return PathBuf::from(p);
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/reference/opencv_reference.py")
}

/// Runs the yardstick on `files` with `--repeat repeat --threads 1` and
/// parses its JSON lines (in input order).
///
/// Errors when python3 or OpenCV is missing (the message says how to
/// install them) or the script fails.
pub fn run_reference(files: &[PathBuf], repeat: usize) -> Result<Vec<ReferenceResult>, String> {
    let script = script_path();
    if !script.exists() {
        return Err(format!(
            "OpenCV reference not found at {} (set PIPETRACK_OPENCV_REFERENCE)",
            script.display()
        ));
    }
    let out = Command::new("python3")
        .arg(&script)
        .args(["--repeat", &repeat.max(1).to_string(), "--threads", "1"])
        .args(files)
        .output()
        .map_err(|e| format!("cannot run python3: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let hint = if err.contains("No module named") {
            " (install it with: pip install opencv-python-headless numpy)"
        } else {
            ""
        };
        return Err(format!("OpenCV reference failed{hint}: {}", err.trim()));
    }
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str::<ReferenceResult>(l).map_err(|e| format!("bad reference output {l:?}: {e}")))
        .collect()
}
