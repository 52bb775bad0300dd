//! The motion stage's leg link against the fake leg controller, over real
//! pseudo terminals opened like serial ports ([`open_serial`]), in real
//! time: setpoints arrive; garbage and malformed frames from the controller
//! are counted and never break the link; a leak or fault gives neutral
//! setpoints; stopped tracker states give neutral setpoints at the
//! timeout; a lost controller is reopened with backoff; a silent one
//! counts as lost. Each test runs well under 2 s.

use std::io;
use std::sync::{Arc, Mutex};
use std::thread::sleep;
use std::time::{Duration, Instant};

use pipetrack_common::wire::{fault, quantized, Message, Setpoints};
use pipetrack_common::{LegSetpoint, MotionCommand, MotionMode, LEG_COUNT};
use pipetrack_fakelegs::{spawn_on_pty, FakeLegsConfig, FakeLegsHandle, Injection, Logged};
use pipetrack_motion::link::{open_serial, Failsafe, LegLink, LinkConfig, Sent};
use serialport::SerialPort;

type Port = Box<dyn SerialPort>;

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

fn command(thrust: f32) -> MotionCommand {
    MotionCommand {
        mode: MotionMode::Follow,
        legs: [LegSetpoint {
            hip_yaw_rad: 0.3,
            nozzle_pitch_rad: 0.2,
            thrust_n: thrust,
        }; LEG_COUNT],
        ..MotionCommand::default()
    }
}

fn neutral() -> [LegSetpoint; LEG_COUNT] {
    [LegSetpoint::default(); LEG_COUNT]
}

fn link_config(path: &str) -> LinkConfig {
    LinkConfig {
        port: path.to_string(),
        ..LinkConfig::default()
    }
}

/// A fake controller on a new pseudo terminal, and a link that reopens it.
fn rig(cfg: LinkConfig) -> (FakeLegsHandle, LegLink<Port, impl FnMut() -> io::Result<Port>>) {
    let (legs, path) = spawn_on_pty(FakeLegsConfig::default()).unwrap();
    let cfg = LinkConfig { port: path, ..cfg };
    let open_cfg = cfg.clone();
    let link = LegLink::new(cfg, neutral(), move || open_serial(&open_cfg), Instant::now()).unwrap();
    (legs, link)
}

/// Runs the link for `dur` in real time: `poll` every 5 ms and, if `cmd`,
/// one command every 33 ms (30 fps). Returns what each command did.
fn run<P, F>(link: &mut LegLink<P, F>, dur: Duration, cmd: Option<&MotionCommand>) -> Vec<Sent>
where
    P: io::Read + io::Write,
    F: FnMut() -> io::Result<P>,
{
    let end = Instant::now() + dur;
    let mut next_cmd = Instant::now();
    let mut sent = Vec::new();
    while Instant::now() < end {
        if let Some(c) = cmd {
            let now = Instant::now();
            if now >= next_cmd {
                sent.push(link.send_command(c, now));
                next_cmd = now + ms(33);
            }
        }
        link.poll(Instant::now());
        sleep(ms(5));
    }
    sent
}

fn is_neutral(s: &Setpoints) -> bool {
    s.failsafe && s.mode == MotionMode::Stop && s.legs.iter().all(|l| l.thrust_n == 0.0)
}

fn log_since(legs: &FakeLegsHandle, t: Instant) -> Vec<Logged> {
    legs.with(|l| l.log().filter(|e| e.at >= t).copied().collect())
}

#[test]
fn setpoints_arrive_and_statuses_come_back() {
    let (legs, mut link) = rig(LinkConfig::default());
    let cmd = command(1.2);
    let sent = run(&mut link, ms(450), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    let commanded = sent.iter().filter(|&&s| s == Sent::Command).count();
    assert!(commanded >= 8, "{sent:?}");
    // At most the first one or two went out before the first status.
    assert!(sent.iter().skip(2).all(|&s| s == Sent::Command), "{sent:?}");

    let snap = legs.snapshot();
    let last = snap.log().last().unwrap();
    let want = quantized(&Message::Setpoints(Setpoints {
        mode: MotionMode::Follow,
        failsafe: false,
        legs: cmd.legs,
    }));
    assert_eq!(Message::Setpoints(last.setpoints), want);
    let c = snap.counters();
    assert!(c.setpoints_received as usize >= commanded, "{c:?}");
    assert!(c.heartbeats_received >= 3, "{c:?}");
    assert_eq!(c.decoder.errors(), 0);
    assert!(!snap.failsafe());
    assert_eq!(snap.thrust(), [1.2; LEG_COUNT]);

    let s = link.stats();
    assert!(s.statuses_received >= 6, "{s:?}");
    assert!(s.heartbeats_received >= 3, "{s:?}");
    assert_eq!((s.decoder.errors(), s.frames_missed, s.link_losses), (0, 0, 0), "{s:?}");
    // The status reports the joints moving to the setpoint (80 ms servo lag).
    let st = link.last_status().unwrap();
    assert!((st.joints[0].hip_yaw_rad - 0.3).abs() < 0.05, "{st:?}");
    assert!(st.last_setpoint_seq > 0);
    assert!(!st.failsafe);
}

#[test]
fn garbage_and_bad_frames_from_the_controller_are_counted_not_fatal() {
    let (legs, mut link) = rig(LinkConfig::default());
    let cmd = command(0.8);
    run(&mut link, ms(150), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    let kinds = [
        Injection::BadCrc,
        Injection::WrongVersion,
        Injection::UnknownType,
        Injection::ShortPayload,
        Injection::Overlong,
        Injection::Garbage(vec![0xFF, 0x13, 0x00, 0x07, 0x00]),
        // No delimiter: it swallows the next frame (a status, or the
        // truncated frame of the next round).
        Injection::Garbage(vec![0x5A; 17]),
        Injection::TruncatedFrame,
    ];
    let before = legs.snapshot().counters().setpoints_received;
    let mut rounds = 0;
    let end = Instant::now() + ms(800);
    let mut next_cmd = Instant::now();
    let mut sent = Vec::new();
    while Instant::now() < end {
        legs.with(|l| l.inject(kinds[rounds % kinds.len()].clone()));
        rounds += 1;
        for _ in 0..4 {
            let now = Instant::now();
            if now >= next_cmd {
                sent.push(link.send_command(&cmd, now));
                next_cmd = now + ms(33);
            }
            link.poll(Instant::now());
            sleep(ms(5));
        }
        assert!(link.is_connected(), "round {rounds}");
    }
    let s = link.stats();
    let d = s.decoder;
    let per_kind = (rounds / kinds.len()) as u64;
    assert!(per_kind >= 4, "{rounds} rounds");
    assert_eq!(s.link_losses, 0);
    assert!(d.crc >= per_kind, "{d:?}");
    assert!(d.version >= per_kind, "{d:?}");
    assert!(d.unknown_type >= per_kind, "{d:?}");
    assert!(d.truncated >= per_kind, "{d:?}");
    assert!(d.overlong >= per_kind, "{d:?}");
    assert!(d.cobs >= per_kind, "{d:?}");
    assert!(d.errors() >= rounds as u64, "{d:?}");
    // Never left commanding: the statuses that survive keep the link healthy.
    assert!(sent.iter().all(|&x| x == Sent::Command), "{sent:?}");
    assert_eq!(link.failsafe(), Failsafe::NONE);
    assert!(legs.snapshot().counters().setpoints_received - before >= sent.len() as u64);
}

#[test]
fn a_leak_gives_neutral_setpoints_and_stays_latched() {
    let (legs, mut link) = rig(LinkConfig::default());
    let cmd = command(1.5);
    run(&mut link, ms(200), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    let leak_at = Instant::now();
    legs.with(|l| l.set_leak(0b01));
    let sent = run(&mut link, ms(250), Some(&cmd));
    assert!(link.failsafe().contains(Failsafe::LEAK));
    let log = log_since(&legs, leak_at);
    let first = log
        .iter()
        .position(|e| is_neutral(&e.setpoints))
        .expect("neutral setpoints");
    let latency = log[first].at - leak_at;
    assert!(latency < ms(150), "{latency:?}");
    assert!(
        log[first..].iter().all(|e| is_neutral(&e.setpoints)),
        "nothing but neutral after"
    );
    assert!(sent.iter().filter(|&&s| s == Sent::Neutral).count() >= 4);
    assert_eq!(legs.snapshot().thrust(), [0.0; LEG_COUNT]);
    // The sensor dries: still neutral (latched) until cleared.
    legs.with(|l| l.set_leak(0));
    run(&mut link, ms(120), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::LEAK);
    assert!(link.clear_leak_latch());
    let sent = run(&mut link, ms(100), Some(&cmd));
    assert_eq!(sent.last(), Some(&Sent::Command));
    assert_eq!(legs.snapshot().thrust(), [1.5; LEG_COUNT]);
    eprintln!("leak → first neutral setpoints at the controller: {latency:?}");
}

#[test]
fn a_fault_gives_neutral_setpoints_until_it_clears() {
    let (legs, mut link) = rig(LinkConfig::default());
    let cmd = command(1.0);
    run(&mut link, ms(200), Some(&cmd));
    let t = Instant::now();
    legs.with(|l| l.set_faults(fault::OVERCURRENT | fault::OVERTEMP));
    run(&mut link, ms(200), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::FAULT);
    let log = log_since(&legs, t);
    assert!(log.iter().any(|e| is_neutral(&e.setpoints)));
    assert!(is_neutral(&log.last().unwrap().setpoints));
    legs.with(|l| l.set_faults(0));
    let sent = run(&mut link, ms(150), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    assert_eq!(sent.last(), Some(&Sent::Command));
    assert!(!is_neutral(&legs.snapshot().log().last().unwrap().setpoints));
}

#[test]
fn stopped_track_states_give_neutral_setpoints_at_the_timeout() {
    let (legs, mut link) = rig(LinkConfig::default());
    let cmd = command(1.0);
    run(&mut link, ms(250), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    // One last command, then only polling (the tracker died).
    let last = Instant::now();
    assert_eq!(link.send_command(&cmd, last), Sent::Command);
    run(&mut link, ms(500), None);
    assert_eq!(link.failsafe(), Failsafe::TRACK_STALE);
    let log = log_since(&legs, last);
    let first = log
        .iter()
        .position(|e| is_neutral(&e.setpoints))
        .expect("neutral setpoints");
    let after = log[first].at - last;
    assert!(after >= ms(250), "neutral too early: {after:?}");
    assert!(after <= ms(250 + 50), "neutral too late: {after:?}");
    assert!(log[..first].iter().all(|e| !is_neutral(&e.setpoints)));
    // Repeated every 50 ms while stale: about five in the 250 ms after.
    let neutral = log[first..].iter().filter(|e| is_neutral(&e.setpoints)).count();
    assert!((3..=7).contains(&neutral), "{neutral}");
    // The controller follows them, so it never needs its own fail-safe.
    let snap = legs.snapshot();
    assert!(!snap.failsafe());
    assert!(snap.host_failsafe());
    assert_eq!(snap.thrust(), [0.0; LEG_COUNT]);
    eprintln!("last tracker state → first neutral setpoints at the controller: {after:?}");
}

#[test]
fn a_lost_controller_is_reopened_with_backoff() {
    // The first connection goes to controller A; A then dies; the next two
    // attempts fail (no device); the third finds a new controller B.
    let (legs_a, path_a) = spawn_on_pty(FakeLegsConfig::default()).unwrap();
    let legs_b: Arc<Mutex<Option<FakeLegsHandle>>> = Arc::default();
    let attempts: Arc<Mutex<Vec<Instant>>> = Arc::default();
    let (b, a) = (legs_b.clone(), attempts.clone());
    let mut n = 0;
    let cfg = LinkConfig {
        backoff_initial_ms: 40,
        backoff_max_ms: 400,
        ..link_config(&path_a)
    };
    let connect = move || -> io::Result<Port> {
        a.lock().unwrap().push(Instant::now());
        n += 1;
        match n {
            1 => open_serial(&link_config(&path_a)),
            2 | 3 => Err(io::Error::new(io::ErrorKind::NotFound, "no controller")),
            _ => {
                let (legs, path) = spawn_on_pty(FakeLegsConfig::default()).unwrap();
                *b.lock().unwrap() = Some(legs);
                open_serial(&link_config(&path))
            }
        }
    };
    let mut link = LegLink::new(cfg, neutral(), connect, Instant::now()).unwrap();
    let cmd = command(0.9);
    run(&mut link, ms(200), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    let lost_at = Instant::now();
    let a_final = legs_a.stop();
    assert!(a_final.counters().setpoints_received >= 4);
    let sent = run(&mut link, ms(600), Some(&cmd));
    let s = link.stats();
    assert_eq!((s.connect_attempts, s.connects, s.link_losses), (4, 2, 1), "{s:?}");
    assert!(s.read_errors + s.write_errors >= 1, "{s:?}");
    assert!(sent.contains(&Sent::NotSent));
    assert_eq!(sent.last(), Some(&Sent::Command));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    assert_eq!(link.backoff(), ms(40), "reset by the first status");
    // Waits of 40, 80 and 160 ms between the loss and the attempts.
    let times = attempts.lock().unwrap().clone();
    let gaps: Vec<Duration> = times.windows(2).skip(1).map(|w| w[1] - w[0]).collect();
    let first_wait = times[1] - lost_at;
    assert!(first_wait >= ms(40) && first_wait < ms(40 + 30), "{first_wait:?}");
    for (gap, want) in gaps.iter().zip([80u64, 160]) {
        assert!(*gap >= ms(want) && *gap < ms(want + 25), "{gaps:?}");
    }
    let b = legs_b.lock().unwrap().take().expect("controller B");
    let snap = b.snapshot();
    assert!(snap.counters().setpoints_received >= 3);
    assert_eq!(snap.thrust(), [0.9; LEG_COUNT]);
    eprintln!("lost at 0, attempts after {first_wait:?} then {gaps:?}");
}

#[test]
fn a_silent_controller_counts_as_a_lost_link() {
    let (legs, mut link) = rig(LinkConfig::default());
    let cmd = command(1.0);
    run(&mut link, ms(150), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    let t = Instant::now();
    legs.with(|l| l.set_silent(true));
    run(&mut link, ms(420), Some(&cmd));
    let s = link.stats();
    assert!(s.link_losses >= 1, "{s:?}");
    assert!(s.connects >= 2, "reopened: {s:?}");
    assert!(link.failsafe().is_active());
    // Neutral went out before the port was closed (status timeout 300 ms).
    let log = log_since(&legs, t);
    let first = log.iter().position(|e| is_neutral(&e.setpoints)).expect("neutral");
    let after = log[first].at - t;
    assert!(after >= ms(240) && after <= ms(400), "{after:?}");
    legs.with(|l| l.set_silent(false));
    run(&mut link, ms(200), Some(&cmd));
    assert_eq!(link.failsafe(), Failsafe::NONE);
    assert!(!is_neutral(&legs.snapshot().log().last().unwrap().setpoints));
}
