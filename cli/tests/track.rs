//! `pipetrack track` end to end: the JSON-lines contract of
//! docs/CONVENTIONS.md (keys, their order and types, statuses), a bad file
//! in the list (error line, the others processed, non-zero exit), the text
//! table, `--overlay` and `--config`.
//!
//! The frames are the first frames of the tracking test's synthetic
//! sequence (`pipetrack_eval::sequence`), written to a temporary folder that
//! each test removes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use pipetrack_eval::sequence::SequenceSpec;

/// A temporary folder removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("pipetrack-cli-track-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Writes the first `n` frames of the default sequence (frame 5 is degraded).
fn frames(dir: &Path, n: usize) -> Vec<PathBuf> {
    let seq = SequenceSpec {
        frames: n,
        ..SequenceSpec::default()
    };
    seq.write(dir).unwrap()
}

fn pipetrack(args: &[&str], files: &[PathBuf]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pipetrack"))
        .arg("track")
        .args(args)
        .args(files)
        .output()
        .expect("run pipetrack")
}

fn json_lines(out: &Output) -> Vec<serde_json::Map<String, serde_json::Value>> {
    String::from_utf8(out.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| match serde_json::from_str::<serde_json::Value>(l).unwrap() {
            serde_json::Value::Object(m) => m,
            v => panic!("not an object: {v}"),
        })
        .collect()
}

const KEYS: [&str; 7] = ["file", "status", "angle_deg", "offset_px", "width_px", "measured", "ms"];

#[test]
fn json_lines_follow_the_contract() {
    let dir = TempDir::new("json");
    let files = frames(&dir.0, 8);
    let out = pipetrack(&["--json"], &files);
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout.clone()).unwrap();
    let lines = json_lines(&out);
    assert_eq!(lines.len(), files.len());
    for ((line, raw), path) in lines.iter().zip(text.lines()).zip(&files) {
        // Key order as written in the contract (serde_json's map is sorted,
        // so check the raw text).
        let positions: Vec<usize> = KEYS.iter().map(|k| raw.find(&format!("\"{k}\":")).unwrap()).collect();
        assert!(positions.windows(2).all(|w| w[0] < w[1]), "key order: {raw}");
        assert_eq!(line.len(), KEYS.len(), "{raw}");
        assert_eq!(line["file"], path.display().to_string());
        let status = line["status"].as_str().unwrap();
        assert!(["tracking", "coasting", "lost"].contains(&status), "{raw}");
        for k in ["angle_deg", "offset_px", "width_px"] {
            if status == "lost" {
                assert!(line[k].is_null(), "{raw}");
            } else {
                assert!(line[k].as_f64().unwrap().is_finite(), "{raw}");
            }
        }
        assert!(line["measured"].is_boolean(), "{raw}");
        assert!(line["ms"].as_f64().unwrap() > 0.0, "{raw}");
    }
    let status: Vec<&str> = lines.iter().map(|l| l["status"].as_str().unwrap()).collect();
    // Three consistent detections confirm the track (acquire_frames = 3);
    // the tentative frames read "lost" but are measured.
    assert_eq!(&status[..3], &["lost", "lost", "tracking"], "{status:?}");
    assert!(lines[0]["measured"].as_bool().unwrap());
    assert!(status[2..].iter().all(|s| *s != "lost"), "{status:?}");
    // The truth of frame 7 (truth.csv): the filtered estimate is close.
    let truth = std::fs::read_to_string(dir.0.join("truth.csv")).unwrap();
    let row: Vec<f64> = truth
        .lines()
        .nth(8)
        .unwrap()
        .split(',')
        .skip(1)
        .take(2)
        .map(|v| v.parse().unwrap())
        .collect();
    let (a, o) = (
        lines[7]["angle_deg"].as_f64().unwrap(),
        lines[7]["offset_px"].as_f64().unwrap(),
    );
    assert!(
        (a - row[0]).abs() < 3.0 && (o - row[1]).abs() < 12.0,
        "{a} {o} vs {row:?}"
    );
}

#[test]
fn a_bad_file_gives_an_error_line_and_a_failing_exit() {
    let dir = TempDir::new("bad");
    let mut files = frames(&dir.0, 4);
    let bad = dir.0.join("not-an-image.png");
    std::fs::write(&bad, b"this is not a PNG").unwrap();
    files.insert(2, bad.clone());
    files.push(dir.0.join("missing.png"));
    let out = pipetrack(&["--json"], &files);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("2 file(s) failed"));
    let lines = json_lines(&out);
    assert_eq!(lines.len(), files.len());
    for (i, (line, path)) in lines.iter().zip(&files).enumerate() {
        assert_eq!(line["file"], path.display().to_string());
        if i == 2 || i == files.len() - 1 {
            assert_eq!(line.len(), 2, "{line:?}");
            assert!(!line["error"].as_str().unwrap().is_empty());
        } else {
            assert!(line.contains_key("status") && !line.contains_key("error"), "{line:?}");
        }
    }
    // The gap is a dropped frame: the track still confirms on the 3rd good frame.
    assert_eq!(lines[3]["status"], "tracking");
    assert_eq!(lines[4]["status"], "tracking");
}

#[test]
fn table_overlay_and_config() {
    let dir = TempDir::new("overlay");
    let files = frames(&dir.0, 7);
    let over = dir.0.join("overlay");
    let cfg = dir.0.join("c.toml");
    // Confirm on the first detection.
    std::fs::write(&cfg, "[vision]\nmethod = \"robust\"\n[tracker]\nacquire_frames = 1\n").unwrap();
    let out = pipetrack(
        &[
            "--fps",
            "15",
            "--config",
            cfg.to_str().unwrap(),
            "--overlay",
            over.to_str().unwrap(),
        ],
        &files,
    );
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<&str> = text.lines().collect();
    assert_eq!(rows.len(), files.len() + 1);
    assert!(rows[0].starts_with("file") && rows[0].contains("status"));
    assert!(rows[1].contains("tracking"), "{}", rows[1]);
    for f in &files {
        let png = over.join(f.file_name().unwrap());
        let img = image::open(&png).unwrap().into_rgb8();
        assert_eq!(img.dimensions(), (640, 480));
        // The filtered axis is drawn in cyan.
        assert!(img.pixels().any(|p| p.0 == [0, 220, 255]), "{}", png.display());
    }
    // A broken [tracker] section stops before any frame.
    std::fs::write(&cfg, "[tracker]\nacquire = 1\n").unwrap();
    let out = pipetrack(&["--config", cfg.to_str().unwrap()], &files);
    assert!(!out.status.success() && out.stdout.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).contains("acquire"));
    let out = pipetrack(&["--fps", "0"], &files);
    assert!(!out.status.success());
}
