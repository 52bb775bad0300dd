//! Renders frames of a scenario and prints the render rate on one core.
//!
//! The robot is placed on the pipe (centred, heading along it, advancing
//! 3 mm per frame, i.e. 0.09 m/s at 30 fps), so every frame shows the pipe
//! and the tiles of the floor it passes. Timing covers `SimCamera::render`
//! only (floor, walls, pipe, water, sensor, sRGB, truth), after 5 warm-up
//! frames.
//!
//! `cargo run -p pipetrack-sim --release --example render_fps -- [SCENARIO.toml] [FRAMES] [--png FILE]`

use std::time::Instant;

use pipetrack_sim::{RobotState, Scenario, SimCamera, World};

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut path, mut frames, mut png) = (None, 300usize, None);
    while let Some(a) = args.next() {
        if a == "--png" {
            png = args.next();
        } else if let Ok(n) = a.parse() {
            frames = n;
        } else {
            path = Some(a);
        }
    }
    let sc = match &path {
        Some(p) => Scenario::load(std::path::Path::new(p)).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(2)
        }),
        None => Scenario::builtin_default(),
    };
    let world = World::from_scenario(&sc);
    let t0 = Instant::now();
    let mut cam = SimCamera::new(&world, sc.camera_model()).expect("camera");
    println!(
        "{}: texture bake + ray setup {:.0} ms",
        sc.name,
        t0.elapsed().as_secs_f64() * 1e3
    );
    let pose = |k: usize| {
        let (p, h) = world.pipe.at(0.003 * k as f64);
        RobotState {
            x: p[0],
            y: p[1],
            heading_rad: h,
            ..RobotState::default()
        }
    };
    for k in 0..5 {
        cam.render(&world, &pose(k), k as f64 / sc.fps, k as u64);
    }
    let t0 = Instant::now();
    let mut visible = 0;
    for k in 5..5 + frames {
        cam.render(&world, &pose(k), k as f64 / sc.fps, k as u64);
        visible += cam.truth().visible as usize;
    }
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{} frames {}x{}: {:.2} ms/frame, {:.1} fps (pipe visible on the middle row in {visible})",
        frames,
        sc.camera.width,
        sc.camera.height,
        dt * 1e3 / frames as f64,
        frames as f64 / dt
    );
    if let Some(out) = png {
        let f = cam.frame();
        image::save_buffer(
            &out,
            &f.data,
            f.meta.width,
            f.meta.height,
            image::ExtendedColorType::Rgb8,
        )
        .expect("write png");
        println!("last frame written to {out}; truth {:?}", cam.truth());
    }
}
