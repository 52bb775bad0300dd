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
//! the fastest kept, to damp interference from other processes), and the
//! mean with the JPEG round trip switched off.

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
    println!("render time per 640x480 frame (release, 1 thread; each frame timed 3x, best kept):");
    for level in Difficulty::ALL {
        let specs: Vec<SceneSpec> = (0..timed).map(|i| SceneSpec::random(50_000 + i, level)).collect();
        render(&specs[0], &mut out); // warm-up
        let (mut total, mut worst, mut total_nojpeg, mut jpeg_frames) = (0.0f64, 0.0f64, 0.0f64, 0);
        for s in &specs {
            let ms = best_of_3(s, &mut out);
            total += ms;
            worst = worst.max(ms);
            let mut nj = s.clone();
            jpeg_frames += nj.sensor.jpeg_quality.take().is_some() as usize;
            total_nojpeg += best_of_3(&nj, &mut out);
        }
        let n = timed as f64;
        println!(
            "{:>8}: {:.2} ms mean, {:.2} ms worst over {} frames; {:.2} ms mean without the JPEG round trip \
             (JPEG on {} of them)",
            level.name(),
            total / n,
            worst,
            timed,
            total_nojpeg / n,
            jpeg_frames
        );
    }
}

fn best_of_3(spec: &SceneSpec, out: &mut SynthFrame) -> f64 {
    (0..3)
        .map(|_| {
            let t0 = Instant::now();
            render(spec, out);
            t0.elapsed().as_secs_f64() * 1e3
        })
        .fold(f64::INFINITY, f64::min)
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
