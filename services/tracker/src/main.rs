//! `pipetrack-tracker`: [`Detection`]s → [`TrackState`]s and search hints.
//!
//! Sleeps in a `WaitSet` on the detection topic's event service; on a wake
//! it feeds every queued detection, in order, to [`Tracker::update`] and
//! publishes each resulting track state (to motion) and its hint (to
//! vision). Detections older than the last one processed (capture time not
//! increasing) are skipped and counted; gaps in the frame numbers are
//! counted as missed.

use std::process::ExitCode;
use std::time::Duration;

use pipetrack_common::iceoryx2::prelude::*;
use pipetrack_common::ipc::{monotonic_ns, wait_once, Inlet, Outlet, Wake};
use pipetrack_common::stage::{open_stage_node, stage_main, Beat, StageArgs, Systemd, TopicsConfig};
use pipetrack_common::topics::{SkipReason, StageId, DETECTIONS, HINT, TRACK};
use pipetrack_common::{Detection, SearchHint, TrackState};
use pipetrack_tracker::{Tracker, TrackerConfig};
use tracing::{info, warn};

fn main() -> ExitCode {
    stage_main("tracker", run)
}

fn run(args: &StageArgs) -> Result<(), String> {
    let topics = TopicsConfig::load(args)?;
    let cfg: TrackerConfig = args.section("tracker").map_err(|e| e.to_string())?;
    let mut tracker = Tracker::new(cfg).map_err(|e| format!("config `{}`: {e}", args.origin()))?;
    if args.check {
        println!("pipetrack-tracker: config ok");
        return Ok(());
    }
    let iox = topics.iceoryx2().map_err(|e| e.to_string())?;

    let node = open_stage_node(&topics, "tracker", iox.as_ref())?;
    let e = |e: pipetrack_common::ipc::IpcError| e.to_string();
    let dets = Inlet::<Detection>::create(&node, &topics.service(&DETECTIONS), &DETECTIONS).map_err(e)?;
    let track_out = Outlet::<TrackState>::create(&node, &topics.service(&TRACK), &TRACK).map_err(e)?;
    let hint_out = Outlet::<SearchHint>::create(&node, &topics.service(&HINT), &HINT).map_err(e)?;
    let mut beat = Beat::create(&node, &topics.prefix, StageId::Tracker, topics.heartbeat()).map_err(e)?;
    let mut systemd = Systemd::new();

    let waitset = WaitSetBuilder::new()
        .create::<pipetrack_common::ipc::Ipc>()
        .map_err(|e| format!("cannot create waitset: {e:?}"))?;
    let guard = waitset
        .attach_notification(dets.listener())
        .map_err(|e| format!("cannot attach to the detection events: {e:?}"))?;
    info!("tracker: {} → {}, {}", dets.name(), track_out.name(), hint_out.name());
    systemd.ready("tracking");

    let mut last: Option<(u64, u64)> = None;
    loop {
        let wait = systemd.limit(beat.due_in(monotonic_ns()).max(Duration::from_millis(1)));
        let woke = match wait_once(&waitset, &guard, wait)? {
            Wake::Stop => break,
            Wake::Event => true,
            Wake::Timeout => false,
        };
        if woke {
            dets.drain_events();
            loop {
                let det = match dets.receive() {
                    Ok(Some(d)) => d,
                    Ok(None) => break,
                    Err(err) => {
                        warn!("{err}");
                        break;
                    }
                };
                beat.received();
                if let Some((seq, ts)) = last {
                    if det.timestamp_ns <= ts {
                        beat.skipped(SkipReason::OutOfOrder, 1);
                        continue;
                    }
                    if det.seq > seq + 1 {
                        beat.skipped(SkipReason::Missed, det.seq - seq - 1);
                    }
                }
                last = Some((det.seq, det.timestamp_ns));
                let state = tracker.update(&det);
                let sent = track_out.send(&state).and_then(|_| hint_out.send(&state.hint));
                match sent {
                    Ok(_) => beat.published(state.seq),
                    Err(err) => {
                        warn!("{err}");
                        beat.skipped(SkipReason::SendFailed, 1);
                    }
                }
            }
        }
        beat.tick(monotonic_ns());
        systemd.ping();
    }
    systemd.stopping();
    beat.send_stopping();
    let c = beat.counters();
    info!(
        "tracker stopping: {} track states, skipped {:?}",
        c.published, c.skipped
    );
    Ok(())
}
