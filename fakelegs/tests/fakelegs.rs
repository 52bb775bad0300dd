//! The fake leg controller on a synthetic clock (timing, servo lag,
//! fail-safe, injections, garbage), and on a real pseudo terminal.

use std::time::{Duration, Instant};

use pipetrack_common::wire::{
    encode, DecodeError, Decoder, DecoderStats, Heartbeat, Message, Received, Setpoints, MAX_FRAME_LEN,
};
use pipetrack_common::{LegSetpoint, MotionMode, LEG_COUNT};
use pipetrack_fakelegs::{spawn_on_pty, FakeLegs, FakeLegsConfig, Injection};

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

fn frame(seq: u32, msg: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(seq, msg, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn setpoints(hip: f32, thrust: f32) -> Message {
    Message::Setpoints(Setpoints {
        mode: MotionMode::Follow,
        failsafe: false,
        legs: [LegSetpoint {
            hip_yaw_rad: hip,
            nozzle_pitch_rad: 0.5,
            thrust_n: thrust,
        }; LEG_COUNT],
    })
}

fn decode_all(dec: &mut Decoder, bytes: &[u8]) -> Vec<Result<Received, DecodeError>> {
    let mut out = Vec::new();
    dec.feed(bytes, |r| out.push(r));
    out
}

#[test]
fn sends_status_and_heartbeat_at_their_rates_from_power_up() {
    let t0 = Instant::now();
    let mut legs = FakeLegs::new(FakeLegsConfig::default(), t0).unwrap();
    assert!(legs.failsafe(), "no setpoints yet");
    let mut out = Vec::new();
    let mut dec = Decoder::new();
    let (mut statuses, mut heartbeats) = (Vec::new(), 0);
    for t in 0..1000u64 {
        out.clear();
        legs.update(t0 + ms(t), &mut out);
        if t == 0 {
            assert_eq!(out[0], 0, "a sync byte first");
        }
        for r in decode_all(&mut dec, &out) {
            match r.unwrap().message {
                Message::Status(s) => statuses.push((t, s)),
                Message::Heartbeat(h) => {
                    assert!(h.failsafe);
                    heartbeats += 1
                }
                m => panic!("unexpected {m:?}"),
            }
        }
    }
    let times: Vec<u64> = statuses.iter().map(|s| s.0).collect();
    assert_eq!(times, (0..1000).step_by(50).collect::<Vec<_>>());
    assert_eq!(heartbeats, 10);
    let (_, s) = statuses[3];
    assert!(s.failsafe);
    assert!((s.battery_v - 15.2).abs() < 1e-6);
    assert_eq!((s.leak, s.faults, s.last_setpoint_seq), (0, 0, 0));
}

#[test]
fn follows_setpoints_with_a_first_order_lag_and_fails_safe_after_250_ms() {
    let t0 = Instant::now();
    let cfg = FakeLegsConfig {
        servo_tau_ms: 100.0,
        ..FakeLegsConfig::default()
    };
    let mut legs = FakeLegs::new(cfg, t0).unwrap();
    let mut out = Vec::new();
    legs.update(t0, &mut out);
    legs.receive(&frame(41, &setpoints(1.0, 1.5)), t0);
    assert!(!legs.failsafe());
    assert_eq!(legs.thrust(), [1.5; LEG_COUNT], "thrust at once");
    assert_eq!(legs.mode(), MotionMode::Follow);
    // Ten 10 ms steps = one time constant: 1 − e⁻¹ of the step.
    for k in 1..=10 {
        legs.update(t0 + ms(10 * k), &mut out);
    }
    let j = legs.joints()[2];
    let expect = 1.0 - (-1.0f32).exp();
    assert!((j.hip_yaw_rad - expect).abs() < 1e-5, "{}", j.hip_yaw_rad);
    assert!((j.nozzle_pitch_rad - 0.5 * expect).abs() < 1e-5);
    assert_eq!(legs.status().last_setpoint_seq, 41);
    // Heartbeats do not keep it out of fail-safe.
    legs.receive(&frame(42, &Message::Heartbeat(Heartbeat::default())), t0 + ms(200));
    legs.update(t0 + ms(249), &mut out);
    assert!(!legs.failsafe());
    legs.update(t0 + ms(250), &mut out);
    assert!(legs.failsafe());
    assert_eq!(legs.thrust(), [0.0; LEG_COUNT]);
    assert_eq!(legs.mode(), MotionMode::Stop);
    assert_eq!(legs.counters().failsafe_entries, 1);
    // Back toward neutral.
    legs.update(t0 + ms(2000), &mut out);
    assert!(legs.joints()[0].hip_yaw_rad.abs() < 1e-6);
    // Setpoints again: out of fail-safe.
    legs.receive(&frame(43, &setpoints(-0.2, 0.3)), t0 + ms(2001));
    assert!(!legs.failsafe());
    let c = legs.counters();
    assert_eq!((c.setpoints_received, c.heartbeats_received), (2, 1));
    let log: Vec<u32> = legs.log().map(|l| l.seq).collect();
    assert_eq!(log, [41, 43]);
}

#[test]
fn each_injection_gives_the_documented_error_and_the_stream_recovers() {
    let t0 = Instant::now();
    let cfg = FakeLegsConfig {
        heartbeat_ms: 60_000, // only statuses after the first update
        ..FakeLegsConfig::default()
    };
    let mut legs = FakeLegs::new(cfg, t0).unwrap();
    let mut out = Vec::new();
    legs.update(t0, &mut out);
    let mut dec = Decoder::new();
    decode_all(&mut dec, &out);
    type Counter = fn(&DecoderStats) -> u64;
    let cases: [(Injection, Counter); 6] = [
        (Injection::BadCrc, |s| s.crc),
        (Injection::WrongVersion, |s| s.version),
        (Injection::UnknownType, |s| s.unknown_type),
        (Injection::ShortPayload, |s| s.truncated),
        (Injection::Overlong, |s| s.overlong),
        (Injection::Garbage(vec![0x11, 0x22, 0x00]), |s| s.cobs),
    ];
    let mut t = 0;
    for (inj, counter) in cases {
        let before = *dec.stats();
        legs.inject(inj.clone());
        t += 50;
        out.clear();
        legs.update(t0 + ms(t), &mut out); // a status, then the injection
        out.extend(frame(9, &Message::Heartbeat(Heartbeat::default())));
        let results = decode_all(&mut dec, &out);
        let after = *dec.stats();
        assert_eq!(counter(&after), counter(&before) + 1, "{inj:?}: {after:?}");
        assert_eq!(after.errors(), before.errors() + 1, "{inj:?}: exactly one bad frame");
        assert_eq!(
            results.iter().filter(|r| r.is_ok()).count(),
            2,
            "{inj:?}: status and the next frame"
        );
    }
    // A truncated frame is one error of some kind; garbage without a
    // delimiter takes the next frame with it.
    let before = *dec.stats();
    legs.inject(Injection::TruncatedFrame);
    legs.inject(Injection::Garbage(vec![0x42; 5]));
    out.clear();
    legs.update(t0 + ms(t + 1), &mut out);
    out.extend(frame(10, &Message::Heartbeat(Heartbeat::default())));
    out.extend(frame(11, &Message::Heartbeat(Heartbeat::default())));
    let ok: Vec<u32> = decode_all(&mut dec, &out)
        .into_iter()
        .flatten()
        .map(|r| r.seq)
        .collect();
    assert_eq!(ok, [11]);
    assert_eq!(dec.stats().errors(), before.errors() + 2);
    assert_eq!(legs.counters().injections_sent, 8);
}

#[test]
fn silent_leaky_faulty_and_garbage_proof() {
    let t0 = Instant::now();
    let mut legs = FakeLegs::new(FakeLegsConfig::default(), t0).unwrap();
    let mut out = Vec::new();
    legs.set_leak(0b101);
    legs.set_faults(0x0003);
    legs.set_battery_v(11.1);
    legs.update(t0, &mut out);
    let mut dec = Decoder::new();
    let st = decode_all(&mut dec, &out)
        .into_iter()
        .flatten()
        .find_map(|r| match r.message {
            Message::Status(s) => Some(s),
            _ => None,
        })
        .unwrap();
    assert_eq!((st.leak, st.faults), (0b101, 3));
    assert!((st.battery_v - 11.1).abs() < 1e-6);
    legs.set_silent(true);
    out.clear();
    legs.update(t0 + ms(500), &mut out);
    assert!(out.is_empty());
    legs.inject(Injection::BadCrc);
    legs.update(t0 + ms(501), &mut out);
    assert!(!out.is_empty(), "injections go out while silent");
    // Random bytes into the receiver: counted, never a crash, and the next
    // valid setpoints still work.
    let mut x = 0x1234_5678u32;
    let junk: Vec<u8> = (0..20_000)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x as u8
        })
        .collect();
    for chunk in junk.chunks(37) {
        legs.receive(chunk, t0 + ms(600));
    }
    let mut good = vec![0u8];
    good.extend(frame(5, &setpoints(0.1, 0.2)));
    legs.receive(&good, t0 + ms(601));
    assert!(!legs.failsafe());
    assert_eq!(legs.log().last().unwrap().seq, 5);
    let zeros = junk.iter().filter(|&&b| b == 0).count() as u64;
    let d = legs.counters().decoder;
    assert!(d.errors() > zeros / 2 && d.overlong > 0, "{zeros} delimiters: {d:?}");
    assert_eq!(d.frames, 1);
    assert!(FakeLegs::new(
        FakeLegsConfig {
            status_period_ms: 0,
            ..FakeLegsConfig::default()
        },
        t0
    )
    .is_err());
}

#[test]
fn runs_on_a_pseudo_terminal_and_clears_a_stale_exclusive_lock() {
    use std::io::{Read, Write};
    use std::os::fd::AsRawFd;

    let cfg = FakeLegsConfig {
        status_period_ms: 20,
        ..FakeLegsConfig::default()
    };
    let (legs, path) = spawn_on_pty(cfg).unwrap();
    assert!(path.starts_with("/dev/"), "{path}");
    let mut port = serialport::new(&path, 115_200)
        .timeout(ms(20))
        .open()
        .expect("the slave opens like a serial port");
    let start = Instant::now();
    let mut dec = Decoder::new();
    let mut statuses = 0;
    let mut seq = 0;
    let mut rx = [0u8; 256];
    while start.elapsed() < ms(400) {
        seq += 1;
        port.write_all(&frame(seq, &setpoints(0.4, 1.0))).unwrap();
        match port.read(&mut rx) {
            Ok(n) => {
                for r in decode_all(&mut dec, &rx[..n]) {
                    if let Ok(Received {
                        message: Message::Status(_),
                        ..
                    }) = r
                    {
                        statuses += 1;
                    }
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
            Err(e) => panic!("{e}"),
        }
        std::thread::sleep(ms(10));
    }
    assert!(statuses >= 10, "{statuses} statuses in 400 ms at 50 Hz");
    assert_eq!(dec.stats().errors(), 0);
    let snap = legs.snapshot();
    assert!(snap.counters().setpoints_received >= 20, "{:?}", snap.counters());
    assert!(!snap.failsafe());
    assert_eq!(snap.thrust(), [1.0; LEG_COUNT]);
    assert!(snap.joints()[1].hip_yaw_rad > 0.3, "the servo moved");

    // A client that dies without releasing exclusive mode: set TIOCEXCL on
    // a raw descriptor and close it without TIOCNXCL.
    drop(port);
    let raw = std::fs::OpenOptions::new().read(true).write(true).open(&path).unwrap();
    let excl = |fd: i32| {
        let mut v: libc::c_int = 0;
        // SAFETY: TIOCGEXCL writes one c_int through the pointer.
        assert_eq!(unsafe { libc::ioctl(fd, libc::TIOCGEXCL, &mut v) }, 0);
        v
    };
    // SAFETY: TIOCEXCL takes no argument.
    assert_eq!(unsafe { libc::ioctl(raw.as_raw_fd(), libc::TIOCEXCL) }, 0);
    assert_eq!(excl(raw.as_raw_fd()), 1);
    drop(raw);
    // No setpoints now: the fake enters fail-safe after 250 ms and clears
    // the flag (checked on a fresh descriptor; root may open it anyway).
    std::thread::sleep(ms(500));
    let probe = std::fs::OpenOptions::new().read(true).write(true).open(&path).unwrap();
    assert_eq!(excl(probe.as_raw_fd()), 0, "exclusive mode left behind");
    assert!(legs.snapshot().failsafe());
    let end = legs.stop();
    assert_eq!(end.counters().failsafe_entries, 1);
}
