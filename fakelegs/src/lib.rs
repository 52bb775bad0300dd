//! pipetrack-fakelegs: a fake leg controller that speaks the leg protocol
//! (`docs/leg-protocol.md`, [`pipetrack_common::wire`]), for tests, the
//! simulator and `pipetrack fake-legs`.
//!
//! It behaves like the real controller as far as the motion stage can tell:
//! it decodes setpoints and heartbeats from any byte stream (garbage
//! included), moves its joints toward the setpoints with a first-order
//! servo lag, applies the thrust at once, sends a status every
//! `status_period_ms` and a heartbeat every `heartbeat_ms` whether or not it
//! hears anything, and enters its own fail-safe (jets off, legs neutral,
//! the state bit set) when no valid setpoints frame has arrived for
//! `failsafe_timeout_ms`. A test can make it report a leak, faults or
//! another battery voltage, fall silent, or send garbage and malformed
//! frames ([`Injection`]). It logs what it was told with `tracing` (every
//! setpoints frame at debug, mode and fail-safe changes at info) and keeps
//! the last `log_capacity` setpoints frames with their arrival time.
//!
//! - [`FakeLegs`]: the controller itself, driven with explicit times and
//!   byte buffers (no thread, no I/O), so it can run on a synthetic clock.
//! - [`spawn`]: runs one on a port (anything `Read + Write` whose reads
//!   return within a few milliseconds) in a thread; the
//!   [`FakeLegsHandle`] inspects, injects and stops it.
//! - [`spawn_on_pty`] / [`run_on_pty`]: the same on a new pseudo terminal
//!   (`serialport::TTYPort::pair`), whose slave path a client opens like a
//!   serial device.

use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use pipetrack_common::config::InvalidConfig;
use pipetrack_common::wire::{
    crc16, encode, encode_body, frame_body, Decoder, DecoderStats, Heartbeat, LegJoints, Message, Setpoints, Status,
    CRC_LEN, MAX_BODY_LEN, MAX_ENCODED_LEN, MAX_FRAME_LEN,
};
use pipetrack_common::{MotionMode, LEG_COUNT};
use serde::{Deserialize, Serialize};

/// Settings of the fake controller: the `[fake_legs]` configuration
/// section. Every field has a default; unknown keys are rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FakeLegsConfig {
    /// Status period, ms. Default 50 (20 Hz).
    pub status_period_ms: u64,
    /// Heartbeat period, ms. Default 100.
    pub heartbeat_ms: u64,
    /// Own fail-safe after this long without valid setpoints, ms. Default 250.
    pub failsafe_timeout_ms: u64,
    /// Time constant of the joints' first-order lag, ms; 0 = joints jump to
    /// the setpoint. Default 80.
    pub servo_tau_ms: f64,
    /// Battery voltage reported, volts. Default 15.2.
    pub battery_v: f32,
    /// Joint angles [hip yaw, nozzle pitch] of every leg in fail-safe,
    /// radians. Default [0, 0].
    pub neutral_joints_rad: [f32; 2],
    /// Setpoints frames kept in the log ([`FakeLegs::log`]). Default 256.
    pub log_capacity: usize,
    /// Read timeout of the port in [`spawn_on_pty`], ms (the thread's
    /// longest sleep when nothing arrives). Default 2.
    pub io_timeout_ms: u64,
}

impl Default for FakeLegsConfig {
    fn default() -> Self {
        FakeLegsConfig {
            status_period_ms: 50,
            heartbeat_ms: 100,
            failsafe_timeout_ms: 250,
            servo_tau_ms: 80.0,
            battery_v: 15.2,
            neutral_joints_rad: [0.0, 0.0],
            log_capacity: 256,
            io_timeout_ms: 2,
        }
    }
}

impl FakeLegsConfig {
    /// Checks the values: the periods and the fail-safe timeout > 0, the
    /// servo time constant finite and ≥ 0, the battery voltage and neutral
    /// angles finite. Returns the first failing field.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        for (name, v) in [
            ("fake_legs.status_period_ms", self.status_period_ms),
            ("fake_legs.heartbeat_ms", self.heartbeat_ms),
            ("fake_legs.failsafe_timeout_ms", self.failsafe_timeout_ms),
        ] {
            if v == 0 {
                return Err(InvalidConfig::new(name, "must be > 0"));
            }
        }
        if !(self.servo_tau_ms >= 0.0 && self.servo_tau_ms.is_finite()) {
            return Err(InvalidConfig::new("fake_legs.servo_tau_ms", "must be finite and ≥ 0"));
        }
        if !self.battery_v.is_finite() {
            return Err(InvalidConfig::new("fake_legs.battery_v", "must be finite"));
        }
        if !self.neutral_joints_rad.iter().all(|a| a.is_finite()) {
            return Err(InvalidConfig::new("fake_legs.neutral_joints_rad", "must be finite"));
        }
        Ok(())
    }
}

/// Something a test tells the fake controller to send, once, at its next
/// [`FakeLegs::update`]. What the host's decoder should count is given for
/// each (injected frames reuse the controller's current sequence number and
/// do not advance it).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Injection {
    /// These bytes, as they are. Without a 0x00 at their end they run into
    /// the next frame, which is then lost too (the host sees one bad frame).
    Garbage(Vec<u8>),
    /// The first half of a status frame, then 0x00: one COBS, truncated or
    /// CRC error, depending on where the cut falls.
    TruncatedFrame,
    /// A status frame with its CRC altered: one CRC error.
    BadCrc,
    /// A status frame of protocol version 2 (valid CRC): one version error.
    WrongVersion,
    /// A frame of type 0x7F (valid CRC): one unknown-type error.
    UnknownType,
    /// A status frame one payload byte short (valid CRC): one truncated error.
    ShortPayload,
    /// Twice the longest frame of non-zero bytes, then 0x00: one overlong error.
    Overlong,
}

/// One setpoints frame as received.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Logged {
    /// When it was decoded (the `now` given to [`FakeLegs::receive`]).
    pub at: Instant,
    /// Its sequence number.
    pub seq: u32,
    /// What it said.
    pub setpoints: Setpoints,
}

/// What the fake controller has done since it was created.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FakeLegsCounters {
    /// Valid setpoints frames received.
    pub setpoints_received: u64,
    /// Of those, the ones flagged as the host's fail-safe (neutral) setpoints.
    pub neutral_received: u64,
    /// Valid heartbeats received.
    pub heartbeats_received: u64,
    /// Valid frames of a type the host should not send (status).
    pub unexpected_received: u64,
    /// Status frames sent.
    pub statuses_sent: u64,
    /// Heartbeats sent.
    pub heartbeats_sent: u64,
    /// Injections sent.
    pub injections_sent: u64,
    /// Times it entered its own fail-safe.
    pub failsafe_entries: u64,
    /// Port reads that failed (the runner's; no peer, hang-up).
    pub read_errors: u64,
    /// Port writes that failed (the runner's).
    pub write_errors: u64,
    /// The decoder's counters.
    pub decoder: DecoderStats,
}

/// The fake leg controller. See the crate documentation for its behaviour.
#[derive(Clone, Debug)]
pub struct FakeLegs {
    cfg: FakeLegsConfig,
    decoder: Decoder,
    started: Instant,
    last_update: Instant,
    joints: [LegJoints; LEG_COUNT],
    target: [LegJoints; LEG_COUNT],
    thrust: [f32; LEG_COUNT],
    mode: MotionMode,
    last_setpoints_at: Option<Instant>,
    last_setpoint_seq: u32,
    failsafe: bool,
    host_failsafe: bool,
    leak: u8,
    faults: u16,
    battery_v: f32,
    silent: bool,
    tx_seq: u32,
    sync_pending: bool,
    next_status: Instant,
    next_heartbeat: Instant,
    pending: VecDeque<Injection>,
    log: VecDeque<Logged>,
    counters: FakeLegsCounters,
}

impl FakeLegs {
    /// A controller with settings `cfg`, powered up at `now`: joints at the
    /// neutral angles, jets off, in fail-safe (no setpoints yet); its first
    /// status and heartbeat go out at the first [`FakeLegs::update`],
    /// preceded by one 0x00.
    ///
    /// Errors: the first invalid field of `cfg` ([`FakeLegsConfig::validate`]).
    pub fn new(cfg: FakeLegsConfig, now: Instant) -> Result<Self, InvalidConfig> {
        cfg.validate()?;
        let neutral = neutral_joints(&cfg);
        Ok(FakeLegs {
            battery_v: cfg.battery_v,
            log: VecDeque::with_capacity(cfg.log_capacity),
            cfg,
            decoder: Decoder::new(),
            started: now,
            last_update: now,
            joints: neutral,
            target: neutral,
            thrust: [0.0; LEG_COUNT],
            mode: MotionMode::Stop,
            last_setpoints_at: None,
            last_setpoint_seq: 0,
            failsafe: true,
            host_failsafe: false,
            leak: 0,
            faults: 0,
            silent: false,
            tx_seq: 0,
            sync_pending: true,
            next_status: now,
            next_heartbeat: now,
            pending: VecDeque::new(),
            counters: FakeLegsCounters::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &FakeLegsConfig {
        &self.cfg
    }

    /// Decodes `bytes` (any chunk of the stream) received at `now` and acts
    /// on every valid frame: setpoints set the joint targets, the thrust and
    /// the mode, leave the fail-safe and are logged; heartbeats note the
    /// host's fail-safe flag. Bad frames are only counted.
    pub fn receive(&mut self, bytes: &[u8], now: Instant) {
        let mut input = bytes;
        while let Some(r) = self.decoder.next_frame(&mut input) {
            let Ok(frame) = r else { continue };
            match frame.message {
                Message::Setpoints(s) => self.on_setpoints(frame.seq, s, now),
                Message::Heartbeat(h) => {
                    self.counters.heartbeats_received += 1;
                    self.note_host_failsafe(h.failsafe);
                }
                Message::Status(_) => self.counters.unexpected_received += 1,
            }
        }
    }

    fn on_setpoints(&mut self, seq: u32, s: Setpoints, now: Instant) {
        self.counters.setpoints_received += 1;
        if s.failsafe {
            self.counters.neutral_received += 1;
        }
        tracing::debug!(
            seq = seq,
            mode = s.mode.name(),
            failsafe = s.failsafe,
            thrust_n = ?s.legs.map(|l| l.thrust_n),
            "fake legs: setpoints"
        );
        if self.failsafe {
            self.failsafe = false;
            tracing::info!(seq = seq, "fake legs: setpoints again, leaving fail-safe");
        }
        if s.mode != self.mode {
            tracing::info!(
                from = self.mode.name(),
                to = s.mode.name(),
                seq = seq,
                "fake legs: told a new mode"
            );
            self.mode = s.mode;
        }
        self.note_host_failsafe(s.failsafe);
        for ((t, th), l) in self.target.iter_mut().zip(&mut self.thrust).zip(&s.legs) {
            *t = LegJoints {
                hip_yaw_rad: l.hip_yaw_rad,
                nozzle_pitch_rad: l.nozzle_pitch_rad,
            };
            *th = l.thrust_n;
        }
        self.last_setpoints_at = Some(now);
        self.last_setpoint_seq = seq;
        if self.cfg.log_capacity > 0 {
            if self.log.len() == self.cfg.log_capacity {
                self.log.pop_front();
            }
            self.log.push_back(Logged {
                at: now,
                seq,
                setpoints: s,
            });
        }
    }

    fn note_host_failsafe(&mut self, on: bool) {
        if on != self.host_failsafe {
            self.host_failsafe = on;
            tracing::info!(failsafe = on, "fake legs: host fail-safe flag changed");
        }
    }

    /// Advances the controller to `now` and appends to `out` what it sends
    /// now. In order: the joints move toward their targets by the fraction
    /// 1 − exp(−Δt/τ) (Δt since the previous update; all the way when τ = 0);
    /// the fail-safe starts if the last valid setpoints are
    /// `failsafe_timeout_ms` old or there never were any (targets neutral,
    /// thrust 0, mode stop); then, unless silent, a status if
    /// `status_period_ms` has passed since the last one and a heartbeat if
    /// `heartbeat_ms` has; then every pending injection, silent or not.
    pub fn update(&mut self, now: Instant, out: &mut Vec<u8>) {
        let dt = now.saturating_duration_since(self.last_update).as_secs_f64();
        self.last_update = now;
        let alpha = if self.cfg.servo_tau_ms > 0.0 {
            (1.0 - (-dt * 1e3 / self.cfg.servo_tau_ms).exp()) as f32
        } else {
            1.0
        };
        for (j, t) in self.joints.iter_mut().zip(&self.target) {
            j.hip_yaw_rad += (t.hip_yaw_rad - j.hip_yaw_rad) * alpha;
            j.nozzle_pitch_rad += (t.nozzle_pitch_rad - j.nozzle_pitch_rad) * alpha;
        }
        let timeout = Duration::from_millis(self.cfg.failsafe_timeout_ms);
        let stale = self
            .last_setpoints_at
            .is_none_or(|t| now.saturating_duration_since(t) >= timeout);
        if stale && !self.failsafe {
            self.failsafe = true;
            self.counters.failsafe_entries += 1;
            tracing::info!(
                timeout_ms = self.cfg.failsafe_timeout_ms,
                "fake legs: no setpoints, fail-safe: jets off, legs neutral"
            );
        }
        if self.failsafe {
            self.target = neutral_joints(&self.cfg);
            self.thrust = [0.0; LEG_COUNT];
            self.mode = MotionMode::Stop;
        }
        if !self.silent {
            if now >= self.next_status {
                self.next_status = now + Duration::from_millis(self.cfg.status_period_ms);
                let st = Message::Status(self.status());
                self.emit(&st, out);
                self.counters.statuses_sent += 1;
            }
            if now >= self.next_heartbeat {
                self.next_heartbeat = now + Duration::from_millis(self.cfg.heartbeat_ms);
                let hb = Message::Heartbeat(Heartbeat {
                    uptime_ms: now.saturating_duration_since(self.started).as_millis() as u32,
                    failsafe: self.failsafe,
                });
                self.emit(&hb, out);
                self.counters.heartbeats_sent += 1;
            }
        }
        while let Some(inj) = self.pending.pop_front() {
            self.inject_now(&inj, out);
            self.counters.injections_sent += 1;
        }
    }

    /// The status it would send now.
    pub fn status(&self) -> Status {
        Status {
            joints: self.joints,
            battery_v: self.battery_v,
            leak: self.leak,
            failsafe: self.failsafe,
            faults: self.faults,
            last_setpoint_seq: self.last_setpoint_seq,
        }
    }

    fn emit(&mut self, msg: &Message, out: &mut Vec<u8>) {
        if std::mem::replace(&mut self.sync_pending, false) {
            out.push(0);
        }
        let mut buf = [0u8; MAX_FRAME_LEN];
        if let Ok(n) = encode(self.tx_seq, msg, &mut buf) {
            out.extend_from_slice(&buf[..n]);
        }
        self.tx_seq = self.tx_seq.wrapping_add(1);
    }

    fn inject_now(&mut self, inj: &Injection, out: &mut Vec<u8>) {
        let mut body = [0u8; MAX_BODY_LEN];
        let n = encode_body(self.tx_seq, &Message::Status(self.status()), &mut body);
        let mut frame = [0u8; MAX_FRAME_LEN];
        let reseal = |b: &mut [u8]| {
            let k = b.len() - CRC_LEN;
            let crc = crc16(&b[..k]);
            b[k..].copy_from_slice(&crc.to_le_bytes());
        };
        let framed = |b: &[u8], frame: &mut [u8; MAX_FRAME_LEN], out: &mut Vec<u8>| {
            if let Ok(m) = frame_body(b, frame) {
                out.extend_from_slice(&frame[..m]);
            }
        };
        tracing::info!(injection = ?inj, "fake legs: injecting");
        match inj {
            Injection::Garbage(bytes) => out.extend_from_slice(bytes),
            Injection::TruncatedFrame => {
                if let Ok(m) = frame_body(&body[..n], &mut frame) {
                    out.extend_from_slice(&frame[..m / 2]);
                    out.push(0);
                }
            }
            Injection::BadCrc => {
                body[n - 1] ^= 0xA5;
                framed(&body[..n], &mut frame, out);
            }
            Injection::WrongVersion => {
                body[0] = 2;
                reseal(&mut body[..n]);
                framed(&body[..n], &mut frame, out);
            }
            Injection::UnknownType => {
                body[1] = 0x7F;
                reseal(&mut body[..n]);
                framed(&body[..n], &mut frame, out);
            }
            Injection::ShortPayload => {
                // Drop the last payload byte, keep a valid CRC.
                reseal(&mut body[..n - 1]);
                framed(&body[..n - 1], &mut frame, out);
            }
            Injection::Overlong => {
                out.extend(std::iter::repeat_n(0x55u8, 2 * MAX_ENCODED_LEN));
                out.push(0);
            }
        }
    }

    /// Queues `inj` for the next [`FakeLegs::update`].
    pub fn inject(&mut self, inj: Injection) {
        self.pending.push_back(inj);
    }

    /// Sets the leak sensor bits reported from now on (0 = dry).
    pub fn set_leak(&mut self, bits: u8) {
        if bits != self.leak {
            tracing::info!(leak = bits, "fake legs: leak sensors set");
        }
        self.leak = bits;
    }

    /// Sets the fault flags reported from now on (0 = none).
    pub fn set_faults(&mut self, bits: u16) {
        if bits != self.faults {
            tracing::info!(faults = bits, "fake legs: fault flags set");
        }
        self.faults = bits;
    }

    /// Sets the battery voltage reported from now on, volts.
    pub fn set_battery_v(&mut self, v: f32) {
        self.battery_v = v;
    }

    /// Silent: no status and no heartbeat (a hung controller); it still
    /// receives, and sends injections.
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    /// Measured joint positions, in leg order.
    pub fn joints(&self) -> [LegJoints; LEG_COUNT] {
        self.joints
    }

    /// Thrust applied now, newtons, in leg order.
    pub fn thrust(&self) -> [f32; LEG_COUNT] {
        self.thrust
    }

    /// The mode of the last setpoints (stop in fail-safe).
    pub fn mode(&self) -> MotionMode {
        self.mode
    }

    /// Whether it is in its own fail-safe.
    pub fn failsafe(&self) -> bool {
        self.failsafe
    }

    /// Whether the host's last setpoints or heartbeat were flagged fail-safe.
    pub fn host_failsafe(&self) -> bool {
        self.host_failsafe
    }

    /// The last `log_capacity` setpoints frames, oldest first.
    pub fn log(&self) -> impl ExactSizeIterator<Item = &Logged> + DoubleEndedIterator {
        self.log.iter()
    }

    /// The counters, with the decoder's.
    pub fn counters(&self) -> FakeLegsCounters {
        FakeLegsCounters {
            decoder: *self.decoder.stats(),
            ..self.counters
        }
    }

    /// Forgets a partial frame and sends a 0x00 before the next frame (after
    /// the port was reopened).
    pub fn resync(&mut self) {
        self.decoder.reset();
        self.sync_pending = true;
    }
}

fn neutral_joints(cfg: &FakeLegsConfig) -> [LegJoints; LEG_COUNT] {
    [LegJoints {
        hip_yaw_rad: cfg.neutral_joints_rad[0],
        nozzle_pitch_rad: cfg.neutral_joints_rad[1],
    }; LEG_COUNT]
}

/// A [`FakeLegs`] running in its own thread on a port.
pub struct FakeLegsHandle {
    shared: Arc<Mutex<FakeLegs>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl FakeLegsHandle {
    /// Runs `f` on the controller (locked; the thread waits meanwhile) and
    /// returns its result: inspect it, inject, set a leak, …
    pub fn with<R>(&self, f: impl FnOnce(&mut FakeLegs) -> R) -> R {
        f(&mut lock(&self.shared))
    }

    /// A copy of the controller's current state.
    pub fn snapshot(&self) -> FakeLegs {
        lock(&self.shared).clone()
    }

    /// Whether the thread is still running.
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops the thread, closes the port and returns the final state.
    pub fn stop(mut self) -> FakeLegs {
        self.shutdown();
        lock(&self.shared).clone()
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for FakeLegsHandle {
    /// Stops the thread and closes the port.
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn lock(m: &Mutex<FakeLegs>) -> MutexGuard<'_, FakeLegs> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs a [`FakeLegs`] with settings `cfg` on `port` in a new thread until
/// the handle is stopped or dropped (which closes the port). The thread
/// reads whatever arrived (the port's read should return within a few
/// milliseconds: a read timeout, or non-blocking reads, which it follows
/// with a 1 ms sleep), then [`FakeLegs::update`]s and writes. A failing
/// read (no peer) or write is counted and retried after 5 ms.
///
/// Errors: an invalid `cfg`.
pub fn spawn<P: Read + Write + Send + 'static>(port: P, cfg: FakeLegsConfig) -> Result<FakeLegsHandle, InvalidConfig> {
    spawn_with(port, cfg, |_, _| {})
}

fn spawn_with<P, H>(mut port: P, cfg: FakeLegsConfig, mut hook: H) -> Result<FakeLegsHandle, InvalidConfig>
where
    P: Read + Write + Send + 'static,
    H: FnMut(&FakeLegs, Instant) + Send + 'static,
{
    let legs = FakeLegs::new(cfg, Instant::now())?;
    let shared = Arc::new(Mutex::new(legs));
    let stop = Arc::new(AtomicBool::new(false));
    let (s, st) = (shared.clone(), stop.clone());
    let thread = std::thread::Builder::new()
        .name("fake-legs".into())
        .spawn(move || {
            let mut rx = [0u8; 512];
            let mut out = Vec::with_capacity(4 * MAX_FRAME_LEN);
            while !st.load(Ordering::Relaxed) {
                let r = port.read(&mut rx);
                let now = Instant::now();
                match r {
                    Ok(0) => std::thread::sleep(Duration::from_millis(2)),
                    Ok(n) => lock(&s).receive(&rx[..n], now),
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(1)),
                    Err(e) if matches!(e.kind(), io::ErrorKind::TimedOut | io::ErrorKind::Interrupted) => {}
                    Err(_) => {
                        lock(&s).counters.read_errors += 1;
                        std::thread::sleep(Duration::from_millis(5));
                    }
                }
                out.clear();
                {
                    let mut legs = lock(&s);
                    legs.update(now, &mut out);
                    hook(&legs, now);
                }
                if !out.is_empty() && port.write_all(&out).is_err() {
                    lock(&s).counters.write_errors += 1;
                }
            }
        })
        .expect("cannot start the fake-legs thread");
    Ok(FakeLegsHandle {
        shared,
        stop,
        thread: Some(thread),
    })
}

/// Error from [`spawn_on_pty`] / [`run_on_pty`].
#[derive(Debug)]
pub enum PtyError {
    /// The settings are invalid.
    Config(InvalidConfig),
    /// The pseudo terminal could not be created or configured.
    Io(io::Error),
}

impl std::fmt::Display for PtyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PtyError::Config(e) => write!(f, "{e}"),
            PtyError::Io(e) => write!(f, "fake legs: cannot create a pseudo terminal: {e}"),
        }
    }
}

impl std::error::Error for PtyError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            PtyError::Config(e) => Some(e),
            PtyError::Io(e) => Some(e),
        }
    }
}

/// Creates a pseudo terminal pair and runs a [`FakeLegs`] with settings
/// `cfg` on its master side in a thread ([`spawn`]); returns the handle and
/// the slave's path (e.g. `/dev/pts/3`), which a client opens as its serial
/// port, at any baud rate.
///
/// The thread also holds the slave side open, so the pseudo terminal lives
/// while clients come and go. A client killed with SIGKILL cannot release
/// the exclusive mode (`TIOCEXCL`) serial ports are opened in, and the
/// kernel keeps it while the master is open, so no unprivileged client could
/// reopen the port; the thread therefore clears it (`TIOCNXCL`) whenever the
/// controller is in its fail-safe, at most every 200 ms.
///
/// Errors: [`PtyError::Config`] for invalid settings, [`PtyError::Io`] if
/// the pair cannot be created.
pub fn spawn_on_pty(cfg: FakeLegsConfig) -> Result<(FakeLegsHandle, String), PtyError> {
    use serialport::SerialPort;
    use std::os::fd::AsRawFd;

    cfg.validate().map_err(PtyError::Config)?;
    let (mut master, slave) = serialport::TTYPort::pair().map_err(|e| PtyError::Io(e.into()))?;
    master
        .set_timeout(Duration::from_millis(cfg.io_timeout_ms))
        .map_err(|e| PtyError::Io(e.into()))?;
    let path = slave
        .name()
        .ok_or_else(|| PtyError::Io(io::Error::other("the pseudo terminal has no slave path")))?;
    let mut next_unlock = Instant::now();
    let hook = move |legs: &FakeLegs, now: Instant| {
        if legs.failsafe() && now >= next_unlock {
            next_unlock = now + Duration::from_millis(200);
            // SAFETY: TIOCNXCL takes no argument and only clears a flag of
            // the terminal behind this open descriptor, which `slave` owns.
            unsafe {
                libc::ioctl(slave.as_raw_fd(), libc::TIOCNXCL);
            }
        }
    };
    let handle = spawn_with(master, cfg, hook).map_err(PtyError::Config)?;
    tracing::info!(path = %path, "fake legs listening on a pseudo terminal");
    Ok((handle, path))
}

/// Runs the fake leg controller on a new pseudo terminal until `stop` is
/// set (checked every 20 ms): calls `on_ready` with the slave path once the
/// controller runs (`pipetrack fake-legs` prints it), then waits. Returns
/// the final counters.
///
/// Errors: as [`spawn_on_pty`].
pub fn run_on_pty(
    cfg: FakeLegsConfig,
    on_ready: impl FnOnce(&str),
    stop: &AtomicBool,
) -> Result<FakeLegsCounters, PtyError> {
    let (handle, path) = spawn_on_pty(cfg)?;
    on_ready(&path);
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let legs = handle.stop();
    let c = legs.counters();
    tracing::info!(
        setpoints = c.setpoints_received,
        heartbeats = c.heartbeats_received,
        bad_frames = c.decoder.errors(),
        "fake legs stopped"
    );
    Ok(c)
}
