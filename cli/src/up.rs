//! `pipetrack up` and `pipetrack status`: the supervisor
//! ([`pipetrack_supervisor`]) from the main command.

use std::path::PathBuf;

/// Arguments of `pipetrack up` and `pipetrack status`.
#[derive(clap::Args, Debug)]
pub struct UpArgs {
    /// Configuration file (TOML, see deploy/pipetrack.toml); default: every setting's default.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// `pipetrack up`: runs the four stages until Ctrl-C / SIGTERM.
pub fn up(args: &UpArgs) -> Result<(), String> {
    pipetrack_supervisor::up(
        &pipetrack_supervisor::UpOptions {
            config: args.config.clone(),
        },
        &mut std::io::stdout(),
    )
}

/// `pipetrack status`: live and dead stages and topic rates; an error when
/// a stage is not live.
pub fn status(args: &UpArgs) -> Result<(), String> {
    match pipetrack_supervisor::status(args.config.as_deref(), &mut std::io::stdout())? {
        true => Ok(()),
        false => Err("not every stage is live".to_string()),
    }
}
