//! System tests: the real stage binaries under the real supervisor, with the
//! fake camera (synthetic source) and the fake leg controller (on a pseudo
//! terminal inside the supervisor).
//!
//! The binaries are found (and built if needed) by
//! [`pipetrack_tests::stage_bin_dir`].
//!
//! Each test: writes a config with its own iceoryx2 prefix (so tests run in
//! parallel), starts `pipetrack-supervisor up` in a new process group, and
//! watches the topics from its own iceoryx2 node. [`Pipeline`]'s `Drop`
//! stops the group (SIGTERM, then SIGKILL) even when the test fails, and
//! prints the stages' logs on failure. Every wait is bounded.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use pipetrack_capture::config::SyntheticConfig;
use pipetrack_capture::synthetic::pipe_at;
use pipetrack_common::iceoryx2::prelude::Node;
use pipetrack_common::ipc::{monotonic_ns, open_node, Inlet, Ipc};
use pipetrack_common::topics::{
    heartbeat_service_name, service_name, Heartbeat, LegStatus, SafeReason, StageId, COMMANDS, HEARTBEAT, LEGS, TRACK,
};
use pipetrack_common::{CameraModel, MotionCommand, MotionMode, TrackState, TrackStatus};

/// `target/<profile>`, with the stage binaries built.
fn bin_dir() -> &'static Path {
    pipetrack_tests::stage_bin_dir()
}

/// A unique prefix for this test.
fn prefix(name: &str) -> String {
    format!("t{}-{name}", std::process::id())
}

/// The synthetic camera settings every test uses (small frames: several
/// pipelines run at once on two shared cores).
fn camera() -> SyntheticConfig {
    SyntheticConfig {
        width: 320,
        height: 240,
        seed: 7,
        offset_amplitude_px: 160.0,
        angle_amplitude_deg: 10.0,
        period_s: 4.0,
        ..SyntheticConfig::default()
    }
}

/// The supervisor and its children, stopped (whole process group) on drop.
struct Pipeline {
    child: Child,
    dir: PathBuf,
    prefix: String,
}

impl Pipeline {
    /// Writes the config into a fresh temp dir and starts the supervisor,
    /// with the synthetic camera of [`camera`].
    fn start(name: &str) -> Pipeline {
        let c = camera();
        let capture = format!(
            r#"
[capture]
source = "synthetic"
fps = 30.0

[capture.synthetic]
width = {w}
height = {h}
seed = {seed}
offset_amplitude_px = {oa}
angle_amplitude_deg = {aa}
period_s = {p}
"#,
            w = c.width,
            h = c.height,
            seed = c.seed,
            oa = c.offset_amplitude_px,
            aa = c.angle_amplitude_deg,
            p = c.period_s,
        );
        Self::start_with(name, &capture)
    }

    /// [`start`](Self::start) with `capture` as the `[capture]` sections.
    fn start_with(name: &str, capture: &str) -> Pipeline {
        let prefix = prefix(name);
        let dir = std::env::temp_dir().join(format!("pipetrack-system-{prefix}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let c = camera();
        let config = format!(
            r#"
[topics]
prefix = "{prefix}"
heartbeat_ms = 100

[supervisor]
# Longer than the fail-safe timeout, so a killed stage is gone long
# enough for motion's fail-safe to trigger (a quicker restart would hide it).
restart_min_ms = 300
restart_max_ms = 1000
stop_timeout_ms = 1500
fake_legs = true
show_every_ms = 0
log_dir = "{log}"
{capture}
[camera]
width = {w}
height = {h}

[motion.link]
track_timeout_ms = 200
"#,
            log = dir.join("logs").display(),
            w = c.width,
            h = c.height,
        );
        let cfg_path = dir.join("pipetrack.toml");
        std::fs::write(&cfg_path, config).unwrap();
        let out = std::fs::File::create(dir.join("supervisor.log")).unwrap();
        let child = Command::new(bin_dir().join("pipetrack-supervisor"))
            .args(["up", "--config"])
            .arg(&cfg_path)
            .stdin(Stdio::null())
            .stdout(out.try_clone().unwrap())
            .stderr(out)
            .process_group(0)
            .spawn()
            .expect("start pipetrack-supervisor");
        Pipeline { child, dir, prefix }
    }

    fn logs(&self) -> String {
        let mut s = String::new();
        for f in [
            "supervisor.log",
            "logs/capture.log",
            "logs/vision.log",
            "logs/tracker.log",
            "logs/motion.log",
        ] {
            let text = std::fs::read_to_string(self.dir.join(f)).unwrap_or_default();
            let tail: Vec<&str> = text.lines().rev().take(25).collect();
            s.push_str(&format!("---- {f}\n"));
            for l in tail.into_iter().rev() {
                s.push_str(l);
                s.push('\n');
            }
        }
        s
    }
}

impl Pipeline {
    /// Ctrl-C equivalent: SIGTERM to the supervisor alone; returns its exit
    /// status (bounded wait: `None` if it did not exit within 5 s).
    fn terminate(&mut self) -> Option<std::process::ExitStatus> {
        // SAFETY: signalling our child.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let until = Instant::now() + Duration::from_secs(5);
        while Instant::now() < until {
            if let Ok(Some(st)) = self.child.try_wait() {
                return Some(st);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

fn alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks for existence.
    unsafe { libc::kill(pid as libc::pid_t, 0) == 0 }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        let pgid = self.child.id() as libc::pid_t;
        // SAFETY: signalling our own process group; no memory involved.
        unsafe { libc::kill(-pgid, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(4);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        // Whatever is left of the group (a stuck stage, a stage that had
        // not yet noticed): gone now.
        // SAFETY: as above.
        unsafe { libc::kill(-pgid, libc::SIGKILL) };
        let _ = self.child.wait();
        if std::thread::panicking() {
            eprintln!("logs of {}:\n{}", self.prefix, self.logs());
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// The test's own view of the topics.
struct Observer {
    _node: Node<Ipc>,
    commands: Inlet<MotionCommand>,
    legs: Inlet<LegStatus>,
    track: Inlet<TrackState>,
    beats: Vec<(StageId, Inlet<Heartbeat>)>,
}

impl Observer {
    fn new(prefix: &str) -> Observer {
        pipetrack_common::iceoryx2::prelude::set_log_level(pipetrack_common::iceoryx2::prelude::LogLevel::Error);
        let (node, _) = open_node(&format!("{prefix}/test"), None).unwrap();
        let commands = Inlet::create(&node, &service_name(prefix, &COMMANDS), &COMMANDS).unwrap();
        let legs = Inlet::create(&node, &service_name(prefix, &LEGS), &LEGS).unwrap();
        let track = Inlet::create(&node, &service_name(prefix, &TRACK), &TRACK).unwrap();
        let beats = StageId::ALL
            .iter()
            .map(|&s| {
                (
                    s,
                    Inlet::create(&node, &heartbeat_service_name(prefix, s), &HEARTBEAT).unwrap(),
                )
            })
            .collect();
        Observer {
            _node: node,
            commands,
            legs,
            track,
            beats,
        }
    }

    /// The pid in the newest heartbeat of `stage` that is not `not`.
    fn pid_of(&self, stage: StageId, not: Option<u32>, timeout: Duration) -> u32 {
        let inlet = &self.beats.iter().find(|(s, _)| *s == stage).unwrap().1;
        let until = Instant::now() + timeout;
        while Instant::now() < until {
            if let Ok(Some((hb, _))) = inlet.latest() {
                if Some(hb.pid) != not {
                    return hb.pid;
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!("no heartbeat from {} within {timeout:?}", stage.name());
    }
}

/// Waits (bounded) until motion follows the pipe: a Follow command and a
/// legs status that is not in the safe state, with the link up.
fn wait_until_following(obs: &Observer, p: &Pipeline, timeout: Duration) {
    let until = Instant::now() + timeout;
    let (mut follow, mut ok_legs) = (false, false);
    while Instant::now() < until && !(follow && ok_legs) {
        while let Ok(Some(c)) = obs.commands.receive() {
            follow |= c.mode == MotionMode::Follow;
        }
        while let Ok(Some(l)) = obs.legs.receive() {
            ok_legs = l.link_up && !l.safe;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(follow && ok_legs, "not following within {timeout:?}\n{}", p.logs());
}

#[test]
fn a_recorded_dive_replays_through_the_running_stages() {
    // One sway period of the test camera (4 s, 120 frames, JPEG as
    // `pipetrack record` writes by default), so that looping it is seamless.
    let cam = camera();
    let mut source = pipetrack_capture::synthetic::SyntheticSource::new(&cam, 30.0);
    let n = (cam.period_s * 30.0).round() as u64;
    let frames: Vec<_> = (0..n)
        .map(|k| {
            let t = 100.0 + k as f64 / 30.0;
            let mut f = source.render_at(t, k).frame.clone();
            f.meta.timestamp_ns = (t * 1e9) as u64;
            f
        })
        .collect();
    let dir = std::env::temp_dir().join(format!("pipetrack-replaytest-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("dive.mcap");
    pipetrack_recorder::write_frames(&file, &frames, false).unwrap();
    let capture = format!(
        "\n[capture]\nsource = \"replay\"\n\n[capture.replay]\npath = \"{}\"\nrealtime = true\nlooped = true\n",
        file.display()
    );
    let p = Pipeline::start_with("replay", &capture);
    let obs = Observer::new(&p.prefix);
    wait_until_following(&obs, &p, Duration::from_secs(15));
    // 4 s of replay: commands at the recording's rate, the track on the pipe.
    let until = Instant::now() + Duration::from_secs(4);
    let (mut commands, mut tracking, mut tracks) = (0, 0, 0);
    while Instant::now() < until {
        while let Ok(Some(_)) = obs.commands.receive() {
            commands += 1;
        }
        while let Ok(Some(t)) = obs.track.receive() {
            tracks += 1;
            tracking += usize::from(t.status == TrackStatus::Tracking);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    drop(p);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(commands >= 60, "{commands} commands in 4 s of a 30 fps replay");
    assert!(
        tracking as f64 >= 0.8 * tracks as f64,
        "{tracking} of {tracks} tracking"
    );
}

#[test]
fn leg_commands_arrive_and_follow_the_pipe() {
    let p = Pipeline::start("follow");
    let obs = Observer::new(&p.prefix);
    wait_until_following(&obs, &p, Duration::from_secs(15));
    let cam = camera();
    // One full sway of the pipe: both sides of the image.
    let until = Instant::now() + Duration::from_secs_f64(cam.period_s);
    let mut tracks = Vec::new();
    let mut commands = Vec::new();
    let mut legs = Vec::new();
    while Instant::now() < until {
        while let Ok(Some(t)) = obs.track.receive() {
            tracks.push(t);
        }
        while let Ok(Some(c)) = obs.commands.receive() {
            commands.push(c);
        }
        while let Ok(Some(l)) = obs.legs.receive() {
            legs.push(l);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    // ~30 fps end to end (the synthetic camera's rate), allowing for load.
    assert!(
        commands.len() as f64 >= 0.6 * 30.0 * cam.period_s,
        "{} commands",
        commands.len()
    );
    // The tracker's offset follows the pipe in the frames.
    let tracked: Vec<_> = tracks.iter().filter(|t| t.status == TrackStatus::Tracking).collect();
    assert!(
        tracked.len() as f64 >= 0.8 * tracks.len() as f64,
        "{} of {} tracking",
        tracked.len(),
        tracks.len()
    );
    let close = tracked
        .iter()
        .filter(|t| {
            let (_, off) = pipe_at(&cam, t.timestamp_ns as f64 * 1e-9);
            (t.offset_px as f64 - off).abs() < 20.0
        })
        .count();
    assert!(
        close as f64 >= 0.9 * tracked.len() as f64,
        "{close} of {} within 20 px",
        tracked.len()
    );
    // The commands' cross-track error is the pipe's, through the camera
    // model of the configuration (same size as the frames).
    let model = CameraModel {
        width: cam.width,
        height: cam.height,
        ..CameraModel::default()
    };
    let follow: Vec<_> = commands.iter().filter(|c| c.mode == MotionMode::Follow).collect();
    assert!(
        follow.len() as f64 >= 0.8 * commands.len() as f64,
        "{} of {} in follow",
        follow.len(),
        commands.len()
    );
    let (mut near, mut sides, mut right_side) = (0, 0, 0);
    for c in &follow {
        let (angle, off) = pipe_at(&cam, c.timestamp_ns as f64 * 1e-9);
        let line = model.image_axis_to_floor(angle, off).expect("pipe on the floor");
        if (c.cross_track_m as f64 - line.lateral_m).abs() < 0.03 {
            near += 1;
        }
        if line.lateral_m.abs() > 0.05 {
            sides += 1;
            if (c.cross_track_m > 0.0) == (line.lateral_m > 0.0) {
                right_side += 1;
            }
        }
    }
    assert!(
        near as f64 >= 0.9 * follow.len() as f64,
        "{near} of {} cross-track errors within 3 cm",
        follow.len()
    );
    assert!(sides >= 20, "{sides} commands with the pipe clearly to one side");
    assert!(
        right_side as f64 >= 0.95 * sides as f64,
        "{right_side} of {sides} on the pipe's side"
    );
    // The leg controller answered, and the commands reached the port.
    let last = legs.last().expect("legs status");
    assert!(last.link_up && !last.safe && last.status_replies > 10, "{last:?}");
    let first = legs.first().unwrap();
    assert!(last.commands_sent > first.commands_sent + 50, "{first:?} → {last:?}");
    let lat_ms = (last.last_command_write_ns - last.last_command_capture_ns) as f64 * 1e-6;
    assert!(lat_ms > 0.0 && lat_ms < 200.0, "capture → serial write {lat_ms} ms");
    // A clean stop: SIGTERM to the supervisor stops every stage, exit 0.
    let pids: Vec<u32> = StageId::ALL
        .iter()
        .map(|&s| obs.pid_of(s, None, Duration::from_secs(1)))
        .collect();
    let mut p = p;
    let st = p.terminate().expect("supervisor stopped within 5 s");
    assert!(st.success(), "{st:?}\n{}", p.logs());
    assert!(
        pids.iter().all(|&pid| !alive(pid)),
        "a stage outlived the supervisor: {pids:?}"
    );
}

/// Kills `stage` with SIGKILL while motion follows; checks the safe state
/// within 250 ms, the restart and the resumption within 1 s.
fn kill_and_recover(stage: StageId, name: &str) {
    let p = Pipeline::start(name);
    let obs = Observer::new(&p.prefix);
    wait_until_following(&obs, &p, Duration::from_secs(15));
    let old = obs.pid_of(stage, None, Duration::from_secs(2));
    // Drain, then kill.
    while let Ok(Some(_)) = obs.legs.receive() {}
    while let Ok(Some(_)) = obs.commands.receive() {}
    let t0 = monotonic_ns();
    // SAFETY: sending a signal to the stage's pid.
    assert_eq!(unsafe { libc::kill(old as libc::pid_t, libc::SIGKILL) }, 0);
    let mut safe_ms = None;
    let mut resumed_ms = None;
    let mut cleared_ms = None;
    let until = Instant::now() + Duration::from_secs(3);
    while Instant::now() < until && (safe_ms.is_none() || resumed_ms.is_none() || cleared_ms.is_none()) {
        let now_ms = |t: u64| t.saturating_sub(t0) as f64 * 1e-6;
        while let Ok(Some(l)) = obs.legs.receive() {
            if l.safe && safe_ms.is_none() {
                assert_eq!(l.reason(), Some(SafeReason::StaleTrack), "{l:?}");
                safe_ms = Some(now_ms(l.timestamp_ns));
            } else if !l.safe && safe_ms.is_some() && cleared_ms.is_none() {
                cleared_ms = Some(now_ms(l.timestamp_ns));
            }
        }
        while let Ok(Some(c)) = obs.commands.receive() {
            // A command for a frame captured after the kill.
            if c.timestamp_ns > t0 && resumed_ms.is_none() && safe_ms.is_some() {
                resumed_ms = Some(now_ms(monotonic_ns()));
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let safe_ms = safe_ms.unwrap_or_else(|| panic!("motion never went safe\n{}", p.logs()));
    eprintln!(
        "kill -9 {}: safe after {safe_ms:.0} ms, commands again after {resumed_ms:?} ms, fail-safe cleared after {cleared_ms:?} ms",
        stage.name()
    );
    assert!(safe_ms <= 250.0, "safe state after {safe_ms} ms\n{}", p.logs());
    let resumed = resumed_ms.unwrap_or_else(|| panic!("commands never resumed\n{}", p.logs()));
    let cleared = cleared_ms.unwrap_or_else(|| panic!("fail-safe never cleared\n{}", p.logs()));
    assert!(
        resumed <= 1000.0 && cleared <= 1000.0,
        "resumed {resumed} ms, cleared {cleared} ms\n{}",
        p.logs()
    );
    let new = obs.pid_of(stage, Some(old), Duration::from_secs(2));
    assert_ne!(new, old);
}

#[test]
fn kill_9_vision_safe_state_restart_and_resume() {
    kill_and_recover(StageId::Vision, "kill-vision");
}

#[test]
fn kill_9_tracker_safe_state_restart_and_resume() {
    kill_and_recover(StageId::Tracker, "kill-tracker");
}

#[test]
fn kill_9_capture_safe_state_restart_and_resume() {
    kill_and_recover(StageId::Capture, "kill-capture");
}

#[test]
fn a_config_error_is_a_clear_message_and_a_failure() {
    let dir = std::env::temp_dir().join(format!("pipetrack-system-{}", prefix("badcfg")));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("bad.toml");
    std::fs::write(
        &cfg,
        format!(
            "[topics]\nprefix = \"{}\"\n[tracker]\ngate_chi2 = -1.0\n[vision]\nmethd = \"robust\"\n",
            prefix("badcfg")
        ),
    )
    .unwrap();
    let run = |bin: &str, args: &[&str]| {
        let mut cmd = Command::new(bin_dir().join(bin));
        cmd.args(args).arg("--config").arg(&cfg).stdin(Stdio::null());
        let t = Instant::now();
        let out = cmd.output().unwrap();
        assert!(t.elapsed() < Duration::from_secs(10));
        (out.status, String::from_utf8_lossy(&out.stderr).to_string())
    };
    // The supervisor checks every stage before starting any, and stops at the first error.
    let (status, err) = run("pipetrack-supervisor", &["up"]);
    assert!(!status.success(), "{err}");
    assert!(
        err.contains("bad.toml") && err.contains("[vision]") && err.contains("methd"),
        "{err}"
    );
    // A stage on its own says the same.
    let (status, err) = run("pipetrack-vision", &[]);
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("methd"), "{err}");
    let (status, err) = run("pipetrack-tracker", &[]);
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(err.contains("gate_chi2") && err.contains("bad.toml"), "{err}");
    // A missing file, a syntax error.
    let missing = dir.join("absent.toml");
    let out = Command::new(bin_dir().join("pipetrack-motion"))
        .arg("--config")
        .arg(&missing)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read"));
    std::fs::write(&cfg, "[capture\n").unwrap();
    let (status, err) = run("pipetrack-capture", &[]);
    assert_eq!(status.code(), Some(1));
    assert!(err.contains("invalid TOML"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_deployed_configs_pass_every_stage_check() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dev = root.join("deploy/pipetrack.toml");
    let robot = root.join("deploy/robot.toml");
    let iox = format!(
        "topics.iceoryx2_config={:?}",
        root.join("deploy/iceoryx2.toml").display().to_string()
    );
    for stage in StageId::ALL {
        let bin = bin_dir().join(format!("pipetrack-{}", stage.name()));
        let mut runs = vec![vec![
            "--config".to_string(),
            dev.display().to_string(),
            "--check".into(),
        ]];
        let mut robot_run = vec![
            "--config".to_string(),
            robot.display().to_string(),
            "--set".into(),
            iox.clone(),
            "--check".into(),
        ];
        if stage == StageId::Capture {
            // This build has no V4L2 support; the camera section is still parsed and checked.
            robot_run.extend(["--set".to_string(), "capture.source=\"synthetic\"".to_string()]);
        }
        runs.push(robot_run);
        for args in runs {
            let out = Command::new(&bin).args(&args).output().unwrap();
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success() && text.contains("config ok"),
                "{} {args:?}: {}",
                stage.name(),
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    // The robot config without that override names the missing feature.
    let out = Command::new(bin_dir().join("pipetrack-capture"))
        .args(["--config", &robot.display().to_string(), "--set", &iox, "--check"])
        .output()
        .unwrap();
    if !out.status.success() {
        assert!(String::from_utf8_lossy(&out.stderr).contains("`camera` feature"));
    }
}

#[test]
fn the_systemd_units_pass_systemd_analyze_verify() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = Command::new("bash")
        .arg(root.join("deploy/verify-units.sh"))
        .arg(bin_dir())
        .output()
        .expect("run deploy/verify-units.sh (needs systemd-analyze: apt-get install systemd)");
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_stage_reports_ready_and_watchdog_to_systemd_and_stops_on_sigterm() {
    use std::os::unix::net::UnixDatagram;
    let dir = std::env::temp_dir().join(format!("pipetrack-system-{}", prefix("notify")));
    std::fs::create_dir_all(&dir).unwrap();
    let sock_path = dir.join("notify.sock");
    let _ = std::fs::remove_file(&sock_path);
    let sock = UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, format!("[topics]\nprefix = \"{}\"\n", prefix("notify"))).unwrap();
    /// Kills and reaps the child on drop (test failure included).
    struct Reaped(std::process::Child);
    impl Drop for Reaped {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut child = Reaped(
        Command::new(bin_dir().join("pipetrack-tracker"))
            .arg("--config")
            .arg(&cfg)
            .env("NOTIFY_SOCKET", &sock_path)
            .env("WATCHDOG_USEC", "200000")
            .stdin(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut got = Vec::new();
    let mut buf = [0u8; 512];
    let t0 = Instant::now();
    // READY, then watchdog pings (every ≤ 100 ms for a 200 ms watchdog) while idle.
    while t0.elapsed() < Duration::from_secs(5) && got.iter().filter(|m: &&String| m.contains("WATCHDOG=1")).count() < 3
    {
        if let Ok(n) = sock.recv(&mut buf) {
            got.push(String::from_utf8_lossy(&buf[..n]).to_string());
        }
    }
    assert!(got.first().is_some_and(|m| m.contains("READY=1")), "{got:?}");
    assert!(got.iter().filter(|m| m.contains("WATCHDOG=1")).count() >= 3, "{got:?}");
    // SIGTERM: STOPPING=1 and a clean exit.
    // SAFETY: signalling our child.
    unsafe { libc::kill(child.0.id() as libc::pid_t, libc::SIGTERM) };
    let until = Instant::now() + Duration::from_secs(3);
    let mut status = None;
    while Instant::now() < until && status.is_none() {
        if let Ok(n) = sock.recv(&mut buf) {
            got.push(String::from_utf8_lossy(&buf[..n]).to_string());
        }
        status = child.0.try_wait().unwrap();
    }
    let status = status.expect("tracker exited after SIGTERM");
    assert!(status.success(), "{status:?}");
    assert!(got.iter().any(|m| m.contains("STOPPING=1")), "{got:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
