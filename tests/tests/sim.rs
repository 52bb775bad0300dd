//! The closed-loop simulator with the four stage processes (`pipetrack
//! sim --fast`): the default scenario (the source study's pool, a straight
//! pipe, still water) and the pool with a 0.05 m/s cross current, each
//! asserted against the figures the project promises (README, "Simulator").
//!
//! Each run uses its own topic prefix and work directory, so the two run in
//! parallel with each other and with the system tests. The supervisor
//! inside [`run_live`] stops every stage it started when the run ends, also
//! when it fails (the `Fleet` is dropped on every path, its children also
//! get `PR_SET_PDEATHSIG`, so a panicking test takes them down too).

use std::time::Duration;

use pipetrack_sim::{run_live, LiveOptions, LiveReport, Pacing, Scenario};

fn run(file: &str) -> LiveReport {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../sim/scenarios")
        .join(file);
    let sc = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let work_dir = std::env::temp_dir().join(format!("pipetrack-simtest-{}-{}", std::process::id(), sc.name));
    let opts = LiveOptions {
        pacing: Pacing::Fast,
        bin_dir: Some(pipetrack_tests::stage_bin_dir().to_path_buf()),
        work_dir: work_dir.clone(),
        keep_trace: false,
        frame_timeout: Duration::from_secs(5),
        ..LiveOptions::default()
    };
    let r = run_live(&sc, &opts, &mut std::io::stderr(), &mut |_, _| {});
    let r = match r {
        Ok(r) => r,
        Err(e) => {
            print_logs(&work_dir);
            panic!("{e}");
        }
    };
    eprintln!("{}", r.to_json());
    eprint!("{}", pipetrack_sim::format_table(std::slice::from_ref(&r.run)));
    if !r.run.completed {
        print_logs(&work_dir);
    }
    let _ = std::fs::remove_dir_all(&work_dir);
    r
}

fn print_logs(dir: &std::path::Path) {
    if let Ok(entries) = std::fs::read_dir(dir.join("logs")) {
        for e in entries.flatten() {
            let text = std::fs::read_to_string(e.path()).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(20).collect();
            eprintln!("--- {} (last lines)", e.path().display());
            for l in tail.iter().rev() {
                eprintln!("{l}");
            }
        }
    }
}

/// Every frame went through the four processes and came back as a command
/// over the serial link.
fn assert_the_loop_was_closed(r: &LiveReport) {
    assert!(r.run.frames > 100, "{} frames", r.run.frames);
    assert_eq!(r.live.frames_published, r.run.frames);
    assert_eq!(r.live.frames_without_command, 0, "frames lost in the stages");
    assert_eq!(r.live.stage_restarts, 0);
    assert!(
        r.live.setpoints_received >= r.run.frames,
        "{} setpoints for {} frames",
        r.live.setpoints_received,
        r.run.frames
    );
    assert_eq!(r.live.leg_link_bad_frames, 0);
    assert_eq!(
        r.live.setpoint_waits_timed_out, 0,
        "frames whose setpoints the robot did not get"
    );
}

#[test]
fn default_pool_still_water_is_followed_to_the_end() {
    let r = run("pool-straight.toml");
    assert_the_loop_was_closed(&r);
    assert!(r.run.completed, "did not reach the far end");
    assert!(
        r.run.cross_track_rms_m <= 0.03,
        "cross-track RMS {}",
        r.run.cross_track_rms_m
    );
    assert!(r.run.heading_rms_deg <= 3.0, "heading RMS {}", r.run.heading_rms_deg);
    assert_eq!(r.run.lost_events, 0);
    assert!(r.run.detection_hit_rate >= 0.95, "{}", r.run.detection_hit_rate);
    assert!(r.run.distance_along_pipe_m >= 1.9, "{}", r.run.distance_along_pipe_m);
}

#[test]
fn pool_with_a_cross_current_is_followed_to_the_end() {
    let r = run("pool-current.toml");
    assert_the_loop_was_closed(&r);
    assert!(r.run.completed, "did not reach the far end");
    assert!(
        r.run.cross_track_rms_m <= 0.05,
        "cross-track RMS {}",
        r.run.cross_track_rms_m
    );
    assert_eq!(r.run.lost_events, 0);
}

/// Ctrl-C (SIGINT) on `pipetrack sim` with two scenarios stops the whole
/// run: the first scenario's figures so far are printed, the second never
/// starts, and the exit status says the run did not finish.
#[test]
fn a_termination_request_stops_the_whole_run() {
    use std::process::{Command, Stdio};
    use std::time::Instant;

    /// The running simulator and its output directory: on drop, also when
    /// the test fails, the simulator is killed (its stages follow it: they
    /// run with `PR_SET_PDEATHSIG`) and the directory removed.
    struct Run {
        child: std::process::Child,
        out: std::path::PathBuf,
    }
    impl Drop for Run {
        fn drop(&mut self) {
            let _ = self.child.kill();
            let _ = self.child.wait();
            let _ = std::fs::remove_dir_all(&self.out);
        }
    }

    let scenarios = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/scenarios");
    let out = std::env::temp_dir().join(format!("pipetrack-simint-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let bin = pipetrack_tests::stage_bin_dir();
    let child = Command::new(bin.join("pipetrack"))
        .arg("sim")
        .arg("--scenario")
        .arg(scenarios.join("pool-straight.toml"))
        .arg(scenarios.join("pool-current.toml"))
        .arg("--bin-dir")
        .arg(bin)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start pipetrack sim");
    let mut sim = Run {
        child,
        out: out.clone(),
    };
    // Wait until the first scenario's stages are running, then interrupt.
    let started = Instant::now();
    let logs = out.join("pool-straight-stages").join("logs");
    while !logs.is_dir() && started.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(2));
    // SAFETY: kill(2) on the child's own pid.
    assert_eq!(unsafe { libc::kill(sim.child.id() as libc::pid_t, libc::SIGINT) }, 0);
    let asked = Instant::now();
    let status = loop {
        if let Some(s) = sim.child.try_wait().expect("wait for pipetrack sim") {
            break s;
        }
        assert!(
            asked.elapsed() < Duration::from_secs(20),
            "pipetrack sim still running 20 s after SIGINT"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut stdout = String::new();
    let mut stderr = String::new();
    use std::io::Read;
    let _ = sim.child.stdout.take().map(|mut s| s.read_to_string(&mut stdout));
    let _ = sim.child.stderr.take().map(|mut s| s.read_to_string(&mut stderr));
    let second_started = out.join("pool-current-stages").exists();
    assert!(!status.success(), "exit status {status:?}\n{stderr}");
    assert!(
        stderr.contains("interrupted during scenario pool-straight; 1 later scenario(s) not run"),
        "{stderr}"
    );
    assert!(
        stdout.contains("pool-straight"),
        "no row for the interrupted scenario:\n{stdout}"
    );
    assert!(!stdout.contains("pool-current") && !second_started, "{stdout}");
}
