//! `pipetrack-vision`: frames → [`Detection`]s, searching where the
//! tracker's latest hint says.
//!
//! Sleeps in a `WaitSet` on the frame topic's event service; on a wake it
//! takes the queued frame (borrowed from shared memory, no copy), runs
//! [`PipeDetector::detect`] with the newest hint (ignored when older than
//! 0.5 s, i.e. the tracker is gone), and publishes the detection. Nothing
//! is dropped silently: frames it never saw (seq gaps), frames with a bad
//! header, out-of-order frames and failed sends are counted by reason in
//! its heartbeat.

use std::process::ExitCode;
use std::time::Duration;

use pipetrack_common::iceoryx2::prelude::*;
use pipetrack_common::ipc::{monotonic_ns, wait_once, FrameInlet, Inlet, Outlet, Wake};
use pipetrack_common::stage::{open_stage_node, stage_main, Beat, StageArgs, Systemd, TopicsConfig};
use pipetrack_common::topics::{SkipReason, StageId, DETECTIONS, FRAMES, HINT};
use pipetrack_common::{Detection, Frame, SearchHint};
use pipetrack_vision::{PipeDetector, VisionParams};
use tracing::{info, warn};

/// A hint older than this is not used (the tracker stopped publishing).
const HINT_MAX_AGE_NS: u64 = 500_000_000;

fn main() -> ExitCode {
    stage_main("vision", run)
}

fn run(args: &StageArgs) -> Result<(), String> {
    let topics = TopicsConfig::load(args)?;
    let params: VisionParams = args.section("vision").map_err(|e| e.to_string())?;
    let iox = topics.iceoryx2().map_err(|e| e.to_string())?;
    let mut detector = PipeDetector::new(&params);
    if args.check {
        println!("pipetrack-vision: config ok");
        return Ok(());
    }

    let node = open_stage_node(&topics, "vision", iox.as_ref())?;
    let e = |e: pipetrack_common::ipc::IpcError| e.to_string();
    let frames = FrameInlet::create(&node, &topics.service(&FRAMES), &FRAMES).map_err(e)?;
    let hints = Inlet::<SearchHint>::create(&node, &topics.service(&HINT), &HINT).map_err(e)?;
    let out = Outlet::<Detection>::create(&node, &topics.service(&DETECTIONS), &DETECTIONS).map_err(e)?;
    let mut beat = Beat::create(&node, &topics.prefix, StageId::Vision, topics.heartbeat()).map_err(e)?;
    let mut systemd = Systemd::new();

    let waitset = WaitSetBuilder::new()
        .create::<pipetrack_common::ipc::Ipc>()
        .map_err(|e| format!("cannot create waitset: {e:?}"))?;
    let guard = waitset
        .attach_notification(frames.listener())
        .map_err(|e| format!("cannot attach to the frame events: {e:?}"))?;
    info!(
        "vision: {} detector, {} → {}",
        params.method.name(),
        topics.service(&FRAMES),
        topics.service(&DETECTIONS)
    );
    systemd.ready("detecting");

    let mut hint: Option<(SearchHint, u64)> = None;
    let mut last: Option<(u64, u64)> = None; // (seq, timestamp) of the last frame processed
    loop {
        let wait = systemd.limit(beat.due_in(monotonic_ns()).max(Duration::from_millis(1)));
        let woke = match wait_once(&waitset, &guard, wait)? {
            Wake::Stop => break,
            Wake::Event => true,
            Wake::Timeout => false,
        };
        if woke {
            frames.drain_events();
            hints.drain_events();
            // The newest hint, remembered with its arrival time.
            match hints.latest() {
                Ok(Some((h, _))) => hint = Some((h, monotonic_ns())),
                Ok(None) => {}
                Err(e) => warn!("{e}"),
            }
            match frames.receive() {
                Ok(Some(sample)) => {
                    beat.received();
                    let header = *sample.user_header();
                    if let Some((seq, ts)) = last {
                        if header.timestamp_ns <= ts {
                            beat.skipped(SkipReason::OutOfOrder, 1);
                            continue;
                        }
                        if header.seq > seq + 1 {
                            beat.skipped(SkipReason::Missed, header.seq - seq - 1);
                        }
                    }
                    last = Some((header.seq, header.timestamp_ns));
                    let meta = match header.meta(sample.payload().len()) {
                        Ok(m) => m,
                        Err(err) => {
                            warn!("frame {}: {err}", header.seq);
                            beat.skipped(SkipReason::Invalid, 1);
                            continue;
                        }
                    };
                    let frame = match Frame::new(meta, sample.payload()) {
                        Ok(f) => f,
                        Err(err) => {
                            warn!("frame {}: {err}", header.seq);
                            beat.skipped(SkipReason::Invalid, 1);
                            continue;
                        }
                    };
                    let now = monotonic_ns();
                    let h = hint
                        .as_ref()
                        .filter(|(h, at)| h.valid && now.saturating_sub(*at) < HINT_MAX_AGE_NS)
                        .map(|(h, _)| h);
                    let mut det = detector.detect(&frame, h);
                    det.seq = meta.seq;
                    det.timestamp_ns = meta.timestamp_ns;
                    drop(sample);
                    match out.send(&det) {
                        Ok(_) => beat.published(det.seq),
                        Err(err) => {
                            warn!("{err}");
                            beat.skipped(SkipReason::SendFailed, 1);
                        }
                    }
                }
                Ok(None) => {}
                Err(err) => warn!("{err}"),
            }
        }
        beat.tick(monotonic_ns());
        systemd.ping();
    }
    systemd.stopping();
    beat.send_stopping();
    let c = beat.counters();
    info!("vision stopping: {} detections, skipped {:?}", c.published, c.skipped);
    Ok(())
}
