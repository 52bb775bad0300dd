//! Criterion bench of the leg protocol ([`pipetrack_common::wire`]) as the
//! motion stage uses it: encoding one setpoints frame, and the stream
//! decoder's throughput on clean traffic (a mix of status, heartbeat and
//! setpoints frames, fed in 64-byte chunks like serial reads) and on random
//! garbage (uniform bytes: mostly overlong frames).
//!
//! `cargo bench -p pipetrack-motion --bench leg_wire -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use pipetrack_common::wire::{encode, Decoder, Heartbeat, LegJoints, Message, Setpoints, Status, MAX_FRAME_LEN};
use pipetrack_common::{LegSetpoint, MotionMode, LEG_COUNT};

fn messages() -> [Message; 3] {
    let mut status = Status {
        battery_v: 14.9,
        last_setpoint_seq: 1234,
        ..Status::default()
    };
    for (i, j) in status.joints.iter_mut().enumerate() {
        *j = LegJoints {
            hip_yaw_rad: 0.1 * i as f32,
            nozzle_pitch_rad: 1.0 + 0.3 * i as f32,
        };
    }
    [
        Message::Status(status),
        Message::Heartbeat(Heartbeat {
            uptime_ms: 98_765,
            failsafe: false,
        }),
        Message::Setpoints(Setpoints {
            mode: MotionMode::Follow,
            failsafe: false,
            legs: [LegSetpoint {
                hip_yaw_rad: 0.4,
                nozzle_pitch_rad: 3.0,
                thrust_n: 1.3,
            }; LEG_COUNT],
        }),
    ]
}

fn bench(c: &mut Criterion) {
    let msgs = messages();
    let mut buf = [0u8; MAX_FRAME_LEN];
    c.bench_function("encode_setpoints", |b| {
        b.iter(|| encode(black_box(7), black_box(&msgs[2]), &mut buf).unwrap())
    });

    let mut clean = Vec::new();
    for i in 0..3000u32 {
        let n = encode(i, &msgs[i as usize % 3], &mut buf).unwrap();
        clean.extend_from_slice(&buf[..n]);
    }
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let garbage: Vec<u8> = (0..clean.len())
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 24) as u8
        })
        .collect();

    let mut g = c.benchmark_group("decode");
    for (name, data) in [("clean_frames", &clean), ("random_bytes", &garbage)] {
        g.throughput(Throughput::Bytes(data.len() as u64));
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut dec = Decoder::new();
                let mut ok = 0u32;
                for chunk in data.chunks(64) {
                    dec.feed(black_box(chunk), |r| ok += u32::from(r.is_ok()));
                }
                ok
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
