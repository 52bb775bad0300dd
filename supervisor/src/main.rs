//! `pipetrack-supervisor up|status [--config FILE]`: the supervisor on its
//! own, the same code as `pipetrack up` and `pipetrack status` (the
//! integration tests and the systemd-less deployments run this one).
//!
//! `pipetrack-supervisor bench-e2e [--config FILE] [--duration S] [--json]
//! [--no-hop]`: the end-to-end benchmark ([`pipetrack_supervisor::bench`]).

use std::path::PathBuf;
use std::process::ExitCode;

fn usage() -> ExitCode {
    eprintln!("usage: pipetrack-supervisor up|status [--config FILE]");
    eprintln!("       pipetrack-supervisor bench-e2e [--config FILE] [--duration S] [--json] [--no-hop]");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    pipetrack_common::stage::init_tracing();
    let mut args = std::env::args().skip(1);
    let Some(cmd) = args.next() else {
        return usage();
    };
    let mut config: Option<PathBuf> = None;
    let (mut duration, mut json, mut hop) = (60.0f64, false, true);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--config" => match args.next() {
                Some(p) => config = Some(PathBuf::from(p)),
                None => return usage(),
            },
            "--duration" if cmd == "bench-e2e" => match args.next().and_then(|d| d.parse().ok()) {
                Some(d) if d > 0.0 => duration = d,
                _ => return usage(),
            },
            "--json" if cmd == "bench-e2e" => json = true,
            "--no-hop" if cmd == "bench-e2e" => hop = false,
            _ => return usage(),
        }
    }
    if cmd == "bench-e2e" {
        let opts = pipetrack_supervisor::bench::E2eOptions {
            config,
            duration: std::time::Duration::from_secs_f64(duration),
            frame_hop: hop,
            recorder: false,
        };
        return match pipetrack_supervisor::bench::bench_e2e(&opts) {
            Ok(r) if json => {
                println!("{}", pipetrack_supervisor::bench::to_json(&r));
                ExitCode::SUCCESS
            }
            Ok(r) => {
                println!("{r:#?}");
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("pipetrack: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let mut out = std::io::stdout();
    let result = match cmd.as_str() {
        "up" => pipetrack_supervisor::up(&pipetrack_supervisor::UpOptions { config }, &mut out).map(|()| true),
        "status" => pipetrack_supervisor::status(config.as_deref(), &mut out),
        _ => return usage(),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("pipetrack: {e}");
            ExitCode::FAILURE
        }
    }
}
