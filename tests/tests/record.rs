//! A `--fast` simulation recorded to MCAP by `pipetrack record` (a separate
//! process, as `pipetrack sim --record` runs it), then read back with the
//! `mcap` Python library (`tests/python/check_mcap.py`): every channel is
//! present with its JSON schema, the per-frame channels hold one message per
//! frame of the run (images: minus the drops the recorder reports in the
//! file), log times increase per channel, every image is a JPEG.
//!
//! Needs `python3` with `mcap` (`pip install mcap`). Without it the test
//! says so and returns (the README's test command needs only the Rust
//! toolchain), unless `PIPETRACK_REQUIRE_MCAP=1` is set, as `.ci/run` does
//! after installing it: then a missing library fails the test.
//! The simulator stops the recorder and every stage it started, also when
//! the run fails; the file is removed at the end.
//!
//! Then a raw recording replayed by `pipetrack replay`, and its
//! `pipetrack report` (this one needs no Python).

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use pipetrack_sim::{run_live, LiveOptions, Pacing, Scenario};

/// Whether `python3` can import `mcap`.
fn python_mcap() -> bool {
    Command::new("python3")
        .args(["-c", "import mcap"])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn a_recorded_simulation_reads_back_with_the_mcap_python_library() {
    if !python_mcap() {
        assert!(
            std::env::var_os("PIPETRACK_REQUIRE_MCAP").is_none(),
            "PIPETRACK_REQUIRE_MCAP is set but python3 cannot import mcap (pip install mcap)"
        );
        eprintln!("SKIPPED: python3 cannot import mcap (pip install mcap); set PIPETRACK_REQUIRE_MCAP=1 to require it");
        return;
    }
    let sc = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/scenarios/pool-straight.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("pipetrack-recordtest-{}", std::process::id()));
    let file = dir.join("run.mcap");
    std::fs::create_dir_all(&dir).unwrap();
    let opts = LiveOptions {
        pacing: Pacing::Fast,
        duration_s: Some(8.0),
        bin_dir: Some(pipetrack_tests::stage_bin_dir().to_path_buf()),
        work_dir: dir.join("stages"),
        keep_trace: false,
        frame_timeout: Duration::from_secs(5),
        record: Some(file.clone()),
        ..LiveOptions::default()
    };
    let r = run_live(&sc, &opts, &mut std::io::stderr(), &mut |_, _| {}).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.live.frames_without_command, 0);
    assert!(r.run.frames >= 200, "{} frames", r.run.frames);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/check_mcap.py");
    let out = Command::new("python3")
        .arg(&script)
        .arg(&file)
        .arg("--frames")
        .arg(r.run.frames.to_string())
        .output()
        .expect("run python3");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stdout}{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
    assert!(out.status.success(), "check_mcap.py failed: {stdout}{stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    let images = v["counts"]["/camera/image"].as_u64().unwrap();
    assert!(
        images as f64 >= 0.9 * r.run.frames as f64,
        "the recorder dropped too many frames: {images} of {}",
        r.run.frames
    );
}

/// A `--fast` simulation recorded with raw frames, replayed by `pipetrack
/// replay` (vision with each frame's recorded hint, then the tracker, with
/// the configuration stored in the file): every detection and every track
/// state comes out exactly as the live run recorded it. `pipetrack detect`
/// reads the same file, one result per recorded frame.
#[test]
fn a_raw_recording_replays_to_the_same_detections_and_track() {
    let sc = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/scenarios/pool-current.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("pipetrack-replaytest-{}", std::process::id()));
    let file = dir.join("run.mcap");
    std::fs::create_dir_all(&dir).unwrap();
    let opts = LiveOptions {
        pacing: Pacing::Fast,
        duration_s: Some(5.0),
        bin_dir: Some(pipetrack_tests::stage_bin_dir().to_path_buf()),
        work_dir: dir.join("stages"),
        keep_trace: false,
        frame_timeout: Duration::from_secs(5),
        record: Some(file.clone()),
        record_raw: true,
        ..LiveOptions::default()
    };
    let r = run_live(&sc, &opts, &mut std::io::stderr(), &mut |_, _| {}).unwrap_or_else(|e| panic!("{e}"));
    let pipetrack = pipetrack_tests::stage_bin_dir().join("pipetrack");
    let out = Command::new(&pipetrack)
        .arg("replay")
        .arg(&file)
        .arg("--json")
        .output()
        .expect("run pipetrack replay");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let detect = Command::new(&pipetrack)
        .arg("detect")
        .arg("--json")
        .arg(&file)
        .output()
        .expect("run pipetrack detect");
    let report = Command::new(&pipetrack)
        .arg("report")
        .arg(&file)
        .arg("--json")
        .arg("--out")
        .arg(dir.join("report"))
        .output()
        .expect("run pipetrack report");
    let page = std::fs::read_to_string(dir.join("report/report.html")).unwrap_or_default();
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("{stdout}{stderr}");
    assert!(out.status.success(), "pipetrack replay failed: {stdout}{stderr}");
    // The report, from the file alone, gives the simulator's own figures.
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let rep: serde_json::Value = serde_json::from_slice(&report.stdout).expect("one JSON object");
    let close = |k: &str, want: f64| {
        let got = rep[k].as_f64().unwrap_or_else(|| panic!("no {k} in {rep}"));
        assert!(
            (got - want).abs() <= 1e-6 * want.abs().max(1.0),
            "{k}: report {got}, simulator {want}"
        );
    };
    assert_eq!(rep["frames"].as_u64(), Some(r.run.frames as u64));
    close("tracking_percent", r.run.tracking_fraction * 100.0);
    close("cross_track_rms_cm", r.run.cross_track_rms_m * 100.0);
    close("heading_rms_deg", r.run.heading_rms_deg);
    close("detection_hit_percent", r.run.detection_hit_rate * 100.0);
    assert_eq!(
        page.matches("data:image/png;base64,").count(),
        5,
        "report.html holds the five plots"
    );
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).expect("one JSON object");
    let n = |k: &str| v[k].as_u64().unwrap_or_else(|| panic!("no {k} in {v}"));
    assert_eq!(v["parameters"], "recording", "the stored configuration is used");
    assert_eq!(v["images"], "raw");
    // Every frame of the run was detected live; the recorder may drop
    // images (counted): the rest are compared.
    assert_eq!(
        n("detections_compared") + n("detections_without_image"),
        r.run.frames as u64
    );
    assert!(n("detections_compared") as f64 >= 0.5 * r.run.frames as f64, "{v}");
    assert_eq!(n("detections_identical"), n("detections_compared"), "{v}");
    assert_eq!(n("tracks_compared"), r.run.frames as u64, "{v}");
    assert_eq!(n("tracks_identical"), n("tracks_compared"), "{v}");
    // detect: one line per recorded frame, named FILE.mcap#k.
    assert!(detect.status.success(), "{}", String::from_utf8_lossy(&detect.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&detect.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len() as u64, n("frames"));
    assert!(
        lines[0]["file"].as_str().unwrap().ends_with("run.mcap#0"),
        "{}",
        lines[0]
    );
    assert!(lines.iter().filter(|l| l["pipe_found"] == true).count() as f64 >= 0.9 * lines.len() as f64);
}
