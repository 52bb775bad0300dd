//! `pipetrack fake-legs`: the fake leg controller (`pipetrack-fakelegs`) on
//! a pseudo-terminal, for running the motion stage without hardware.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use pipetrack_fakelegs::FakeLegsConfig;

/// Options of `pipetrack fake-legs`.
#[derive(clap::Args)]
pub struct FakeLegsArgs {
    /// Config file whose [fake_legs] section sets the controller (status rate, servo lag, …).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
}

/// Set by SIGINT or SIGTERM.
static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn request_stop(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Runs the controller until Ctrl-C or SIGTERM, printing the port's path on
/// stdout (one line) and the counters at the end on stderr.
pub fn run(args: &FakeLegsArgs) -> Result<(), String> {
    let cfg: FakeLegsConfig = match &args.config {
        None => FakeLegsConfig::default(),
        Some(path) => {
            pipetrack_common::config::load_section_or_default(path, "fake_legs").map_err(|e| e.to_string())?
        }
    };
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, request_stop as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, request_stop as *const () as libc::sighandler_t);
    }
    let counters = pipetrack_fakelegs::run_on_pty(
        cfg,
        |path| {
            println!("{path}");
            eprintln!("fake leg controller on {path} (Ctrl-C to stop)");
        },
        &STOP,
    )
    .map_err(|e| e.to_string())?;
    eprintln!("fake leg controller stopped: {counters:?}");
    Ok(())
}
