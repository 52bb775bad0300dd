//! `pipetrack-supervisor up|status [--config FILE]`: the supervisor on its
//! own, the same code as `pipetrack up` and `pipetrack status` (the
//! integration tests and the systemd-less deployments run this one).

use std::path::PathBuf;
use std::process::ExitCode;

fn usage() -> ExitCode {
    eprintln!("usage: pipetrack-supervisor up|status [--config FILE]");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    pipetrack_common::stage::init_tracing();
    let mut args = std::env::args().skip(1);
    let Some(cmd) = args.next() else {
        return usage();
    };
    let mut config: Option<PathBuf> = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--config" => match args.next() {
                Some(p) => config = Some(PathBuf::from(p)),
                None => return usage(),
            },
            _ => return usage(),
        }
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
