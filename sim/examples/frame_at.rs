//! Renders the frame the robot saw at time T of a run, from the run's trace
//! (`pipetrack sim --out DIR` writes `DIR/<name>-trace.jsonl`), to a PNG, for
//! looking at what the detector was given (`pipetrack detect --overlay`).
//!
//! `cargo run -p pipetrack-sim --release --example frame_at -- SCENARIO.toml TRACE.jsonl T OUT.png`

use pipetrack_sim::{RobotState, Scenario, SimCamera, World};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 4 {
        eprintln!("usage: frame_at SCENARIO.toml TRACE.jsonl T OUT.png");
        std::process::exit(2);
    }
    let sc = Scenario::load(std::path::Path::new(&args[0])).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    let t: f64 = args[2].parse().expect("T in seconds");
    let text = std::fs::read_to_string(&args[1]).expect("read the trace");
    let sample = text
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .min_by(|a, b| {
            let da = (a["t_s"].as_f64().unwrap_or(f64::MAX) - t).abs();
            let db = (b["t_s"].as_f64().unwrap_or(f64::MAX) - t).abs();
            da.total_cmp(&db)
        })
        .expect("the trace has samples");
    let pose = RobotState {
        x: sample["x_m"].as_f64().expect("x_m"),
        y: sample["y_m"].as_f64().expect("y_m"),
        heading_rad: sample["heading_deg"].as_f64().expect("heading_deg").to_radians(),
        ..RobotState::default()
    };
    let world = World::from_scenario(&sc);
    let mut cam = SimCamera::new(&world, sc.camera_model()).expect("camera");
    let ts = sample["t_s"].as_f64().unwrap_or(t);
    let frame = cam.render(&world, &pose, ts, (ts * sc.fps).round() as u64);
    let m = frame.meta;
    image::RgbImage::from_raw(m.width, m.height, frame.data.clone())
        .expect("rgb frame")
        .save(&args[3])
        .expect("write the PNG");
    let tr = cam.truth();
    println!(
        "t={ts:.2} s pose ({:.3}, {:.3}, {:.1}°): truth visible={} angle {:.1}° offset {:.1} px",
        pose.x,
        pose.y,
        pose.heading_rad.to_degrees(),
        tr.visible,
        tr.angle_deg,
        tr.offset_px
    );
}
