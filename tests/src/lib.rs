//! Cross-crate tests of pipetrack live in `tests/tests/`: detector accuracy
//! on the synthetic standard set and on the labelled real photos
//! (`data/real`), tracking, the running system (`system.rs`) and the
//! closed-loop simulator with the stage processes (`sim.rs`), a recorded
//! simulation read back with the `mcap` Python library (`record.rs`), asserting the
//! thresholds the project promises.
//!
//! This library holds what several of those tests share.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// `target/<profile>`, after making sure the stage binaries there are built.
///
/// A test binary of this package lives in `target/<profile>/deps/`; the
/// stage binaries of the other packages are in `target/<profile>/`.
/// `cargo test --workspace` has built them already; for `cargo test -p
/// pipetrack-tests` the first call runs `cargo build --bins -p …` for them
/// once (same profile, same target directory — a no-op when they are fresh).
pub fn stage_bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let exe = std::env::current_exe().expect("current exe");
        let dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile>")
            .to_path_buf();
        let mut cmd = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
        cmd.args(["build", "--bins", "--quiet"]);
        for p in [
            "pipetrack-capture",
            "pipetrack-vision",
            "pipetrack-tracker",
            "pipetrack-motion",
            "pipetrack-supervisor",
            "pipetrack-cli",
        ] {
            cmd.args(["-p", p]);
        }
        if dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        let manifest = Path::new(env!("CARGO_MANIFEST_DIR")).join("../Cargo.toml");
        cmd.arg("--manifest-path").arg(manifest);
        let status = cmd.status().expect("run cargo build");
        assert!(status.success(), "building the stage binaries failed");
        dir
    })
}
