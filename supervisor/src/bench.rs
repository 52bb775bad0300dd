//! The end-to-end benchmark (`pipetrack-supervisor bench-e2e`, for
//! `pipetrack bench e2e`): the whole system under the supervisor with the
//! fake camera and the fake legs, measured from outside over iceoryx2.
//!
//! - **Latency**: per leg command, from its frame's capture time
//!   (`CLOCK_MONOTONIC`, stamped by capture) to the moment motion wrote it to
//!   the serial port (stamped by motion right after the write), both read
//!   from the `legs` topic, which motion publishes after every command
//!   written. Percentiles are nearest-rank: p(q) = the ⌈q·n⌉-th smallest.
//! - **frames**: frames capture published during the window (its
//!   heartbeat counter); **dropped**: those frames that produced no written
//!   command (frames − distinct command sequence numbers seen), never
//!   negative.
//! - **CPU and memory** per stage: CPU % = (utime + stime) growth over the
//!   window / wall time (100 % = one core), resident memory the largest
//!   `VmRSS` sampled each second (from `/proc`, pids from the heartbeats).
//! - **Frame hop** ([`bench_frame_hop`]): publish → receive latency of one
//!   frame sample between two threads with their own iceoryx2 nodes, for
//!   0.3 to 8.3 MP frames: the publisher writes only the header and one byte
//!   per frame, so the figure is the transport alone; zero-copy means it does
//!   not grow with the frame size.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use pipetrack_common::iceoryx2::prelude::*;
use pipetrack_common::iceoryx2::waitset::WaitSetRunResult;
use pipetrack_common::ipc::{monotonic_ns, open_node, FrameInlet, FrameOutlet, Inlet, Ipc};
use pipetrack_common::stage::{section_of, StageArgs};
use pipetrack_common::topics::{
    heartbeat_service_name, service_name, FrameHeader, Heartbeat, LegStatus, StageId, COMMANDS, DETECTIONS, FRAMES,
    HEARTBEAT, LEGS, TRACK,
};
use pipetrack_common::{Detection, MotionCommand, PixelFormat, TrackState};
use serde::Serialize;

use crate::SupervisorConfig;

/// Options of [`bench_e2e`].
#[derive(Clone, Debug)]
pub struct E2eOptions {
    /// Base configuration (default: all defaults: 640×480 synthetic camera
    /// at 30 fps). The prefix, log directory and fake legs are overridden.
    pub config: Option<PathBuf>,
    /// Measurement window.
    pub duration: Duration,
    /// Also run [`bench_frame_hop`] (200 frames per size).
    pub frame_hop: bool,
    /// Measure what `pipetrack record` costs: the window is cut into
    /// alternating 10 s segments without and with a recorder process on the
    /// topics (JPEG, to a temporary file), so both see the same machine
    /// load; see [`RecorderCost`].
    pub recorder: bool,
}

/// The pipeline's latency without and with `pipetrack record` running
/// beside it, in one run ([`E2eOptions::recorder`]).
#[derive(Clone, Debug, Serialize)]
pub struct RecorderCost {
    /// Segments of each kind, and their length, seconds.
    pub segments: u32,
    pub segment_s: f64,
    /// Capture → serial-write latency without the recorder, ms.
    pub without_p50_ms: f64,
    pub without_p99_ms: f64,
    /// The same with the recorder, ms.
    pub with_p50_ms: f64,
    pub with_p99_ms: f64,
    /// (with − without) / without of the medians, percent.
    pub added_p50_percent: f64,
    /// The recorder's own CPU while it ran (percent of one core) and its
    /// largest resident set, MB.
    pub recorder_cpu_percent: f64,
    pub recorder_rss_mb: f64,
    /// Frames the recorders saw, wrote and dropped (their own report).
    pub frames_seen: u64,
    pub frames_written: u64,
    pub frames_dropped: u64,
}

/// One stage's resource use over the window.
#[derive(Clone, Debug, Serialize)]
pub struct StageUsage {
    /// Stage name.
    pub stage: String,
    /// CPU time / wall time, percent of one core.
    pub cpu_percent: f64,
    /// Largest resident set sampled, MB (10⁶ bytes).
    pub rss_mb: f64,
}

/// Frame hop latency at one frame size.
#[derive(Clone, Debug, Serialize)]
pub struct HopResult {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Megapixels.
    pub megapixels: f64,
    /// Median publish → receive latency, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
}

/// The result of [`bench_e2e`], printed as one JSON object.
#[derive(Clone, Debug, Serialize)]
pub struct E2eReport {
    /// Capture → serial-write latency percentiles and maximum, ms.
    pub p50_ms: f64,
    /// 90th percentile, ms.
    pub p90_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Maximum, ms.
    pub max_ms: f64,
    /// Frames captured in the window.
    pub frames: u64,
    /// Frames that produced no written leg command.
    pub dropped: u64,
    /// Latency samples (commands written) in the window.
    pub commands: u64,
    /// The window, seconds.
    pub duration_s: f64,
    /// Per-stage CPU and memory.
    pub stages: Vec<StageUsage>,
    /// Median time from capture to the detection reaching an observer, ms.
    pub detection_p50_ms: f64,
    /// Median time from capture to the track state reaching an observer, ms.
    pub track_p50_ms: f64,
    /// Median of the detector's own time per frame (its stage timings), ms.
    pub detector_p50_ms: f64,
    /// Frame hop latencies by size (empty unless asked for).
    pub frame_hop: Vec<HopResult>,
    /// With [`E2eOptions::recorder`]: the recorder's cost (the figures
    /// above are then those of the segments without it).
    pub recorder: Option<RecorderCost>,
}

/// Starts `pipetrack record` on the benchmark's topics and waits until it
/// has subscribed (its first stdout line); its stderr goes to `log`.
fn start_recorder(
    bin_dir: &std::path::Path,
    cfg: &std::path::Path,
    out: &std::path::Path,
    log: &std::path::Path,
) -> Result<Child, String> {
    use std::io::BufRead;
    let bin = bin_dir.join("pipetrack");
    let err = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .map_err(|e| format!("cannot open {}: {e}", log.display()))?;
    let mut child = Command::new(&bin)
        .args(["record", "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(err)
        .spawn()
        .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
    let mut line = String::new();
    let stdout = child.stdout.take().expect("piped");
    let _ = std::io::BufReader::new(stdout).read_line(&mut line);
    if line.starts_with("pipetrack record: recording") {
        Ok(child)
    } else {
        let _ = child.kill();
        let _ = child.wait();
        Err(format!("the recorder did not start (see {})", log.display()))
    }
}

/// Stops a recorder with SIGTERM (it then writes the file's summary).
fn stop_recorder(mut child: Child) {
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// The frame counters of every `pipetrack record: … frames: X seen, Y
/// written, Z dropped` line in `log`, summed.
fn recorder_counts(log: &str) -> (u64, u64, u64) {
    let mut sum = (0, 0, 0);
    for line in log.lines().filter(|l| l.starts_with("pipetrack record:")) {
        let Some(rest) = line.split("frames: ").nth(1) else {
            continue;
        };
        let n: Vec<u64> = rest
            .split(',')
            .filter_map(|p| p.split_whitespace().next()?.parse().ok())
            .collect();
        if let [seen, written, dropped] = n[..] {
            sum = (sum.0 + seen, sum.1 + written, sum.2 + dropped);
        }
    }
    sum
}

/// Nearest-rank percentile of sorted `v` (0 for an empty slice).
pub fn percentile(v: &[f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    v[rank - 1]
}

/// The supervisor process group of the benchmark, stopped on drop.
struct Group(Child);

impl Drop for Group {
    fn drop(&mut self) {
        let pgid = self.0.id() as libc::pid_t;
        // SAFETY: signalling our own child's process group.
        unsafe { libc::kill(-pgid, libc::SIGTERM) };
        let until = Instant::now() + Duration::from_secs(5);
        while Instant::now() < until {
            if let Ok(Some(_)) = self.0.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        // SAFETY: as above.
        unsafe { libc::kill(-pgid, libc::SIGKILL) };
        let _ = self.0.wait();
    }
}

/// (utime + stime) ticks and VmRSS bytes of `pid`.
fn proc_sample(pid: u32) -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may contain spaces).
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let rss_kb = status
        .lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse::<u64>()
        .ok()?;
    Some((ticks, rss_kb * 1024))
}

/// Runs the system for `opts.duration` after a warm-up and measures it
/// (rules in the module documentation).
///
/// Errors: the configuration is invalid, the supervisor binary is missing,
/// or the pipeline does not reach steady following within 30 s.
pub fn bench_e2e(opts: &E2eOptions) -> Result<E2eReport, String> {
    set_log_level(LogLevel::Error);
    let args = StageArgs {
        config: opts.config.clone(),
        sets: Vec::new(),
        check: false,
    };
    let mut table = args.table().map_err(|e| e.to_string())?;
    let sup: SupervisorConfig = section_of(&table, "supervisor", &args.origin()).map_err(|e| e.to_string())?;
    let bin_dir = sup.bin_dir()?;
    let prefix = format!("bench-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("pipetrack-{prefix}"));
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let set = |t: &mut toml::Table, sec: &str, key: &str, v: toml::Value| {
        let s = t
            .entry(sec.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let Some(s) = s.as_table_mut() {
            s.insert(key.to_string(), v);
        }
    };
    set(&mut table, "topics", "prefix", toml::Value::String(prefix.clone()));
    set(&mut table, "supervisor", "fake_legs", toml::Value::Boolean(true));
    set(&mut table, "supervisor", "show_every_ms", toml::Value::Integer(0));
    let logs = dir.join("logs");
    set(
        &mut table,
        "supervisor",
        "log_dir",
        toml::Value::String(logs.display().to_string()),
    );
    set(
        &mut table,
        "supervisor",
        "bin_dir",
        toml::Value::String(bin_dir.display().to_string()),
    );
    let cfg_path = dir.join("bench.toml");
    std::fs::write(&cfg_path, toml::to_string(&table).map_err(|e| e.to_string())?)
        .map_err(|e| format!("cannot write {}: {e}", cfg_path.display()))?;

    let supervisor = bin_dir.join("pipetrack-supervisor");
    let out = std::fs::File::create(dir.join("supervisor.log")).map_err(|e| e.to_string())?;
    let child = {
        use std::os::unix::process::CommandExt;
        Command::new(&supervisor)
            .args(["up", "--config"])
            .arg(&cfg_path)
            .stdin(Stdio::null())
            .stdout(out.try_clone().map_err(|e| e.to_string())?)
            .stderr(out)
            .process_group(0)
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", supervisor.display()))?
    };
    let group = Group(child);

    let (node, _) = open_node(&format!("{prefix}/bench"), None).map_err(|e| e.to_string())?;
    let e = |e: pipetrack_common::ipc::IpcError| e.to_string();
    let legs = Inlet::<LegStatus>::create(&node, &service_name(&prefix, &LEGS), &LEGS).map_err(e)?;
    let cmds = Inlet::<MotionCommand>::create(&node, &service_name(&prefix, &COMMANDS), &COMMANDS).map_err(e)?;
    let dets = Inlet::<Detection>::create(&node, &service_name(&prefix, &DETECTIONS), &DETECTIONS).map_err(e)?;
    let tracks = Inlet::<TrackState>::create(&node, &service_name(&prefix, &TRACK), &TRACK).map_err(e)?;
    let mut beats = Vec::new();
    for s in StageId::ALL {
        beats.push((
            s,
            Inlet::<Heartbeat>::create(&node, &heartbeat_service_name(&prefix, s), &HEARTBEAT).map_err(e)?,
            None::<Heartbeat>,
        ));
    }
    let poll_beats = |beats: &mut Vec<(StageId, Inlet<Heartbeat>, Option<Heartbeat>)>| {
        for (_, inlet, last) in beats.iter_mut() {
            if let Ok(Some((hb, _))) = inlet.latest() {
                *last = Some(hb);
            }
        }
    };

    // Warm up: the link up and out of fail-safe, then one more second.
    let until = Instant::now() + Duration::from_secs(30);
    let mut ready_at = None;
    while ready_at.is_none_or(|t: Instant| t.elapsed() < Duration::from_secs(1)) {
        if Instant::now() > until {
            return Err(format!(
                "the pipeline did not start following within 30 s (logs in {})",
                logs.display()
            ));
        }
        while let Ok(Some(l)) = legs.receive() {
            if ready_at.is_none() && l.link_up && !l.safe {
                ready_at = Some(Instant::now());
            }
        }
        while let Ok(Some(_)) = cmds.receive() {}
        poll_beats(&mut beats);
        std::thread::sleep(Duration::from_millis(1));
    }

    // The window.
    poll_beats(&mut beats);
    let pids: Vec<(StageId, u32)> = beats.iter().filter_map(|(s, _, h)| h.map(|h| (*s, h.pid))).collect();
    if pids.len() != StageId::ALL.len() {
        return Err("not every stage sends heartbeats".into());
    }
    let published0 = beats[0].2.map(|h| h.published).unwrap_or(0);
    let cpu0: Vec<u64> = pids
        .iter()
        .map(|(_, p)| proc_sample(*p).map(|s| s.0).unwrap_or(0))
        .collect();
    let mut rss_max = vec![0u64; pids.len()];
    let t0 = Instant::now();
    let mut next_sample = t0;
    let mut last_seq = None;
    let mut seqs = std::collections::HashSet::new();
    let (mut det_lat, mut det_ms, mut track_lat) = (Vec::new(), Vec::new(), Vec::new());
    // Collects for `d` into `lat` (capture → serial write, ms).
    let mut window = |d: Duration, lat: &mut Vec<f64>| {
        let start = Instant::now();
        while start.elapsed() < d {
            while let Ok(Some(l)) = legs.receive() {
                if l.commands_sent > 0 && last_seq != Some(l.last_command_seq) {
                    last_seq = Some(l.last_command_seq);
                    lat.push(l.last_command_write_ns.saturating_sub(l.last_command_capture_ns) as f64 * 1e-6);
                }
            }
            while let Ok(Some(c)) = cmds.receive() {
                seqs.insert(c.seq);
            }
            while let Ok(Some(d)) = dets.receive() {
                det_lat.push(monotonic_ns().saturating_sub(d.timestamp_ns) as f64 * 1e-6);
                det_ms.push(d.timings.total_ms());
            }
            while let Ok(Some(t)) = tracks.receive() {
                track_lat.push(monotonic_ns().saturating_sub(t.timestamp_ns) as f64 * 1e-6);
            }
            if Instant::now() >= next_sample {
                for (i, (_, p)) in pids.iter().enumerate() {
                    if let Some((_, rss)) = proc_sample(*p) {
                        rss_max[i] = rss_max[i].max(rss);
                    }
                }
                next_sample += Duration::from_secs(1);
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    };
    let mut lat = Vec::new();
    let mut cost = None;
    if opts.recorder {
        const SEGMENT: Duration = Duration::from_secs(10);
        let segments = ((opts.duration.as_secs_f64() / (2.0 * SEGMENT.as_secs_f64())).round() as u32).max(1);
        let rec_log = dir.join("recorder.log");
        let (mut with, mut rec_ticks, mut rec_wall, mut rec_rss) = (Vec::new(), 0u64, 0.0, 0u64);
        for k in 0..segments {
            window(SEGMENT, &mut lat);
            let file = dir.join(format!("segment-{k}.mcap"));
            let rec = start_recorder(&bin_dir, &cfg_path, &file, &rec_log)?;
            let r0 = proc_sample(rec.id()).map(|s| s.0).unwrap_or(0);
            let started = Instant::now();
            window(SEGMENT, &mut with);
            if let Some((ticks, rss)) = proc_sample(rec.id()) {
                rec_ticks += ticks.saturating_sub(r0);
                rec_rss = rec_rss.max(rss);
            }
            rec_wall += started.elapsed().as_secs_f64();
            stop_recorder(rec);
            let _ = std::fs::remove_file(&file);
        }
        // SAFETY: sysconf has no preconditions.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
        lat.sort_by(f64::total_cmp);
        with.sort_by(f64::total_cmp);
        let (seen, written, dropped) = recorder_counts(&std::fs::read_to_string(&rec_log).unwrap_or_default());
        let (w50, r50) = (percentile(&lat, 0.5), percentile(&with, 0.5));
        cost = Some(RecorderCost {
            segments,
            segment_s: SEGMENT.as_secs_f64(),
            without_p50_ms: w50,
            without_p99_ms: percentile(&lat, 0.99),
            with_p50_ms: r50,
            with_p99_ms: percentile(&with, 0.99),
            added_p50_percent: (r50 - w50) / w50.max(1e-9) * 100.0,
            recorder_cpu_percent: rec_ticks as f64 / hz / rec_wall.max(1e-9) * 100.0,
            recorder_rss_mb: rec_rss as f64 / 1e6,
            frames_seen: seen,
            frames_written: written,
            frames_dropped: dropped,
        });
    } else {
        window(opts.duration, &mut lat);
    }
    let wall = t0.elapsed().as_secs_f64();
    poll_beats(&mut beats);
    let published1 = beats[0].2.map(|h| h.published).unwrap_or(0);
    // SAFETY: sysconf has no preconditions.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let stages = pids
        .iter()
        .enumerate()
        .map(|(i, (s, p))| {
            let t1 = proc_sample(*p).map(|s| s.0).unwrap_or(cpu0[i]);
            StageUsage {
                stage: s.name().to_string(),
                cpu_percent: (t1.saturating_sub(cpu0[i]) as f64 / hz) / wall * 100.0,
                rss_mb: rss_max[i] as f64 / 1e6,
            }
        })
        .collect();
    drop(group);
    for v in [&mut lat, &mut det_lat, &mut det_ms, &mut track_lat] {
        v.sort_by(f64::total_cmp);
    }
    let frames = published1.saturating_sub(published0);
    let frame_hop = if opts.frame_hop {
        bench_frame_hop(&[(640, 480), (1280, 720), (1920, 1080), (3840, 2160)], 200)?
    } else {
        Vec::new()
    };
    let _ = std::fs::remove_dir_all(&dir);
    Ok(E2eReport {
        p50_ms: percentile(&lat, 0.5),
        p90_ms: percentile(&lat, 0.9),
        p99_ms: percentile(&lat, 0.99),
        max_ms: lat.last().copied().unwrap_or(0.0),
        frames,
        dropped: frames.saturating_sub(seqs.len() as u64),
        commands: lat.len() as u64,
        duration_s: wall,
        stages,
        detection_p50_ms: percentile(&det_lat, 0.5),
        track_p50_ms: percentile(&track_lat, 0.5),
        detector_p50_ms: percentile(&det_ms, 0.5),
        frame_hop,
        recorder: cost,
    })
}

/// Publish → receive latency of frame samples of each size (rules in the
/// module documentation), `count` frames per size at 100 Hz.
///
/// Errors: iceoryx2 could not create the ports.
pub fn bench_frame_hop(sizes: &[(u32, u32)], count: usize) -> Result<Vec<HopResult>, String> {
    set_log_level(LogLevel::Error);
    let mut out = Vec::new();
    for (k, &(w, h)) in sizes.iter().enumerate() {
        let name = format!("hop-{}-{k}/frames", std::process::id());
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let sub_name = name.clone();
        let receiver = std::thread::spawn(move || -> Result<Vec<f64>, String> {
            let (node, _) =
                open_node(&format!("hop-{}-{k}/rx", std::process::id()), None).map_err(|e| e.to_string())?;
            let inlet = FrameInlet::create(&node, &sub_name, &FRAMES).map_err(|e| e.to_string())?;
            let ws = WaitSetBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<Ipc>()
                .map_err(|e| format!("{e:?}"))?;
            let guard = ws.attach_notification(inlet.listener()).map_err(|e| format!("{e:?}"))?;
            let _ = tx.send(());
            let mut lat = Vec::with_capacity(count);
            let until = Instant::now() + Duration::from_secs(10);
            while lat.len() < count && Instant::now() < until {
                let mut woke = false;
                let r = ws.wait_and_process_once_with_timeout(
                    |id| {
                        woke |= id.has_event_from(&guard);
                        CallbackProgression::Continue
                    },
                    Duration::from_millis(100),
                );
                if !matches!(r, Ok(WaitSetRunResult::AllEventsHandled)) {
                    break;
                }
                if woke {
                    inlet.drain_events();
                    while let Ok(Some(s)) = inlet.receive() {
                        let now = monotonic_ns();
                        lat.push(now.saturating_sub(s.user_header().timestamp_ns) as f64 * 1e-3);
                    }
                }
            }
            Ok(lat)
        });
        let (node, _) = open_node(&format!("hop-{}-{k}/tx", std::process::id()), None).map_err(|e| e.to_string())?;
        let bytes = w as usize * h as usize * 3;
        let outlet = FrameOutlet::create(&node, &name, &FRAMES, bytes).map_err(|e| e.to_string())?;
        let _ = rx.recv_timeout(Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(50));
        for seq in 0..count as u64 + 5 {
            let header = FrameHeader {
                seq,
                timestamp_ns: monotonic_ns(),
                width: w,
                height: h,
                stride: w * 3,
                format: PixelFormat::Rgb8 as u8,
                reserved: [0; 3],
            };
            let _ = outlet.publish(header, |buf| {
                buf[0] = seq as u8;
                Ok::<(), ()>(())
            });
            std::thread::sleep(Duration::from_millis(10));
        }
        let mut lat = receiver.join().map_err(|_| "receiver thread panicked".to_string())??;
        lat.sort_by(f64::total_cmp);
        out.push(HopResult {
            width: w,
            height: h,
            megapixels: (w as f64 * h as f64) / 1e6,
            p50_us: percentile(&lat, 0.5),
            p99_us: percentile(&lat, 0.99),
        });
    }
    Ok(out)
}

/// The report as one line of JSON.
pub fn to_json(r: &E2eReport) -> String {
    serde_json::to_string(r).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let v: Vec<f64> = (1..=100).map(|i| i as f64).collect();
        assert_eq!(percentile(&v, 0.5), 50.0);
        assert_eq!(percentile(&v, 0.9), 90.0);
        assert_eq!(percentile(&v, 0.99), 99.0);
        assert_eq!(percentile(&v, 1.0), 100.0);
        assert_eq!(percentile(&[3.0], 0.5), 3.0);
        assert_eq!(percentile(&[], 0.5), 0.0);
    }

    #[test]
    fn frame_hop_delivers_every_size() {
        let r = bench_frame_hop(&[(64, 48), (640, 480)], 20).unwrap();
        assert_eq!(r.len(), 2);
        for h in &r {
            assert!(h.p50_us > 0.0 && h.p50_us < 50_000.0, "{h:?}");
        }
    }
}
