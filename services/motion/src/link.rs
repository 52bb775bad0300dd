//! The serial link to the leg controller, and the motion stage's fail-safe.
//!
//! [`LegLink`] speaks the leg protocol ([`pipetrack_common::wire`],
//! `docs/leg-protocol.md`) over any `Read + Write` port: the service gives
//! it a serial port ([`open_serial`], [`serial_link`]), tests a pseudo
//! terminal or an in-memory pipe. It is single-threaded and never sleeps:
//! the caller drives it with [`LegLink::send_command`] once per fresh
//! tracker state and [`LegLink::poll`] in between (at least every
//! [`LegLink::next_deadline`]; every 10 ms is plenty). Every method takes the
//! current time, so tests can run it on a synthetic clock.
//!
//! # Fail-safe
//! The link is in fail-safe while any [`Failsafe`] reason holds:
//! - `TRACK_STALE`: no [`LegLink::send_command`] (no fresh tracker state)
//!   for `track_timeout_ms` or more, or none yet;
//! - `LEAK`: the latest status reports a wet leak sensor, or any status
//!   since the link was created did and `latch_leak` is set (until
//!   [`LegLink::clear_leak_latch`]);
//! - `FAULT`: the latest status has a fault bit that is in `fault_mask`;
//! - `NO_STATUS`: connected, but no status received on this connection yet;
//! - `LINK_DOWN`: no port open.
//!
//! In fail-safe the legs get *neutral* setpoints — mode stop, the fail-safe
//! flag set, the caller's neutral joint angles, all jets 0 — instead of the
//! commands: at once when fail-safe starts, then every `neutral_resend_ms`,
//! and in place of every command. Entering, changing and leaving fail-safe
//! are logged with `tracing` (warn when a reason appears, info when one
//! clears).
//!
//! # Link loss and reconnection
//! The link is lost on a write error, a read error (other than "no data"),
//! end of stream (a read of 0 bytes), or when no valid status has arrived
//! for `status_timeout_ms` (counted from the connection when none has
//! arrived yet). Then one best-effort neutral frame is written (unless the
//! port just failed), the port is dropped and the caller's `connect`
//! closure is called again after a wait that starts at `backoff_initial_ms`
//! and doubles after every failed attempt or lost connection up to
//! `backoff_max_ms`; it goes back to `backoff_initial_ms` when a status
//! arrives (a connection that opens but never answers keeps backing off).
//! The first attempt is made at the first call after [`LegLink::new`].
//! After every (re)connection the first frame is preceded by a 0x00, which
//! ends any partial frame left in the controller's decoder.

use std::fmt;
use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

use pipetrack_common::config::InvalidConfig;
use pipetrack_common::wire::{
    self, DecodeError, Decoder, DecoderStats, Heartbeat, Message, Received, Setpoints, Status,
};
use pipetrack_common::{LegSetpoint, MotionCommand, MotionMode, LEG_COUNT};
use serde::{Deserialize, Serialize};

/// The `[motion.link]` configuration section. Every field has a default;
/// unknown keys are rejected.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// Serial device of the leg controller. Default `/dev/ttyUSB0`.
    pub port: String,
    /// Baud rate (8N1, no flow control). Default 115200.
    pub baud: u32,
    /// How long one read or write of the serial port may wait, ms
    /// ([`open_serial`]). Default 0: never wait (a read finds no data, a
    /// write finds the output buffer full → link lost), so the motion loop
    /// is never held up by the port.
    pub io_timeout_ms: u64,
    /// Fail-safe when no fresh tracker state for this long, ms. Default 250.
    pub track_timeout_ms: u64,
    /// Link lost when no valid status for this long, ms. Default 300.
    pub status_timeout_ms: u64,
    /// Heartbeat period, ms. Default 100.
    pub heartbeat_ms: u64,
    /// Period of the neutral setpoints while in fail-safe, ms. Default 50.
    pub neutral_resend_ms: u64,
    /// First reconnection wait, ms. Default 100.
    pub backoff_initial_ms: u64,
    /// Longest reconnection wait, ms. Default 2000.
    pub backoff_max_ms: u64,
    /// Whether a reported leak keeps the link in fail-safe after the
    /// sensor dries, until [`LegLink::clear_leak_latch`]. Default true.
    pub latch_leak: bool,
    /// Which status fault bits put the link in fail-safe. Default 0xFFFF
    /// (all, reserved bits included).
    pub fault_mask: u16,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            port: "/dev/ttyUSB0".to_string(),
            baud: 115_200,
            io_timeout_ms: 0,
            track_timeout_ms: 250,
            status_timeout_ms: 300,
            heartbeat_ms: 100,
            neutral_resend_ms: 50,
            backoff_initial_ms: 100,
            backoff_max_ms: 2000,
            latch_leak: true,
            fault_mask: 0xFFFF,
        }
    }
}

impl LinkConfig {
    /// Checks the values are usable: a non-empty port, baud > 0, the
    /// timeouts, periods and backoffs > 0, and `backoff_max_ms` ≥
    /// `backoff_initial_ms`. Returns the first failing field.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        if self.port.is_empty() {
            return Err(InvalidConfig::new("motion.link.port", "must not be empty"));
        }
        if self.baud == 0 {
            return Err(InvalidConfig::new("motion.link.baud", "must be > 0"));
        }
        for (name, v) in [
            ("motion.link.track_timeout_ms", self.track_timeout_ms),
            ("motion.link.status_timeout_ms", self.status_timeout_ms),
            ("motion.link.heartbeat_ms", self.heartbeat_ms),
            ("motion.link.neutral_resend_ms", self.neutral_resend_ms),
            ("motion.link.backoff_initial_ms", self.backoff_initial_ms),
        ] {
            if v == 0 {
                return Err(InvalidConfig::new(name, "must be > 0"));
            }
        }
        if self.backoff_max_ms < self.backoff_initial_ms {
            return Err(InvalidConfig::new(
                "motion.link.backoff_max_ms",
                format!("must be ≥ backoff_initial_ms ({})", self.backoff_initial_ms),
            ));
        }
        Ok(())
    }
}

/// The set of reasons the link is in fail-safe (empty: commanding the legs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Failsafe(u8);

impl Failsafe {
    /// No reason: not in fail-safe.
    pub const NONE: Failsafe = Failsafe(0);
    /// No fresh tracker state for `track_timeout_ms` (or none yet).
    pub const TRACK_STALE: Failsafe = Failsafe(1);
    /// A leak reported (or latched).
    pub const LEAK: Failsafe = Failsafe(2);
    /// A fault in `fault_mask` reported.
    pub const FAULT: Failsafe = Failsafe(4);
    /// Connected, no status yet on this connection.
    pub const NO_STATUS: Failsafe = Failsafe(8);
    /// No port open (lost, or never opened).
    pub const LINK_DOWN: Failsafe = Failsafe(16);

    const NAMES: [(Failsafe, &'static str); 5] = [
        (Failsafe::TRACK_STALE, "track_stale"),
        (Failsafe::LEAK, "leak"),
        (Failsafe::FAULT, "fault"),
        (Failsafe::NO_STATUS, "no_status"),
        (Failsafe::LINK_DOWN, "link_down"),
    ];

    /// Whether any reason holds.
    pub const fn is_active(self) -> bool {
        self.0 != 0
    }

    /// Whether every reason of `other` holds in `self`.
    pub const fn contains(self, other: Failsafe) -> bool {
        self.0 & other.0 == other.0
    }

    /// The raw bits (the constants' values or-ed).
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// The reasons of `self` that are not in `other`.
    pub const fn minus(self, other: Failsafe) -> Failsafe {
        Failsafe(self.0 & !other.0)
    }
}

impl std::ops::BitOr for Failsafe {
    type Output = Failsafe;
    fn bitor(self, rhs: Failsafe) -> Failsafe {
        Failsafe(self.0 | rhs.0)
    }
}

impl std::ops::BitOrAssign for Failsafe {
    fn bitor_assign(&mut self, rhs: Failsafe) {
        self.0 |= rhs.0;
    }
}

impl fmt::Display for Failsafe {
    /// The reason names joined by `+` in the order of the constants
    /// (`track_stale+leak`), or `none`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.is_active() {
            return f.write_str("none");
        }
        let mut first = true;
        for (flag, name) in Failsafe::NAMES {
            if self.contains(flag) {
                if !first {
                    f.write_str("+")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        Ok(())
    }
}

/// What [`LegLink::send_command`] did with a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sent {
    /// The command's setpoints were written.
    Command,
    /// The link is in fail-safe: neutral setpoints were written instead.
    Neutral,
    /// Nothing was written: no port, or the write failed (link lost).
    NotSent,
}

/// Counters of one link since it was created.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Calls of the `connect` closure.
    pub connect_attempts: u64,
    /// Of those, the ones that returned a port.
    pub connects: u64,
    /// Connections lost (write/read error, end of stream, status timeout).
    pub link_losses: u64,
    /// Command setpoints frames written.
    pub setpoints_sent: u64,
    /// Neutral setpoints frames written.
    pub neutral_sent: u64,
    /// Heartbeats written.
    pub heartbeats_sent: u64,
    /// Bytes written, delimiters and sync bytes included.
    pub bytes_sent: u64,
    /// Valid status frames received.
    pub statuses_received: u64,
    /// Valid heartbeats received.
    pub heartbeats_received: u64,
    /// Valid frames of a type the controller should not send (setpoints).
    pub unexpected_received: u64,
    /// Controller frames missed, from gaps in its sequence numbers on one
    /// connection (a jump of 65536 or more is taken as a restart, not counted).
    pub frames_missed: u64,
    /// Writes that failed.
    pub write_errors: u64,
    /// Reads that failed (errors other than "no data", and end of stream).
    pub read_errors: u64,
    /// Times the link entered fail-safe from normal operation.
    pub failsafe_entries: u64,
    /// The decoder's counters (bad frames by kind).
    pub decoder: DecoderStats,
}

/// The link to the leg controller over port type `P`, reopened with `F`.
/// Rules in the module documentation.
pub struct LegLink<P, F> {
    cfg: LinkConfig,
    neutral: [LegSetpoint; LEG_COUNT],
    connect: F,
    port: Option<P>,
    decoder: Decoder,
    tx: [u8; wire::MAX_FRAME_LEN + 1],
    tx_seq: u32,
    sync_pending: bool,
    started: Instant,
    last_track: Option<Instant>,
    connected_at: Option<Instant>,
    last_status_at: Option<Instant>,
    last_status: Option<Status>,
    last_rx_seq: Option<u32>,
    leak_latched: bool,
    controller_failsafe: bool,
    failsafe: Failsafe,
    next_heartbeat: Instant,
    next_neutral: Instant,
    next_attempt: Instant,
    backoff: Duration,
    stats: LinkStats,
}

/// Largest number of bytes one [`LegLink::poll`] reads (bounds its time).
const MAX_READ_PER_POLL: usize = 4096;

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

impl<P: Read + Write, F: FnMut() -> io::Result<P>> LegLink<P, F> {
    /// A link with settings `cfg` that sends `neutral` (joint angles; the
    /// thrust is forced to 0) in fail-safe and opens its port with
    /// `connect`; `now` is the start of its clock. Nothing is opened yet:
    /// the first [`LegLink::poll`] or [`LegLink::send_command`] tries.
    /// Starts in fail-safe (`TRACK_STALE` + `LINK_DOWN`).
    ///
    /// Errors: the first invalid field of `cfg` ([`LinkConfig::validate`]).
    pub fn new(
        cfg: LinkConfig,
        neutral: [LegSetpoint; LEG_COUNT],
        connect: F,
        now: Instant,
    ) -> Result<Self, InvalidConfig> {
        cfg.validate()?;
        let neutral = neutral.map(|l| LegSetpoint { thrust_n: 0.0, ..l });
        Ok(LegLink {
            backoff: ms(cfg.backoff_initial_ms),
            cfg,
            neutral,
            connect,
            port: None,
            decoder: Decoder::new(),
            tx: [0; wire::MAX_FRAME_LEN + 1],
            tx_seq: 0,
            sync_pending: true,
            started: now,
            last_track: None,
            connected_at: None,
            last_status_at: None,
            last_status: None,
            last_rx_seq: None,
            leak_latched: false,
            controller_failsafe: false,
            failsafe: Failsafe::TRACK_STALE | Failsafe::LINK_DOWN,
            next_heartbeat: now,
            next_neutral: now,
            next_attempt: now,
            stats: LinkStats::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &LinkConfig {
        &self.cfg
    }

    /// The current fail-safe reasons (as of the last call).
    pub fn failsafe(&self) -> Failsafe {
        self.failsafe
    }

    /// Whether a port is open.
    pub fn is_connected(&self) -> bool {
        self.port.is_some()
    }

    /// The latest valid status on the current connection, if any.
    pub fn last_status(&self) -> Option<&Status> {
        self.last_status.as_ref()
    }

    /// Whether the controller says (in its latest status or heartbeat) that
    /// it is in its own fail-safe.
    pub fn controller_failsafe(&self) -> bool {
        self.controller_failsafe
    }

    /// Whether a leak is latched (see `latch_leak`).
    pub fn leak_latched(&self) -> bool {
        self.leak_latched
    }

    /// The counters, with the decoder's.
    pub fn stats(&self) -> LinkStats {
        LinkStats {
            decoder: *self.decoder.stats(),
            ..self.stats
        }
    }

    /// The wait before the next reconnection attempt after a failure or loss.
    pub fn backoff(&self) -> Duration {
        self.backoff
    }

    /// Releases a latched leak; returns whether one was latched. The link
    /// stays in fail-safe while the latest status still reports a leak.
    pub fn clear_leak_latch(&mut self) -> bool {
        let was = std::mem::replace(&mut self.leak_latched, false);
        if was {
            tracing::info!("leg link: leak latch cleared by the operator");
        }
        was
    }

    /// Sends one fresh tracker state's command at time `now`: marks the
    /// track fresh, runs the link ([`LegLink::poll`]'s checks: reconnect,
    /// read statuses, timeouts, fail-safe), then writes the command's mode
    /// and leg setpoints — or neutral setpoints if in fail-safe — and a
    /// heartbeat if one is due. Returns what was written.
    pub fn send_command(&mut self, cmd: &MotionCommand, now: Instant) -> Sent {
        self.last_track = Some(now);
        self.service(now);
        let sent = if self.port.is_none() {
            Sent::NotSent
        } else if self.failsafe.is_active() {
            if self.send_neutral(now) {
                Sent::Neutral
            } else {
                Sent::NotSent
            }
        } else {
            let sp = Setpoints {
                mode: cmd.mode,
                failsafe: false,
                legs: cmd.legs,
            };
            if self.write(&Message::Setpoints(sp), now) {
                self.stats.setpoints_sent += 1;
                Sent::Command
            } else {
                Sent::NotSent
            }
        };
        if self.port.is_some() && now >= self.next_heartbeat {
            self.send_heartbeat(now);
        }
        sent
    }

    /// Runs the link at time `now`: a reconnection attempt if one is due;
    /// reads and handles everything the controller sent; the status
    /// timeout; the fail-safe reasons; then neutral setpoints if in
    /// fail-safe and due, and a heartbeat if due. Never waits longer than
    /// the port's own timeout per read (and reads at most 4 KiB).
    pub fn poll(&mut self, now: Instant) {
        self.service(now);
        if self.port.is_some() && self.failsafe.is_active() && now >= self.next_neutral {
            self.send_neutral(now);
        }
        if self.port.is_some() && now >= self.next_heartbeat {
            self.send_heartbeat(now);
        }
    }

    /// The latest time by which [`LegLink::poll`] should next be called for
    /// the timings to hold: the earliest of the next reconnection attempt
    /// (no port), the next heartbeat, the next neutral frame (in
    /// fail-safe), the status timeout, and the track timeout (track fresh).
    pub fn next_deadline(&self) -> Instant {
        let Some(connected_at) = self.connected_at else {
            return self.next_attempt;
        };
        let mut t = self.next_heartbeat;
        if self.failsafe.is_active() {
            t = t.min(self.next_neutral);
        }
        t = t.min(self.last_status_at.unwrap_or(connected_at) + ms(self.cfg.status_timeout_ms));
        if let Some(track) = self.last_track {
            let stale_at = track + ms(self.cfg.track_timeout_ms);
            if !self.failsafe.contains(Failsafe::TRACK_STALE) {
                t = t.min(stale_at);
            }
        }
        t
    }

    /// Reconnect, read, timeouts, fail-safe reasons.
    fn service(&mut self, now: Instant) {
        if self.port.is_none() && now >= self.next_attempt {
            self.try_connect(now);
        }
        if self.port.is_some() {
            self.read_available(now);
        }
        if let Some(connected_at) = self.connected_at {
            let since = self.last_status_at.unwrap_or(connected_at);
            let silent = now.saturating_duration_since(since);
            if silent >= ms(self.cfg.status_timeout_ms) {
                let why = format!("no status for {} ms", silent.as_millis());
                self.lose_link(now, &why, true);
            }
        }
        self.update_failsafe(now);
    }

    fn try_connect(&mut self, now: Instant) {
        self.stats.connect_attempts += 1;
        match (self.connect)() {
            Ok(p) => {
                self.port = Some(p);
                self.stats.connects += 1;
                self.connected_at = Some(now);
                self.last_status_at = None;
                self.last_status = None;
                self.last_rx_seq = None;
                self.sync_pending = true;
                self.decoder.reset();
                self.next_heartbeat = now;
                self.next_neutral = now;
                tracing::info!(
                    attempt = self.stats.connect_attempts,
                    "leg link: port open, waiting for the controller's status"
                );
            }
            Err(e) => {
                let wait = self.backoff;
                self.next_attempt = now + wait;
                self.backoff = (wait * 2).min(ms(self.cfg.backoff_max_ms));
                tracing::warn!(
                    error = %e,
                    attempt = self.stats.connect_attempts,
                    retry_in_ms = wait.as_millis() as u64,
                    "leg link: cannot open the port"
                );
            }
        }
    }

    fn read_available(&mut self, now: Instant) {
        let mut rx = [0u8; 256];
        let mut total = 0usize;
        loop {
            let Some(port) = self.port.as_mut() else {
                return;
            };
            match port.read(&mut rx) {
                Ok(0) => {
                    self.stats.read_errors += 1;
                    self.lose_link(now, &"end of stream", false);
                    return;
                }
                Ok(n) => {
                    let mut input = &rx[..n];
                    while let Some(r) = self.decoder.next_frame(&mut input) {
                        self.on_frame(r, now);
                    }
                    total += n;
                    if n < rx.len() || total >= MAX_READ_PER_POLL {
                        return;
                    }
                }
                Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => return,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    self.stats.read_errors += 1;
                    let why = format!("read error: {e}");
                    self.lose_link(now, &why, false);
                    return;
                }
            }
        }
    }

    fn on_frame(&mut self, r: Result<Received, DecodeError>, now: Instant) {
        let f = match r {
            Ok(f) => f,
            Err(e) => {
                tracing::debug!(error = %e, "leg link: bad frame dropped");
                return;
            }
        };
        if let Some(prev) = self.last_rx_seq {
            let gap = f.seq.wrapping_sub(prev).wrapping_sub(1);
            if gap < 1 << 16 {
                self.stats.frames_missed += u64::from(gap);
            }
        }
        self.last_rx_seq = Some(f.seq);
        match f.message {
            Message::Status(s) => self.on_status(s, now),
            Message::Heartbeat(h) => {
                self.stats.heartbeats_received += 1;
                self.note_controller_failsafe(h.failsafe);
            }
            Message::Setpoints(_) => self.stats.unexpected_received += 1,
        }
    }

    fn on_status(&mut self, s: Status, now: Instant) {
        self.stats.statuses_received += 1;
        if self.last_status.is_none() {
            tracing::info!(
                battery_v = s.battery_v,
                leak = s.leak,
                faults = s.faults,
                "leg link: controller answering"
            );
            self.backoff = ms(self.cfg.backoff_initial_ms);
        }
        if s.leak != 0 && self.cfg.latch_leak && !self.leak_latched {
            self.leak_latched = true;
            tracing::error!(leak = s.leak, "leg controller reports a LEAK: fail-safe latched");
        }
        let faults = s.faults & self.cfg.fault_mask;
        if faults != self.last_status.map_or(0, |p| p.faults & self.cfg.fault_mask) {
            tracing::warn!(faults = faults, "leg controller fault flags changed");
        }
        self.note_controller_failsafe(s.failsafe);
        self.last_status = Some(s);
        self.last_status_at = Some(now);
    }

    fn note_controller_failsafe(&mut self, on: bool) {
        if on != self.controller_failsafe {
            self.controller_failsafe = on;
            tracing::info!(failsafe = on, "leg controller's own fail-safe changed");
        }
    }

    fn update_failsafe(&mut self, now: Instant) {
        let mut f = Failsafe::NONE;
        if self
            .last_track
            .is_none_or(|t| now.saturating_duration_since(t) >= ms(self.cfg.track_timeout_ms))
        {
            f |= Failsafe::TRACK_STALE;
        }
        if self.port.is_none() {
            f |= Failsafe::LINK_DOWN;
        } else if self.last_status.is_none() {
            f |= Failsafe::NO_STATUS;
        }
        let st = self.last_status;
        if self.leak_latched || st.is_some_and(|s| s.leak != 0) {
            f |= Failsafe::LEAK;
        }
        if st.is_some_and(|s| s.faults & self.cfg.fault_mask != 0) {
            f |= Failsafe::FAULT;
        }
        let old = self.failsafe;
        if f == old {
            return;
        }
        self.failsafe = f;
        let added = f.minus(old);
        let cleared = old.minus(f);
        if !old.is_active() {
            self.stats.failsafe_entries += 1;
            self.next_neutral = now;
            tracing::warn!(reasons = %f, "leg link fail-safe: jets off, legs neutral");
        } else if !f.is_active() {
            tracing::info!(cleared = %cleared, "leg link fail-safe cleared: commanding the legs");
        } else if added.is_active() {
            tracing::warn!(reasons = %f, added = %added, cleared = %cleared, "leg link fail-safe reasons changed");
        } else {
            tracing::info!(reasons = %f, cleared = %cleared, "leg link fail-safe reasons changed");
        }
    }

    fn neutral_message(&self) -> Message {
        Message::Setpoints(Setpoints {
            mode: MotionMode::Stop,
            failsafe: true,
            legs: self.neutral,
        })
    }

    fn send_neutral(&mut self, now: Instant) -> bool {
        self.next_neutral = now + ms(self.cfg.neutral_resend_ms);
        let ok = self.write(&self.neutral_message(), now);
        if ok {
            self.stats.neutral_sent += 1;
        }
        ok
    }

    fn send_heartbeat(&mut self, now: Instant) {
        self.next_heartbeat = now + ms(self.cfg.heartbeat_ms);
        let hb = Heartbeat {
            uptime_ms: now.saturating_duration_since(self.started).as_millis() as u32,
            failsafe: self.failsafe.is_active(),
        };
        if self.write(&Message::Heartbeat(hb), now) {
            self.stats.heartbeats_sent += 1;
        }
    }

    /// Encodes `msg` (after a 0x00 if a sync is pending) and writes it; a
    /// failed write loses the link. Returns whether it was written.
    fn write(&mut self, msg: &Message, now: Instant) -> bool {
        let Some(port) = self.port.as_mut() else {
            return false;
        };
        let off = usize::from(self.sync_pending);
        self.tx[0] = 0;
        let Ok(n) = wire::encode(self.tx_seq, msg, &mut self.tx[off..]) else {
            return false; // Unreachable: the buffer holds the longest frame.
        };
        match port.write_all(&self.tx[..off + n]) {
            Ok(()) => {
                self.tx_seq = self.tx_seq.wrapping_add(1);
                self.sync_pending = false;
                self.stats.bytes_sent += (off + n) as u64;
                true
            }
            Err(e) => {
                self.stats.write_errors += 1;
                let why = format!("write error: {e}");
                self.lose_link(now, &why, false);
                false
            }
        }
    }

    /// Drops the port (after a best-effort neutral frame if `try_neutral`)
    /// and schedules the next attempt.
    fn lose_link(&mut self, now: Instant, why: &dyn fmt::Display, try_neutral: bool) {
        let Some(mut port) = self.port.take() else {
            return;
        };
        if try_neutral {
            let msg = self.neutral_message();
            if let Ok(n) = wire::encode(self.tx_seq, &msg, &mut self.tx) {
                if port.write_all(&self.tx[..n]).is_ok() {
                    self.tx_seq = self.tx_seq.wrapping_add(1);
                    self.stats.neutral_sent += 1;
                    self.stats.bytes_sent += n as u64;
                }
            }
        }
        drop(port);
        self.stats.link_losses += 1;
        self.connected_at = None;
        self.last_status_at = None;
        self.last_status = None;
        self.last_rx_seq = None;
        self.decoder.reset();
        let wait = self.backoff;
        self.next_attempt = now + wait;
        self.backoff = (wait * 2).min(ms(self.cfg.backoff_max_ms));
        tracing::warn!(
            reason = %why,
            retry_in_ms = wait.as_millis() as u64,
            "leg link lost"
        );
    }
}

/// Opens the serial port of `cfg` (`port`, `baud`, 8N1, no flow control,
/// `io_timeout_ms` for reads and writes, exclusive access) and discards
/// whatever is already in its input buffer.
///
/// Errors: the device cannot be opened or configured (the serialport error
/// as an `io::Error`: `NotFound` for a missing device).
pub fn open_serial(cfg: &LinkConfig) -> io::Result<Box<dyn serialport::SerialPort>> {
    let port = serialport::new(&cfg.port, cfg.baud)
        .timeout(ms(cfg.io_timeout_ms))
        .open()
        .map_err(io::Error::from)?;
    // Stale bytes would only be counted as bad frames; best effort.
    let _ = port.clear(serialport::ClearBuffer::Input);
    Ok(port)
}

/// The link the motion service uses: a serial port reopened by [`open_serial`].
pub type SerialLegLink =
    LegLink<Box<dyn serialport::SerialPort>, Box<dyn FnMut() -> io::Result<Box<dyn serialport::SerialPort>> + Send>>;

/// A [`SerialLegLink`] for `cfg` with neutral joints `neutral` (the mixer's
/// [`Mixer::neutral`](crate::Mixer::neutral)), clock starting at `now`.
///
/// Errors: as [`LegLink::new`].
pub fn serial_link(
    cfg: LinkConfig,
    neutral: [LegSetpoint; LEG_COUNT],
    now: Instant,
) -> Result<SerialLegLink, InvalidConfig> {
    let open_cfg = cfg.clone();
    let connect: Box<dyn FnMut() -> io::Result<Box<dyn serialport::SerialPort>> + Send> =
        Box::new(move || open_serial(&open_cfg));
    LegLink::new(cfg, neutral, connect, now)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_common::config::section_from_str;
    use pipetrack_common::wire::{encode, fault, MAX_FRAME_LEN};
    use std::cell::{Cell, RefCell};
    use std::collections::VecDeque;
    use std::rc::Rc;

    /// An in-memory port: `rx` is what the controller sent, `tx` what the
    /// link wrote. Reads of an empty `rx` say WouldBlock.
    #[derive(Clone, Default)]
    struct MemPort {
        rx: Rc<RefCell<VecDeque<u8>>>,
        tx: Rc<RefCell<Vec<u8>>>,
        fail_writes: Rc<Cell<bool>>,
        eof: Rc<Cell<bool>>,
    }

    impl Read for MemPort {
        fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
            if self.eof.get() {
                return Ok(0);
            }
            let mut rx = self.rx.borrow_mut();
            if rx.is_empty() {
                return Err(io::ErrorKind::WouldBlock.into());
            }
            let n = buf.len().min(rx.len());
            for (b, v) in buf.iter_mut().zip(rx.drain(..n)) {
                *b = v;
            }
            Ok(n)
        }
    }

    impl Write for MemPort {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.fail_writes.get() {
                return Err(io::ErrorKind::BrokenPipe.into());
            }
            self.tx.borrow_mut().extend_from_slice(buf);
            Ok(buf.len())
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl MemPort {
        fn push(&self, seq: u32, msg: &Message) {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let n = encode(seq, msg, &mut buf).unwrap();
            self.rx.borrow_mut().extend(&buf[..n]);
        }
        /// Decodes and removes everything written so far.
        fn take_sent(&self) -> Vec<Message> {
            let bytes = std::mem::take(&mut *self.tx.borrow_mut());
            let mut dec = Decoder::new();
            let mut out = Vec::new();
            dec.feed(&bytes, |r| out.push(r.expect("the link writes valid frames").message));
            assert_eq!(dec.pending(), 0, "a partial frame was written");
            out
        }
    }

    fn status(leak: u8, faults: u16) -> Message {
        Message::Status(Status {
            battery_v: 15.0,
            leak,
            faults,
            ..Status::default()
        })
    }

    fn command(thrust: f32) -> MotionCommand {
        MotionCommand {
            mode: MotionMode::Follow,
            legs: [LegSetpoint {
                hip_yaw_rad: 0.25,
                nozzle_pitch_rad: 0.0,
                thrust_n: thrust,
            }; LEG_COUNT],
            ..MotionCommand::default()
        }
    }

    fn neutral() -> [LegSetpoint; LEG_COUNT] {
        [LegSetpoint {
            hip_yaw_rad: 0.0,
            nozzle_pitch_rad: 0.1,
            thrust_n: 5.0, // forced to 0 by the link
        }; LEG_COUNT]
    }

    fn setpoints(m: &[Message]) -> Vec<Setpoints> {
        m.iter()
            .filter_map(|m| match m {
                Message::Setpoints(s) => Some(*s),
                _ => None,
            })
            .collect()
    }

    fn is_neutral(s: &Setpoints) -> bool {
        s.failsafe
            && s.mode == MotionMode::Stop
            && s.legs
                .iter()
                .all(|l| l.thrust_n == 0.0 && (l.nozzle_pitch_rad - 0.1).abs() < 1e-4)
    }

    type Connect = Box<dyn FnMut() -> io::Result<MemPort>>;
    type TestLink = LegLink<MemPort, Connect>;

    fn boxed(f: impl FnMut() -> io::Result<MemPort> + 'static) -> Connect {
        Box::new(f)
    }

    /// A link whose connect always gives (a clone of) `port`, already past
    /// its first status at `t0 + 1 ms` and with a fresh track.
    fn running(cfg: LinkConfig, port: &MemPort, t0: Instant) -> TestLink {
        let p = port.clone();
        let mut link: TestLink = LegLink::new(cfg, neutral(), boxed(move || Ok(p.clone())), t0).unwrap();
        link.poll(t0);
        assert!(link.is_connected());
        assert_eq!(link.failsafe(), Failsafe::TRACK_STALE | Failsafe::NO_STATUS);
        port.push(0, &status(0, 0));
        link.send_command(&command(1.0), t0 + ms(1));
        port.take_sent();
        assert_eq!(link.failsafe(), Failsafe::NONE);
        link
    }

    #[test]
    fn config_defaults_load_and_validate() {
        let c = LinkConfig::default();
        assert!(c.validate().is_ok());
        assert_eq!((c.baud, c.track_timeout_ms, c.heartbeat_ms), (115_200, 250, 100));
        let c: LinkConfig = section_from_str(
            "[motion.link]\nport = \"/dev/ttyACM1\"\nbackoff_max_ms = 500\n",
            "motion.link",
            "t",
        )
        .unwrap();
        assert_eq!(c.port, "/dev/ttyACM1");
        assert_eq!(c.backoff_max_ms, 500);
        assert_eq!(c.status_timeout_ms, 300);
        let e = section_from_str::<LinkConfig>("[motion.link]\nbaudrate = 9600\n", "motion.link", "t").unwrap_err();
        assert!(e.to_string().contains("baudrate"), "{e}");
        let bad = LinkConfig {
            backoff_max_ms: 10,
            ..LinkConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "motion.link.backoff_max_ms");
        let bad = LinkConfig {
            heartbeat_ms: 0,
            ..LinkConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "motion.link.heartbeat_ms");
        assert_eq!(
            format!("{}", Failsafe::TRACK_STALE | Failsafe::LINK_DOWN),
            "track_stale+link_down"
        );
        assert_eq!(Failsafe::NONE.to_string(), "none");
    }

    #[test]
    fn start_up_sends_sync_neutral_and_heartbeat_then_commands() {
        let t0 = Instant::now();
        let port = MemPort::default();
        let p = port.clone();
        let mut link: TestLink =
            LegLink::new(LinkConfig::default(), neutral(), boxed(move || Ok(p.clone())), t0).unwrap();
        assert_eq!(link.failsafe(), Failsafe::TRACK_STALE | Failsafe::LINK_DOWN);
        link.poll(t0);
        assert_eq!(link.stats().connects, 1);
        assert_eq!(port.tx.borrow()[0], 0, "a sync byte before the first frame");
        let sent = port.take_sent();
        assert_eq!(sent.len(), 2);
        assert!(is_neutral(&setpoints(&sent)[0]));
        assert!(matches!(sent[1], Message::Heartbeat(Heartbeat { failsafe: true, .. })));
        // A command before any status: still neutral.
        assert_eq!(link.send_command(&command(1.5), t0 + ms(5)), Sent::Neutral);
        assert!(is_neutral(&setpoints(&port.take_sent())[0]));
        port.push(0, &status(0, 0));
        assert_eq!(link.send_command(&command(1.5), t0 + ms(10)), Sent::Command);
        assert_eq!(link.failsafe(), Failsafe::NONE);
        let sp = setpoints(&port.take_sent());
        assert_eq!(sp.len(), 1);
        assert!(!sp[0].failsafe);
        assert_eq!(sp[0].mode, MotionMode::Follow);
        assert_eq!(sp[0].legs[2].thrust_n, 1.5);
        assert_eq!(sp[0].legs[2].hip_yaw_rad, 0.25);
        assert_eq!(link.stats().failsafe_entries, 0);
        assert_eq!(link.stats().statuses_received, 1);
    }

    #[test]
    fn stale_track_goes_neutral_at_the_timeout_and_repeats() {
        let t0 = Instant::now();
        let port = MemPort::default();
        let mut link = running(LinkConfig::default(), &port, t0);
        let last = t0 + ms(1);
        // Keep the status fresh; no more commands.
        for t in [100u64, 200, 250] {
            port.push(1, &status(0, 0));
            link.poll(last + ms(t - 1));
            assert_eq!(link.failsafe(), Failsafe::NONE, "at {} ms", t - 1);
            assert!(setpoints(&port.take_sent()).is_empty());
        }
        link.poll(last + ms(250));
        assert_eq!(link.failsafe(), Failsafe::TRACK_STALE);
        let sp = setpoints(&port.take_sent());
        assert_eq!(sp.len(), 1);
        assert!(is_neutral(&sp[0]));
        assert_eq!(link.stats().failsafe_entries, 1);
        // Resent every 50 ms.
        link.poll(last + ms(299));
        assert!(setpoints(&port.take_sent()).is_empty());
        port.push(2, &status(0, 0));
        link.poll(last + ms(300));
        assert_eq!(setpoints(&port.take_sent()).len(), 1);
        // A fresh command ends it at once.
        assert_eq!(link.send_command(&command(1.0), last + ms(310)), Sent::Command);
        assert_eq!(link.failsafe(), Failsafe::NONE);
        let d = link.next_deadline();
        assert!(d > last + ms(310) && d <= last + ms(310 + 250), "{:?}", d - last);
    }

    #[test]
    fn leak_latches_and_fault_follows_the_status() {
        let t0 = Instant::now();
        let port = MemPort::default();
        let cfg = LinkConfig {
            fault_mask: !fault::UNDERVOLTAGE,
            ..LinkConfig::default()
        };
        let mut link = running(cfg, &port, t0);
        let mut t = t0 + ms(10);
        // An unmasked fault bit does nothing.
        port.push(1, &status(0, fault::UNDERVOLTAGE));
        assert_eq!(link.send_command(&command(1.0), t), Sent::Command);
        // A masked one: neutral until it clears.
        port.push(2, &status(0, fault::OVERCURRENT));
        t += ms(10);
        assert_eq!(link.send_command(&command(1.0), t), Sent::Neutral);
        assert_eq!(link.failsafe(), Failsafe::FAULT);
        port.push(3, &status(0, 0));
        t += ms(10);
        assert_eq!(link.send_command(&command(1.0), t), Sent::Command);
        // Leak: neutral, and it stays after the sensor dries.
        port.take_sent();
        port.push(4, &status(1, 0));
        t += ms(10);
        link.poll(t);
        assert_eq!(link.failsafe(), Failsafe::LEAK);
        assert!(is_neutral(&setpoints(&port.take_sent())[0]), "neutral at once");
        port.push(5, &status(0, 0));
        t += ms(10);
        assert_eq!(link.send_command(&command(1.0), t), Sent::Neutral);
        assert!(link.leak_latched());
        assert!(link.clear_leak_latch());
        t += ms(10);
        assert_eq!(link.send_command(&command(1.0), t), Sent::Command);
        assert_eq!(link.stats().failsafe_entries, 2);
        assert_eq!(link.stats().frames_missed, 0);
    }

    #[test]
    fn leak_without_latch_clears_with_the_sensor() {
        let t0 = Instant::now();
        let port = MemPort::default();
        let cfg = LinkConfig {
            latch_leak: false,
            ..LinkConfig::default()
        };
        let mut link = running(cfg, &port, t0);
        port.push(1, &status(4, 0));
        assert_eq!(link.send_command(&command(1.0), t0 + ms(10)), Sent::Neutral);
        port.push(2, &status(0, 0));
        assert_eq!(link.send_command(&command(1.0), t0 + ms(20)), Sent::Command);
    }

    #[test]
    fn reconnects_with_doubling_backoff_reset_by_a_status() {
        let t0 = Instant::now();
        let port = MemPort::default();
        let attempts: Rc<RefCell<Vec<u32>>> = Rc::default();
        let fail_first = Rc::new(Cell::new(3u32));
        let (p, a, f) = (port.clone(), attempts.clone(), fail_first.clone());
        let count = Rc::new(Cell::new(0u32));
        let cfg = LinkConfig {
            backoff_initial_ms: 100,
            backoff_max_ms: 300,
            ..LinkConfig::default()
        };
        let mut link: TestLink = LegLink::new(
            cfg,
            neutral(),
            boxed(move || {
                count.set(count.get() + 1);
                a.borrow_mut().push(count.get());
                if f.get() > 0 {
                    f.set(f.get() - 1);
                    Err(io::ErrorKind::NotFound.into())
                } else {
                    Ok(p.clone())
                }
            }),
            t0,
        )
        .unwrap();
        // Attempts at 0, 100, 300 (100 + 200), 600 (300 + 300, capped).
        let mut tried_at = Vec::new();
        for t in 0..=700u64 {
            let before = link.stats().connect_attempts;
            link.poll(t0 + ms(t));
            if link.stats().connect_attempts > before {
                tried_at.push(t);
            }
            if link.is_connected() {
                break;
            }
        }
        assert_eq!(tried_at, [0, 100, 300, 600]);
        assert_eq!(link.stats().connects, 1);
        assert_eq!(link.failsafe(), Failsafe::TRACK_STALE | Failsafe::NO_STATUS);
        // Never answers: lost after status_timeout (300 ms), next attempt
        // after the capped 300 ms, which connects again.
        link.poll(t0 + ms(899));
        assert!(link.is_connected());
        port.take_sent();
        link.poll(t0 + ms(900));
        assert!(!link.is_connected());
        assert_eq!(link.failsafe(), Failsafe::TRACK_STALE | Failsafe::LINK_DOWN);
        let sp = setpoints(&port.take_sent());
        assert!(is_neutral(&sp[0]), "a last neutral frame before closing");
        assert_eq!(link.next_deadline(), t0 + ms(1200));
        link.poll(t0 + ms(1199));
        assert!(!link.is_connected());
        link.poll(t0 + ms(1200));
        assert!(link.is_connected());
        // A status resets the backoff.
        port.push(0, &status(0, 0));
        link.poll(t0 + ms(1210));
        assert_eq!(link.backoff(), ms(100));
        assert_eq!(link.failsafe(), Failsafe::TRACK_STALE);
        // A write error loses the link; the retry comes 100 ms later.
        port.fail_writes.set(true);
        assert_eq!(link.send_command(&command(1.0), t0 + ms(1220)), Sent::NotSent);
        assert!(!link.is_connected());
        port.fail_writes.set(false);
        link.poll(t0 + ms(1319));
        assert!(!link.is_connected());
        link.poll(t0 + ms(1320));
        assert!(link.is_connected());
        let s = link.stats();
        assert_eq!(
            (s.connect_attempts, s.connects, s.link_losses, s.write_errors),
            (6, 3, 2, 1)
        );
        assert_eq!(attempts.borrow().len(), 6);
    }

    #[test]
    fn end_of_stream_loses_the_link_and_garbage_is_counted() {
        let t0 = Instant::now();
        let port = MemPort::default();
        let mut link = running(LinkConfig::default(), &port, t0);
        // Garbage, a truncated status, a bad CRC, then a good status.
        port.rx.borrow_mut().extend([0x13, 0x37, 0xFF, 0x00, 0x42, 0x00]);
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(7, &status(0, 0), &mut buf).unwrap();
        port.rx.borrow_mut().extend(&buf[..n / 2]);
        port.rx.borrow_mut().push_back(0);
        let mut bad = buf;
        bad[n - 3] ^= 0x01; // the CRC low byte, a data byte of the last COBS block
        port.rx.borrow_mut().extend(&bad[..n]);
        port.push(8, &status(0, 0));
        assert_eq!(link.send_command(&command(1.0), t0 + ms(10)), Sent::Command);
        let s = link.stats();
        assert_eq!(s.decoder.errors(), 4, "{:?}", s.decoder);
        assert_eq!((s.decoder.cobs, s.decoder.crc), (2, 2), "{:?}", s.decoder);
        assert_eq!(s.statuses_received, 2);
        assert_eq!(s.frames_missed, 7, "seq 0 then 8");
        assert!(link.is_connected());
        port.eof.set(true);
        link.poll(t0 + ms(20));
        assert!(!link.is_connected());
        assert_eq!(link.stats().read_errors, 1);
        assert!(link.failsafe().contains(Failsafe::LINK_DOWN));
    }
}
