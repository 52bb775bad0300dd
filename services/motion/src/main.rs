//! `pipetrack-motion`: [`TrackState`]s → [`Controller::step`] →
//! [`MotionCommand`]s → the leg controller over the serial link
//! ([`LegLink`](pipetrack_motion::link::LegLink), with its fail-safe).
//!
//! Sleeps in a `WaitSet` on the track topic's event service, waking at the
//! latest when the link or the heartbeat is due ([`LegLink::next_deadline`]).
//! Each fresh track state (its frame captured within `track_timeout_ms`)
//! is stepped through the controller and sent on the link; the command is
//! published on `commands`. The link's state (connection, the controller's
//! status, fail-safe and why, the last command written and when) is
//! published on `legs` after every command written, whenever it changes,
//! on every status reply, and every heartbeat interval.
//!
//! Configuration: `[motion]` (the controller; its `link` table is the
//! link's `[motion.link]`) and `[camera]`.
//!
//! [`LegLink::next_deadline`]: pipetrack_motion::link::LegLink::next_deadline

use std::process::ExitCode;
use std::time::{Duration, Instant};

use pipetrack_common::iceoryx2::prelude::*;
use pipetrack_common::ipc::{monotonic_ns, wait_once, Inlet, Outlet, Wake};
use pipetrack_common::stage::{open_stage_node, section_of, stage_main, Beat, StageArgs, Systemd, TopicsConfig};
use pipetrack_common::topics::{LegStatus, SafeReason, SkipReason, StageId, COMMANDS, LEGS, TRACK};
use pipetrack_common::{CameraModel, MotionCommand, TrackState};
use pipetrack_motion::link::{serial_link, Failsafe, LinkConfig, Sent, SerialLegLink};
use pipetrack_motion::{Controller, MotionConfig};
use tracing::{info, warn};

fn main() -> ExitCode {
    stage_main("motion", run)
}

/// The safe-state reason to report for the link's fail-safe set: the most
/// serious first (link, leak, fault, no status, stale track).
fn safe_reason(f: Failsafe, had_track: bool) -> SafeReason {
    if !f.is_active() {
        SafeReason::None
    } else if f.contains(Failsafe::LINK_DOWN) {
        SafeReason::LinkLost
    } else if f.contains(Failsafe::LEAK) {
        SafeReason::Leak
    } else if f.contains(Failsafe::FAULT) {
        SafeReason::Fault
    } else if f.contains(Failsafe::NO_STATUS) {
        SafeReason::LinkLost
    } else if had_track {
        SafeReason::StaleTrack
    } else {
        SafeReason::NoTrackYet
    }
}

/// The link's state as a `legs` message.
fn leg_status(link: &SerialLegLink, reason: SafeReason, last: &LegStatus) -> LegStatus {
    let stats = link.stats();
    let mut s = LegStatus {
        timestamp_ns: monotonic_ns(),
        link_up: link.is_connected() && link.last_status().is_some(),
        safe: reason != SafeReason::None,
        safe_reason: reason as u8,
        crc_errors: stats.decoder.crc as u32,
        bad_frames: (stats.decoder.cobs
            + stats.decoder.truncated
            + stats.decoder.version
            + stats.decoder.unknown_type
            + stats.decoder.too_long
            + stats.decoder.invalid_field
            + stats.decoder.overlong) as u32,
        status_replies: stats.statuses_received as u32,
        commands_sent: stats.setpoints_sent,
        last_command_seq: last.last_command_seq,
        last_command_capture_ns: last.last_command_capture_ns,
        last_command_write_ns: last.last_command_write_ns,
        ..LegStatus::default()
    };
    if let Some(st) = link.last_status() {
        for (j, l) in s.joints_rad.iter_mut().zip(&st.joints) {
            *j = [l.hip_yaw_rad, l.nozzle_pitch_rad];
        }
        s.battery_v = st.battery_v;
        s.leak = st.leak;
        s.faults = st.faults;
    }
    s
}

fn run(args: &StageArgs) -> Result<(), String> {
    let topics = TopicsConfig::load(args)?;
    let table = args.table().map_err(|e| e.to_string())?;
    let origin = args.origin();
    // `[motion.link]` belongs to the link, the rest of `[motion]` to the controller.
    let mut motion_table = table.clone();
    let link_cfg: LinkConfig = section_of(&table, "motion.link", &origin).map_err(|e| e.to_string())?;
    if let Some(m) = motion_table.get_mut("motion").and_then(|m| m.as_table_mut()) {
        m.remove("link");
    }
    let motion_cfg: MotionConfig = section_of(&motion_table, "motion", &origin).map_err(|e| e.to_string())?;
    let camera: CameraModel = section_of(&table, "camera", &origin).map_err(|e| e.to_string())?;
    link_cfg.validate().map_err(|e| format!("config `{origin}`: {e}"))?;
    let mut controller = Controller::new(motion_cfg, camera).map_err(|e| format!("config `{origin}`: {e}"))?;
    let track_timeout_ns = link_cfg.track_timeout_ms * 1_000_000;
    if args.check {
        println!("pipetrack-motion: config ok");
        return Ok(());
    }
    let iox = topics.iceoryx2().map_err(|e| e.to_string())?;

    let node = open_stage_node(&topics, "motion", iox.as_ref())?;
    let e = |e: pipetrack_common::ipc::IpcError| e.to_string();
    let tracks = Inlet::<TrackState>::create(&node, &topics.service(&TRACK), &TRACK).map_err(e)?;
    let cmd_out = Outlet::<MotionCommand>::create(&node, &topics.service(&COMMANDS), &COMMANDS).map_err(e)?;
    let legs_out = Outlet::<LegStatus>::create(&node, &topics.service(&LEGS), &LEGS).map_err(e)?;
    let mut beat = Beat::create(&node, &topics.prefix, StageId::Motion, topics.heartbeat()).map_err(e)?;
    let mut systemd = Systemd::new();
    let port = link_cfg.port.clone();
    let mut link = serial_link(link_cfg, controller.mixer().neutral(), Instant::now())
        .map_err(|e| format!("config `{origin}`: {e}"))?;

    let waitset = WaitSetBuilder::new()
        .create::<pipetrack_common::ipc::Ipc>()
        .map_err(|e| format!("cannot create waitset: {e:?}"))?;
    let guard = waitset
        .attach_notification(tracks.listener())
        .map_err(|e| format!("cannot attach to the track events: {e:?}"))?;
    info!(
        "motion: {} → legs on {port}; {}, {}",
        tracks.name(),
        cmd_out.name(),
        legs_out.name()
    );
    systemd.ready("commanding");

    let mut status = LegStatus::default();
    let mut reason = SafeReason::NoTrackYet;
    let mut had_track = false;
    let mut replies = 0u64;
    let mut next_legs_ns = 0u64;
    loop {
        let now = Instant::now();
        let wait = systemd.limit(
            beat.due_in(monotonic_ns())
                .min(link.next_deadline().saturating_duration_since(now))
                .clamp(Duration::from_micros(200), Duration::from_millis(20)),
        );
        let woke = match wait_once(&waitset, &guard, wait)? {
            Wake::Stop => break,
            Wake::Event => true,
            Wake::Timeout => false,
        };
        if woke {
            tracks.drain_events();
            loop {
                let track = match tracks.receive() {
                    Ok(Some(t)) => t,
                    Ok(None) => break,
                    Err(err) => {
                        warn!("{err}");
                        break;
                    }
                };
                beat.received();
                if monotonic_ns().saturating_sub(track.timestamp_ns) > track_timeout_ns {
                    beat.skipped(SkipReason::Stale, 1);
                    continue;
                }
                had_track = true;
                let cmd = controller.step(&track);
                let sent = link.send_command(&cmd, Instant::now());
                if sent == Sent::Command {
                    status.last_command_seq = cmd.seq;
                    status.last_command_capture_ns = cmd.timestamp_ns;
                    status.last_command_write_ns = monotonic_ns();
                    // Every written command is visible on `legs` (the
                    // end-to-end latency: capture → serial write).
                    status = leg_status(&link, reason, &status);
                    if let Err(err) = legs_out.send(&status) {
                        warn!("{err}");
                    }
                }
                match cmd_out.send(&cmd) {
                    Ok(_) => beat.published(cmd.seq),
                    Err(err) => {
                        warn!("{err}");
                        beat.skipped(SkipReason::SendFailed, 1);
                    }
                }
            }
        }
        link.poll(Instant::now());
        let r = safe_reason(link.failsafe(), had_track);
        let stats = link.stats();
        let now_ns = monotonic_ns();
        if r != reason || stats.statuses_received != replies || now_ns >= next_legs_ns {
            if r != reason {
                if r == SafeReason::None {
                    info!("fail-safe cleared");
                } else {
                    warn!("safe state: {}", r.name());
                    // Start the loops afresh when commanding resumes.
                    controller.reset();
                }
                beat.set_degraded(r != SafeReason::None);
                beat.set_safe_reason(r);
            }
            reason = r;
            replies = stats.statuses_received;
            status = leg_status(&link, reason, &status);
            if let Err(err) = legs_out.send(&status) {
                warn!("{err}");
            }
            next_legs_ns = now_ns + topics.heartbeat().as_nanos() as u64;
        }
        beat.tick(now_ns);
        systemd.ping();
    }
    systemd.stopping();
    let last = leg_status(&link, SafeReason::Shutdown, &status);
    let _ = legs_out.send(&last);
    beat.set_safe_reason(SafeReason::Shutdown);
    beat.send_stopping();
    let c = beat.counters();
    info!("motion stopping: {} commands, skipped {:?}", c.published, c.skipped);
    Ok(())
}
