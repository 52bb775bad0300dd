//! `pipetrack detect` end to end: the JSON-lines contract of
//! docs/CONVENTIONS.md (keys, their order, types and nulls), files that
//! cannot be read (an error line each, the others processed in order, a
//! non-zero exit at the end), grayscale and odd-sized images, `--overlay`
//! and `--method paper`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A temporary folder removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("pipetrack-cli-detect-{tag}-{}", std::process::id()));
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

fn real(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/real").join(name)
}

fn pipetrack(args: &[&str], files: &[PathBuf]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pipetrack"))
        .arg("detect")
        .args(args)
        .args(files)
        .output()
        .expect("run pipetrack")
}

/// The keys of a JSON object line, in the order they appear in the text.
fn keys_in_order(line: &str) -> Vec<String> {
    let value: serde_json::Value = serde_json::from_str(line).unwrap();
    let obj = value.as_object().unwrap();
    let mut keys: Vec<(usize, String)> = obj
        .keys()
        .map(|k| (line.find(&format!("\"{k}\":")).expect("key in text"), k.clone()))
        .collect();
    keys.sort();
    keys.into_iter().map(|(_, k)| k).collect()
}

#[test]
fn json_lines_follow_the_contract_and_bad_files_do_not_stop_the_rest() {
    let tmp = TempDir::new("json");
    // A grayscale, odd-sized copy of a real photo; an empty file; a text file.
    let gray = tmp.0.join("gray_odd.png");
    let img = image::open(real("arash_video_222025.jpg")).unwrap().into_luma8();
    image::imageops::crop_imm(&img, 0, 0, img.width() - 1, img.height() - 3)
        .to_image()
        .save(&gray)
        .unwrap();
    let empty = tmp.0.join("empty.png");
    std::fs::write(&empty, b"").unwrap();
    let text = tmp.0.join("notes.jpg");
    std::fs::write(&text, b"not an image").unwrap();
    let missing = tmp.0.join("missing.png");
    let files = vec![
        real("arash_video_222025.jpg"),
        empty.clone(),
        real("bwsi_pool_lanes_5.jpg"),
        text.clone(),
        gray.clone(),
        missing.clone(),
    ];
    let out = pipetrack(&["--json"], &files);
    assert!(!out.status.success(), "three files failed: the exit status must say so");
    let stdout = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), files.len(), "one line per input, in order:\n{stdout}");
    let contract = [
        "file",
        "pipe_found",
        "angle_deg",
        "offset_px",
        "width_px",
        "confidence",
        "edges",
        "ms",
    ];
    for (line, file) in lines.iter().zip(&files) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert_eq!(v["file"], file.display().to_string());
        if [&empty, &text, &missing].contains(&file) {
            assert_eq!(keys_in_order(line), ["file", "error"], "{line}");
            assert!(!v["error"].as_str().unwrap().is_empty());
            continue;
        }
        assert_eq!(keys_in_order(line), contract, "{line}");
        assert!(v["ms"].as_f64().unwrap() > 0.0);
        let conf = v["confidence"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&conf));
        if v["pipe_found"].as_bool().unwrap() {
            assert!(
                v["angle_deg"].as_f64().is_some_and(|a| a > -90.0 && a <= 90.0),
                "{line}"
            );
            let edges = v["edges"].as_array().unwrap();
            assert_eq!(edges.len(), 2);
            assert!(edges.iter().all(|e| e.as_array().unwrap().len() == 4));
        } else {
            for k in ["angle_deg", "offset_px", "width_px"] {
                assert!(v[k].is_null(), "{k} must be null without a pipe: {line}");
            }
            assert!(v["edges"].as_array().unwrap().is_empty());
        }
    }
    // The fouled pipeline is horizontal (label 90°, i.e. −90 ≡ 90), in colour
    // and in the grayscale odd-sized copy; the pool lanes are no pipe.
    for i in [0, 4] {
        let v: serde_json::Value = serde_json::from_str(lines[i]).unwrap();
        assert!(v["pipe_found"].as_bool().unwrap(), "{}", lines[i]);
        let a = v["angle_deg"].as_f64().unwrap();
        assert!((a.abs() - 90.0).abs() <= 8.0, "{}", lines[i]);
    }
    let lanes: serde_json::Value = serde_json::from_str(lines[2]).unwrap();
    assert_eq!(lanes["pipe_found"], false, "{}", lines[2]);
}

#[test]
fn overlay_and_paper_method() {
    let tmp = TempDir::new("overlay");
    let dir = tmp.0.join("ov");
    let files = vec![
        real("arash_web_oip_seabed.jpg"),
        real("subpipe_figtile_c0_1693574119.jpg"),
    ];
    let out = pipetrack(&["--method", "paper", "--overlay", dir.to_str().unwrap()], &files);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.lines().next().unwrap().starts_with("file"), "{table}");
    assert_eq!(table.lines().count(), 3);
    for f in &files {
        let png = dir.join(format!("{}.png", f.file_stem().unwrap().to_string_lossy()));
        let (img, src) = (image::open(&png).unwrap(), image::open(f).unwrap());
        assert_eq!(
            (img.width(), img.height()),
            (src.width(), src.height()),
            "{}",
            png.display()
        );
    }
    let bad = pipetrack(&["--method", "fancy"], &files);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("fancy"));
}
