//! Renders a gallery of synthetic frames and measures the render time.
//!
//! `cargo run -p pipetrack-capture --release --example synth_gallery -- OUT_DIR [PER_LEVEL] [TIMED]`
//!
//! Writes, for each difficulty level and i in 0..PER_LEVEL (default 6),
//! `OUT_DIR/<level>_<i>.png` (the degraded frame) and
//! `OUT_DIR/<level>_<i>_truth.png` (the clean frame with the mask tinted red
//! and the true edge lines drawn in yellow), then renders TIMED (default 60)
//! more frames per level and prints the mean and worst milliseconds per
//! frame of `render` alone (one thread; each frame rendered three times and
//! the fastest kept, to damp interference from other processes) as
//! wall-clock time and, on Linux, as the thread's CPU time (which excludes
//! time the thread spent descheduled on a busy machine), and the same with
//! the JPEG round trip switched off.

use std::path::PathBuf;
use std::time::Instant;

use pipetrack_capture::synth::{render, Difficulty, SceneSpec, SynthFrame};

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(dir) = args.next().map(PathBuf::from) else {
        eprintln!("usage: synth_gallery OUT_DIR [PER_LEVEL] [TIMED]");
        std::process::exit(2);
    };
    let per_level: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(6);
    let timed: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(60);
    std::fs::create_dir_all(&dir).expect("create output directory");
    let mut out = SynthFrame::new(640, 480);
    for level in Difficulty::ALL {
        for i in 0..per_level {
            let spec = SceneSpec::random(1000 + i, level);
            render(&spec, &mut out);
            let (w, h) = (spec.width, spec.height);
            let name = format!("{}_{i}", level.name());
            image::save_buffer(
                dir.join(format!("{name}.png")),
                &out.frame.data,
                w,
                h,
                image::ExtendedColorType::Rgb8,
            )
            .expect("write png");
            let mut over = out.clean.data.clone();
            for (px, &m) in over.chunks_exact_mut(3).zip(&out.mask) {
                if m != 0 {
                    px[0] = px[0].saturating_add(60);
                }
            }
            if let Some(edges) = out.truth.edges {
                for e in edges {
                    draw_line(&mut over, w as usize, h as usize, e);
                }
            }
            image::save_buffer(
                dir.join(format!("{name}_truth.png")),
                &over,
                w,
                h,
                image::ExtendedColorType::Rgb8,
            )
            .expect("write png");
            let t = &out.truth;
            println!(
                "{name}: floor={} pipe={} angle={:.1} offset={:.1} width={:.1} visible={:.2} distractors={} jpeg={:?}",
                spec.floor.kind().name(),
                t.pipe_present,
                t.angle_deg,
                t.offset_px,
                t.width_px,
                t.visible_fraction,
                spec.distractors.len(),
                spec.sensor.jpeg_quality
            );
        }
    }
    println!(
        "render time per 640x480 frame (release, 1 thread; each frame rendered 3x, fastest kept; \
         wall-clock, and thread CPU time where /proc/thread-self/schedstat exists):"
    );
    for level in Difficulty::ALL {
        let specs: Vec<SceneSpec> = (0..timed).map(|i| SceneSpec::random(50_000 + i, level)).collect();
        render(&specs[0], &mut out); // warm-up
        let mut sum = [0.0f64; 4]; // wall, cpu, wall without JPEG, cpu without JPEG
        let (mut worst, mut jpeg_frames) = (0.0f64, 0);
        for s in &specs {
            let (wall, cpu) = best_of_3(s, &mut out);
            worst = worst.max(wall);
            let mut nj = s.clone();
            jpeg_frames += nj.sensor.jpeg_quality.take().is_some() as usize;
            let (wall_nj, cpu_nj) = best_of_3(&nj, &mut out);
            for (acc, v) in sum.iter_mut().zip([wall, cpu, wall_nj, cpu_nj]) {
                *acc += v;
            }
        }
        let n = timed as f64;
        println!(
            "{:>8}: wall {:.2} ms mean ({:.2} worst), CPU {:.2} ms; without the JPEG round trip \
             (JPEG on {} of {}): wall {:.2}, CPU {:.2} ms",
            level.name(),
            sum[0] / n,
            worst,
            sum[1] / n,
            jpeg_frames,
            timed,
            sum[2] / n,
            sum[3] / n
        );
    }
}

/// CPU time of the calling thread in ns (Linux), if available.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// The fastest of three renders: (wall ms, CPU ms — wall when CPU time is
/// unavailable).
fn best_of_3(spec: &SceneSpec, out: &mut SynthFrame) -> (f64, f64) {
    let (mut wall, mut cpu) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..3 {
        let c0 = thread_cpu_ns();
        let t0 = Instant::now();
        render(spec, out);
        let w = t0.elapsed().as_secs_f64() * 1e3;
        let c = match (c0, thread_cpu_ns()) {
            (Some(a), Some(b)) => (b - a) as f64 * 1e-6,
            _ => w,
        };
        wall = wall.min(w);
        cpu = cpu.min(c);
    }
    (wall, cpu)
}

/// Draws segment [x1, y1, x2, y2] in yellow (1 px, clipped).
fn draw_line(img: &mut [u8], w: usize, h: usize, e: [f64; 4]) {
    let n = ((e[2] - e[0]).abs().max((e[3] - e[1]).abs()).ceil() as usize).max(1);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        let x = (e[0] + (e[2] - e[0]) * t).round();
        let y = (e[1] + (e[3] - e[1]) * t).round();
        if x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h {
            let k = (y as usize * w + x as usize) * 3;
            img[k..k + 3].copy_from_slice(&[255, 255, 0]);
        }
    }
}
