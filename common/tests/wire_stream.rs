//! Property tests of the leg-protocol stream decoder
//! (`pipetrack_common::wire::Decoder`), over a seeded PRNG:
//!
//! - random byte sequences, fed in random chunks, never panic, give the same
//!   results however they are chunked, and every delimited frame is
//!   accounted for in exactly one counter;
//! - streams of valid frames with random corruption (bit flips, truncations,
//!   insertions, deletions, garbage runs, whole frames replaced) give back
//!   every intact frame that follows a delimiter, in order and exact; the
//!   corrupted frames the CRC lets through are counted and must stay at the
//!   rate a 16-bit CRC allows.

use pipetrack_common::wire::{
    encode, quantized, DecodeError, Decoder, Heartbeat, LegJoints, Message, Received, Setpoints, Status,
    MAX_ENCODED_LEN, MAX_FRAME_LEN,
};
use pipetrack_common::{LegSetpoint, MotionMode, LEG_COUNT};

/// SplitMix64: small, seeded, good enough to drive the cases.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in 0..n (n > 0).
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn byte(&mut self) -> u8 {
        self.next() as u8
    }
    fn chance(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    fn f32_in(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * ((self.next() >> 40) as f32 / (1u64 << 24) as f32)
    }
}

fn random_message(rng: &mut Rng) -> Message {
    match rng.below(3) {
        0 => {
            let mut legs = [LegSetpoint::default(); LEG_COUNT];
            for l in &mut legs {
                *l = LegSetpoint {
                    hip_yaw_rad: rng.f32_in(-1.6, 1.6),
                    nozzle_pitch_rad: rng.f32_in(0.0, 3.2),
                    thrust_n: if rng.chance(0.3) { 0.0 } else { rng.f32_in(0.0, 2.0) },
                };
            }
            Message::Setpoints(Setpoints {
                mode: [
                    MotionMode::Stop,
                    MotionMode::Follow,
                    MotionMode::Hold,
                    MotionMode::Search,
                ][rng.below(4)],
                failsafe: rng.chance(0.2),
                legs,
            })
        }
        1 => Message::Heartbeat(Heartbeat {
            uptime_ms: rng.next() as u32,
            failsafe: rng.chance(0.5),
        }),
        _ => {
            let mut joints = [LegJoints::default(); LEG_COUNT];
            for j in &mut joints {
                *j = LegJoints {
                    hip_yaw_rad: rng.f32_in(-1.6, 1.6),
                    nozzle_pitch_rad: rng.f32_in(0.0, 3.2),
                };
            }
            Message::Status(Status {
                joints,
                battery_v: rng.f32_in(10.0, 17.0),
                leak: if rng.chance(0.8) { 0 } else { rng.byte() },
                failsafe: rng.chance(0.3),
                faults: if rng.chance(0.8) { 0 } else { rng.next() as u16 },
                last_setpoint_seq: rng.next() as u32,
            })
        }
    }
}

/// Feeds `stream` in random chunks of 1..=max_chunk bytes; returns every result.
fn decode_chunked(
    dec: &mut Decoder,
    stream: &[u8],
    rng: &mut Rng,
    max_chunk: usize,
) -> Vec<Result<Received, DecodeError>> {
    let mut out = Vec::new();
    let mut rest = stream;
    while !rest.is_empty() {
        let n = (1 + rng.below(max_chunk)).min(rest.len());
        let (chunk, tail) = rest.split_at(n);
        dec.feed(chunk, |r| out.push(r));
        rest = tail;
    }
    out
}

#[test]
fn random_bytes_never_panic_and_every_frame_is_accounted_for() {
    let mut rng = Rng(0x5EED_0001);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut stream = Vec::new();
    let mut frames_seen = 0u64;
    for case in 0..100_000 {
        stream.clear();
        let len = rng.below(if case % 100 == 0 { 2000 } else { 160 });
        // Four byte distributions: uniform, zero-heavy, never zero, and
        // pieces of valid frames mixed with noise.
        match case % 4 {
            0 => stream.extend((0..len).map(|_| rng.byte())),
            1 => stream.extend((0..len).map(|_| if rng.chance(0.2) { 0 } else { rng.byte() })),
            2 => stream.extend((0..len).map(|_| rng.byte() | 1)),
            _ => {
                while stream.len() < len {
                    if rng.chance(0.5) {
                        // A whole frame, or a random piece of one.
                        let n = encode(rng.next() as u32, &random_message(&mut rng), &mut buf).unwrap();
                        let (a, b) = if rng.chance(0.4) {
                            (0, n)
                        } else {
                            let a = rng.below(n);
                            (a, a + rng.below(n - a) + 1)
                        };
                        stream.extend_from_slice(&buf[a..b]);
                    } else {
                        for _ in 0..rng.below(8) {
                            stream.push(rng.byte());
                        }
                    }
                }
            }
        }

        let mut one_shot = Decoder::new();
        let mut whole = Vec::new();
        one_shot.feed(&stream, |r| whole.push(r));
        let mut chunked = Decoder::new();
        let parts = decode_chunked(&mut chunked, &stream, &mut rng, 40);
        assert_eq!(whole, parts, "case {case}: results depend on chunking");
        assert_eq!(one_shot.stats(), chunked.stats(), "case {case}");

        // Independent accounting: split on 0x00.
        let mut segments = stream.split(|&b| b == 0);
        let tail = segments.next_back().unwrap_or(&[]);
        let (mut delimited, mut empty) = (0u64, 0u64);
        for s in segments {
            if s.is_empty() {
                empty += 1;
            } else {
                delimited += 1;
            }
        }
        let s = chunked.stats();
        let tail_overlong = u64::from(tail.len() > MAX_ENCODED_LEN);
        assert_eq!(s.bytes, stream.len() as u64, "case {case}");
        assert_eq!(s.empty, empty, "case {case}");
        assert_eq!(s.frames + s.errors(), delimited + tail_overlong, "case {case}: {s:?}");
        assert_eq!(parts.len() as u64, delimited, "case {case}");
        assert_eq!(
            parts.iter().filter(|r| r.is_ok()).count() as u64,
            s.frames,
            "case {case}"
        );
        assert_eq!(
            chunked.pending(),
            if tail.len() > MAX_ENCODED_LEN { 0 } else { tail.len() },
            "case {case}"
        );
        frames_seen += s.frames;
    }
    // Case kind 3 holds whole frames often enough that some decode.
    assert!(frames_seen > 10_000, "{frames_seen}");
}

/// How one item of a corrupted stream was damaged.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Damage {
    None,
    BitFlips,
    Truncate,
    Insert,
    Delete,
    Replace,
}

#[test]
fn intact_frames_after_garbage_are_recovered() {
    let mut rng = Rng(0x5EED_0002);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut stream = Vec::new();
    let mut expected: Vec<(u32, Message)> = Vec::new();
    let mut sent: Vec<(u32, Vec<u8>)> = Vec::new();
    let (mut recovered_total, mut damaged_total, mut false_accepts, mut reassembled) = (0u64, 0u64, 0u64, 0u64);
    let mut counters = [0u64; 6];
    for case in 0..40_000 {
        stream.clear();
        expected.clear();
        sent.clear();
        let items = 1 + rng.below(24);
        for k in 0..items {
            let seq = (case as u32) << 8 | k as u32;
            let msg = random_message(&mut rng);
            let n = encode(seq, &msg, &mut buf).unwrap();
            let frame = &buf[..n];
            sent.push((seq, frame.to_vec()));
            let damage = match rng.below(10) {
                0 => Damage::BitFlips,
                1 => Damage::Truncate,
                2 => Damage::Insert,
                3 => Damage::Delete,
                4 => Damage::Replace,
                _ => Damage::None,
            };
            // Sometimes garbage (no delimiter at its end) right before the frame.
            let garbage_before = rng.chance(0.1);
            if garbage_before {
                for _ in 0..1 + rng.below(50) {
                    stream.push(rng.byte());
                }
                // Half the time a lone delimiter after the garbage resyncs.
                if rng.chance(0.5) {
                    stream.push(0);
                }
            }
            let follows_delimiter = stream.last().is_none_or(|&b| b == 0);
            let start = stream.len();
            match damage {
                Damage::None => stream.extend_from_slice(frame),
                Damage::BitFlips => {
                    stream.extend_from_slice(frame);
                    for _ in 0..1 + rng.below(4) {
                        let i = start + rng.below(n);
                        stream[i] ^= 1 << rng.below(8);
                    }
                }
                Damage::Truncate => stream.extend_from_slice(&frame[..rng.below(n)]),
                Damage::Insert => {
                    let at = rng.below(n);
                    stream.extend_from_slice(&frame[..at]);
                    for _ in 0..1 + rng.below(5) {
                        stream.push(rng.byte());
                    }
                    stream.extend_from_slice(&frame[at..]);
                }
                Damage::Delete => {
                    let at = rng.below(n);
                    let len = 1 + rng.below(n - at);
                    stream.extend_from_slice(&frame[..at]);
                    stream.extend_from_slice(&frame[at + len..]);
                }
                Damage::Replace => {
                    for _ in 0..rng.below(2 * n) {
                        stream.push(rng.byte());
                    }
                }
            }
            counters[damage as usize] += 1;
            // Damage after the frame's own delimiter (an insertion right
            // before it that starts with 0x00, say) leaves the frame intact.
            let intact = stream[start..].starts_with(frame);
            if intact && follows_delimiter {
                expected.push((seq, quantized(&msg)));
            } else if !intact {
                damaged_total += 1;
            }
        }

        let mut dec = Decoder::new();
        let results = decode_chunked(&mut dec, &stream, &mut rng, 64);
        // The expected frames appear, in order, exactly; anything else that
        // decoded is a corrupted frame the CRC let through.
        let mut want = expected.iter().peekable();
        for r in results.iter().flatten() {
            match want.peek() {
                Some(&&(seq, msg)) if r.seq == seq => {
                    assert_eq!(r.message, msg, "case {case}: frame {seq:#x} altered");
                    want.next();
                    recovered_total += 1;
                }
                _ => {
                    // Never a frame still expected later (that would be
                    // reordering).
                    assert!(
                        !expected.iter().any(|&(s, m)| s == r.seq && m == r.message),
                        "case {case}: frame {:#x} out of order",
                        r.seq
                    );
                    // Damage can rebuild a frame byte for byte (a frame cut
                    // to "06 01" followed by one that lost its "06 01", or
                    // garbage ending in 0x00 inserted before a frame): that
                    // is a correct decode. Anything else is a corrupted
                    // frame the CRC let through.
                    let rebuilt = sent.iter().any(|(s, bytes)| {
                        *s == r.seq
                            && (0..=stream.len().saturating_sub(bytes.len()))
                                .any(|p| (p == 0 || stream[p - 1] == 0) && stream[p..].starts_with(bytes))
                    });
                    if rebuilt {
                        reassembled += 1;
                    } else {
                        false_accepts += 1;
                    }
                }
            }
        }
        assert!(want.next().is_none(), "case {case}: an intact frame was lost");
        assert_eq!(results.iter().filter(|r| r.is_ok()).count() as u64, dec.stats().frames);
    }
    assert!(counters.iter().all(|&c| c > 20_000), "{counters:?}");
    assert!(recovered_total > 150_000, "{recovered_total}");
    // A 16-bit CRC passes about 1 in 65536 random error patterns; allow 4x
    // that (single-bit flips are always caught).
    assert!(
        false_accepts * 65_536 <= 4 * damaged_total.max(1),
        "{false_accepts} corrupted frames accepted out of {damaged_total}"
    );
    eprintln!(
        "recovered {recovered_total} intact frames and {reassembled} rebuilt ones; \
         {damaged_total} damaged, {false_accepts} of them accepted"
    );
}

#[test]
fn overlong_garbage_is_bounded_and_the_next_frame_decodes() {
    let mut rng = Rng(0x5EED_0003);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut dec = Decoder::new();
    for round in 0..200u32 {
        // A long run with no delimiter, fed in pieces.
        let run: Vec<u8> = (0..MAX_ENCODED_LEN + 1 + rng.below(5000))
            .map(|_| rng.byte() | 0x80)
            .collect();
        let before = dec.stats().overlong;
        let mut out = decode_chunked(&mut dec, &run, &mut rng, 300);
        assert!(out.is_empty());
        assert_eq!(dec.stats().overlong, before + 1, "counted once, at the overflow");
        assert_eq!(dec.pending(), 0);
        let n = encode(round, &Message::Heartbeat(Heartbeat::default()), &mut buf).unwrap();
        let mut tail = vec![0u8];
        tail.extend_from_slice(&buf[..n]);
        out = decode_chunked(&mut dec, &tail, &mut rng, 8);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0], Err(DecodeError::Overlong));
        assert_eq!(out[1].unwrap().seq, round);
    }
    assert_eq!(dec.stats().frames, 200);
    assert_eq!(dec.stats().overlong, 200);
}
