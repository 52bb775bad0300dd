//! `pipetrack-capture`: publishes the configured source's frames on the
//! `frames` topic, each written straight into a loaned iceoryx2 sample.
//!
//! Loop: grab (≤ 50 ms, so termination and heartbeats stay responsive) →
//! loan → convert into the sample → send + notify. A lost source is
//! reopened with backoff (`[capture.camera] reopen_*_ms`); the heartbeat
//! shows Degraded meanwhile and the gap is logged when frames flow again.
//! With `source = "simulator"` the frames come from `pipetrack sim` on the
//! `sim_camera` topic.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use pipetrack_capture::source::reopen_with_backoff;
use pipetrack_capture::{open_source, CaptureConfig, SourceError};
use pipetrack_common::ipc::{monotonic_ns, FrameOutlet};
use pipetrack_common::stage::{open_stage_node, stage_main, Backoff, Beat, StageArgs, Systemd, TopicsConfig};
use pipetrack_common::topics::{FrameHeader, SkipReason, StageId, FRAMES, SIM_CAMERA};
use tracing::{info, warn};

fn main() -> ExitCode {
    stage_main("capture", run)
}

fn run(args: &StageArgs) -> Result<(), String> {
    let topics = TopicsConfig::load(args)?;
    let cfg: CaptureConfig = args.section("capture").map_err(|e| e.to_string())?;
    cfg.validate().map_err(|e| format!("config `{}`: {e}", args.origin()))?;
    let iox = topics.iceoryx2().map_err(|e| e.to_string())?;
    if args.check {
        // A folder must exist and hold images; a camera is not opened (it
        // may be in use by the running stage).
        if cfg.source == pipetrack_capture::SourceKind::Folder {
            pipetrack_capture::folder::FolderSource::open(&cfg.folder, cfg.fps).map_err(|e| e.to_string())?;
        }
        if cfg.source == pipetrack_capture::SourceKind::Video {
            pipetrack_capture::video::VideoSource::open(&cfg.video, cfg.fps).map_err(|e| e.to_string())?;
        }
        if cfg.source == pipetrack_capture::SourceKind::Camera && !cfg!(feature = "camera") {
            return Err("source \"camera\" needs pipetrack-capture built with the `camera` feature".into());
        }
        println!("pipetrack-capture: config ok");
        return Ok(());
    }
    let node = open_stage_node(&topics, "capture", iox.as_ref())?;
    let mut source = open_source(&cfg, &node, &topics.service(&SIM_CAMERA)).map_err(|e| e.to_string())?;
    let outlet = FrameOutlet::create(&node, &topics.service(&FRAMES), &FRAMES, source.max_frame_bytes())
        .map_err(|e| e.to_string())?;
    let mut beat =
        Beat::create(&node, &topics.prefix, StageId::Capture, topics.heartbeat()).map_err(|e| e.to_string())?;
    let mut systemd = Systemd::new();
    let backoff_cfg = (
        Duration::from_millis(cfg.camera.reopen_min_ms),
        Duration::from_millis(cfg.camera.reopen_max_ms),
    );
    let mut backoff = Backoff::new(backoff_cfg.0, backoff_cfg.1);
    info!("capture: {} → {}", source.describe(), topics.service(&FRAMES));
    systemd.ready("capturing");

    let mut last_src_seq: Option<u64> = None;
    let mut out_seq: u64 = 0;
    while node.wait(Duration::ZERO).is_ok() {
        let timeout = beat
            .due_in(monotonic_ns())
            .clamp(Duration::from_millis(1), Duration::from_millis(50));
        match source.grab(timeout) {
            Ok(Some(meta)) => {
                beat.received();
                // Frames the source lost show as a seq gap on the topic too.
                let gap = match last_src_seq {
                    Some(l) if meta.seq > l => meta.seq - l - 1,
                    _ => 0,
                };
                last_src_seq = Some(meta.seq);
                if gap > 0 {
                    beat.skipped(SkipReason::Missed, gap);
                }
                out_seq += gap;
                let header = FrameHeader::from_meta(&pipetrack_common::FrameMeta { seq: out_seq, ..meta });
                match outlet.publish(header, |buf| source.write_into(buf)) {
                    Ok(Ok(_)) => {
                        beat.published(out_seq);
                        out_seq += 1;
                    }
                    Ok(Err(e)) => {
                        warn!("frame {}: {e}", meta.seq);
                        beat.skipped(SkipReason::Invalid, 1);
                    }
                    Err(e) => {
                        warn!("{e}");
                        beat.skipped(SkipReason::SendFailed, 1);
                    }
                }
            }
            Ok(None) => {}
            Err(SourceError::Frame(e)) => {
                warn!("{e}");
                beat.skipped(SkipReason::Invalid, 1);
            }
            Err(SourceError::Lost(e)) => {
                warn!("source lost ({e}); reopening with backoff");
                beat.set_degraded(true);
                beat.tick(monotonic_ns());
                let back = reopen_with_backoff(source.as_mut(), &mut backoff, |d| {
                    // Sleep in heartbeat-sized steps so the status stays visible.
                    let until = Instant::now() + d;
                    while Instant::now() < until {
                        let step = until.saturating_duration_since(Instant::now()).min(topics.heartbeat());
                        if node.wait(step).is_err() {
                            return false;
                        }
                        beat.tick(monotonic_ns());
                        systemd.ping();
                    }
                    true
                });
                match back {
                    Some(r) => {
                        warn!(
                            "source back after a gap of {:.2} s ({} attempt(s)): {}",
                            r.gap_s,
                            r.attempts,
                            source.describe()
                        );
                        beat.reconnected();
                    }
                    None => break,
                }
                beat.set_degraded(false);
                last_src_seq = None;
            }
            Err(SourceError::Finished) => {
                info!("source finished");
                break;
            }
            Err(SourceError::Fatal(e)) => return Err(e),
        }
        beat.tick(monotonic_ns());
        systemd.ping();
    }
    systemd.stopping();
    beat.send_stopping();
    let c = beat.counters();
    info!(
        "capture stopping: {} frames published, skipped {:?}",
        c.published, c.skipped
    );
    Ok(())
}
