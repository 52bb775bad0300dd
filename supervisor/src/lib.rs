//! pipetrack's supervisor: runs the four stages as separate processes.
//!
//! - [`up`] (`pipetrack up [--config FILE]`): checks every stage's
//!   configuration first (`pipetrack-<stage> --check`), starts the fake leg
//!   controller on a pseudo terminal when `[supervisor] fake_legs` is set
//!   (and points motion at it), then starts capture, vision, tracker and
//!   motion as child processes; restarts a stage that dies after a backoff
//!   (`restart_min_ms`, doubling per consecutive quick death up to
//!   `restart_max_ms`, back to the minimum after `stable_after_s` of
//!   running); prints each stage's state and rate from its heartbeats;
//!   on SIGINT/SIGTERM stops every stage (SIGTERM, SIGKILL after
//!   `stop_timeout_ms`), removes the iceoryx2 resources any of them left,
//!   and returns.
//! - [`status`] (`pipetrack status [--config FILE]`): which stages are live
//!   or dead (iceoryx2's node list and the heartbeats) and the topic rates.
//! - [`bench::bench_e2e`] (`pipetrack-supervisor bench-e2e`): capture →
//!   serial-write latency, drops, per-stage CPU and memory, frame-hop latency.
//!
//! Children get `PR_SET_PDEATHSIG = SIGTERM`, so they stop when the
//! supervisor dies, even by SIGKILL. A stage killed with SIGKILL leaves its
//! iceoryx2 ports behind; the restarted stage removes them at start
//! ([`pipetrack_common::ipc::open_node`]), so no manual clean-up is needed.

pub mod bench;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use pipetrack_common::iceoryx2::node::NodeView;
use pipetrack_common::iceoryx2::prelude::*;
use pipetrack_common::ipc::{monotonic_ns, open_node, Inlet, Ipc};
use pipetrack_common::stage::{section_of, Backoff, StageArgs, TopicsConfig};
use pipetrack_common::topics::{self, Heartbeat, SkipReason, StageId, StageState, HEARTBEAT};
use serde::{Deserialize, Serialize};
use tracing::{info, warn};

/// The `[supervisor]` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Directory of the `pipetrack-<stage>` binaries; empty: the directory
    /// of the running executable.
    pub bin_dir: PathBuf,
    /// First restart delay, ms (> 0). Default 100.
    pub restart_min_ms: u64,
    /// Longest restart delay, ms (≥ restart_min_ms). Default 5000.
    pub restart_max_ms: u64,
    /// A stage that ran this long before dying restarts after the first
    /// delay again, seconds. Default 10.
    pub stable_after_s: f64,
    /// Grace between SIGTERM and SIGKILL when stopping, ms. Default 2000.
    pub stop_timeout_ms: u64,
    /// Run the fake leg controller on a pseudo terminal and point motion at
    /// it. Default true.
    pub fake_legs: bool,
    /// Print a status line this often, ms; 0 = never. Default 1000.
    pub show_every_ms: u64,
    /// Write each stage's stderr to `<log_dir>/<stage>.log` (appending)
    /// instead of the supervisor's stderr; empty: inherit. Default empty.
    pub log_dir: PathBuf,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            bin_dir: PathBuf::new(),
            restart_min_ms: 100,
            restart_max_ms: 5000,
            stable_after_s: 10.0,
            stop_timeout_ms: 2000,
            fake_legs: true,
            show_every_ms: 1000,
            log_dir: PathBuf::new(),
        }
    }
}

impl SupervisorConfig {
    /// Checks the ranges documented on the fields; names the first bad one.
    pub fn validate(&self) -> Result<(), String> {
        if self.restart_min_ms == 0 || self.restart_max_ms < self.restart_min_ms {
            return Err("supervisor.restart_min_ms must be > 0 and ≤ restart_max_ms".into());
        }
        if !(self.stable_after_s >= 0.0 && self.stable_after_s.is_finite()) {
            return Err("supervisor.stable_after_s must be ≥ 0".into());
        }
        Ok(())
    }

    /// The directory the stage binaries are taken from.
    pub fn bin_dir(&self) -> Result<PathBuf, String> {
        if !self.bin_dir.as_os_str().is_empty() {
            return Ok(self.bin_dir.clone());
        }
        let exe = std::env::current_exe().map_err(|e| format!("cannot find the running executable: {e}"))?;
        exe.parent()
            .map(Path::to_path_buf)
            .ok_or_else(|| "the running executable has no directory".to_string())
    }
}

/// Everything [`up`] needs from the command line.
#[derive(Clone, Debug, Default)]
pub struct UpOptions {
    /// The configuration file (default: every setting's default).
    pub config: Option<PathBuf>,
}

/// iceoryx2 logs only errors (it warns on every start when no iceoryx2
/// config file exists, which is the normal case off the robot).
fn quiet_iceoryx2() {
    set_log_level(LogLevel::Error);
}

/// One supervised stage.
struct Supervised {
    stage: StageId,
    bin: PathBuf,
    extra: Vec<String>,
    child: Option<Child>,
    started: Instant,
    restart_at: Option<Instant>,
    backoff: Backoff,
    restarts: u32,
    heartbeat: Inlet<Heartbeat>,
    last_hb: Option<Heartbeat>,
}

/// Runs `bin --check` for a stage: the stage loads and validates its
/// configuration and exits. Returns its message on failure.
fn check_stage(bin: &Path, args: &[String]) -> Result<(), String> {
    let out = Command::new(bin)
        .args(args)
        .arg("--check")
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("cannot run {}: {e}", bin.display()))?;
    if out.status.success() {
        return Ok(());
    }
    let msg = String::from_utf8_lossy(&out.stderr);
    let line = msg
        .lines()
        .rev()
        .find(|l| l.starts_with("pipetrack-"))
        .unwrap_or_else(|| msg.trim());
    Err(line.to_string())
}

fn stage_args(config: &Option<PathBuf>, extra: &[String]) -> Vec<String> {
    let mut v = Vec::new();
    if let Some(c) = config {
        v.push("--config".to_string());
        v.push(c.display().to_string());
    }
    v.extend(extra.iter().cloned());
    v
}

fn spawn(s: &Supervised, config: &Option<PathBuf>, log_dir: &Path) -> std::io::Result<Child> {
    let mut cmd = Command::new(&s.bin);
    cmd.args(stage_args(config, &s.extra)).stdin(Stdio::null());
    if !log_dir.as_os_str().is_empty() {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log_dir.join(format!("{}.log", s.stage.name())))?;
        cmd.stderr(f.try_clone()?).stdout(f);
    }
    // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            // Stop with the supervisor, whatever kills it.
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.spawn()
}

/// Sends `sig` to a child process.
fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: kill has no memory-safety preconditions; the pid is our child's.
    unsafe {
        libc::kill(child.id() as libc::pid_t, sig);
    }
}

/// One status line: `capture running 30.0 Hz | vision …`.
fn status_line(stages: &[Supervised]) -> String {
    let mut s = String::new();
    for (i, st) in stages.iter().enumerate() {
        if i > 0 {
            s.push_str(" | ");
        }
        let alive = st.child.is_some();
        match (&st.last_hb, alive) {
            (_, false) => {
                let _ = write!(s, "{} down (restart #{})", st.stage.name(), st.restarts + 1);
            }
            (Some(hb), true) => {
                let state = hb.stage_state().map(StageState::name).unwrap_or("?");
                let _ = write!(s, "{} {} {:.1} Hz", st.stage.name(), state, hb.rate_hz);
                if hb.stage == StageId::Motion as u8 && hb.safe_reason != 0 {
                    let r = topics::SafeReason::from_code(hb.safe_reason)
                        .map(|r| r.name())
                        .unwrap_or("?");
                    let _ = write!(s, " (safe: {r})");
                }
            }
            (None, true) => {
                let _ = write!(s, "{} starting", st.stage.name());
            }
        }
    }
    s
}

/// The four stages as supervised child processes: started with the same
/// configuration file (plus per-stage `--set` overrides), restarted with
/// backoff when they die, watched through their heartbeats, stopped on
/// [`Fleet::stop`] or drop. [`up`] and the simulator (`pipetrack sim`) run
/// one.
pub struct Fleet {
    stages: Vec<Supervised>,
    config: Option<PathBuf>,
    cfg: SupervisorConfig,
    first_start: bool,
}

impl Fleet {
    /// Checks every stage's configuration (`pipetrack-<stage> --check` with
    /// `config` and `extra(stage)`), then prepares the four stages; the
    /// first [`Fleet::poll`] starts them. Heartbeats are read through `node`
    /// under `topics`.
    ///
    /// Errors: a stage binary is missing from `cfg`'s bin_dir, a stage's
    /// check fails (its message names the file and key), a heartbeat topic
    /// cannot be opened.
    pub fn new(
        node: &Node<Ipc>,
        topics: &TopicsConfig,
        cfg: &SupervisorConfig,
        config: Option<PathBuf>,
        extra: impl Fn(StageId) -> Vec<String>,
    ) -> Result<Fleet, String> {
        let bin_dir = cfg.bin_dir()?;
        if !cfg.log_dir.as_os_str().is_empty() {
            std::fs::create_dir_all(&cfg.log_dir)
                .map_err(|e| format!("cannot create {}: {e}", cfg.log_dir.display()))?;
        }
        let mut stages = Vec::new();
        for stage in StageId::ALL {
            let bin = bin_dir.join(format!("pipetrack-{}", stage.name()));
            if !bin.exists() {
                return Err(format!(
                    "stage binary {} not found (build it with `cargo build --release --workspace --bins`, or set [supervisor] bin_dir)",
                    bin.display()
                ));
            }
            let extra = extra(stage);
            check_stage(&bin, &stage_args(&config, &extra))?;
            let heartbeat =
                Inlet::<Heartbeat>::create(node, &topics::heartbeat_service_name(&topics.prefix, stage), &HEARTBEAT)
                    .map_err(|e| e.to_string())?;
            stages.push(Supervised {
                stage,
                bin,
                extra,
                child: None,
                started: Instant::now(),
                restart_at: Some(Instant::now()),
                backoff: Backoff::new(
                    Duration::from_millis(cfg.restart_min_ms),
                    Duration::from_millis(cfg.restart_max_ms),
                ),
                restarts: 0,
                heartbeat,
                last_hb: None,
            });
        }
        Ok(Fleet {
            stages,
            config,
            cfg: cfg.clone(),
            first_start: true,
        })
    }

    /// Reaps dead stages (a line to `out` for each, restart scheduled after
    /// the backoff), starts those whose restart is due, and takes each
    /// stage's newest heartbeat. Call it every few milliseconds.
    pub fn poll(&mut self, out: &mut dyn Write) {
        let now = Instant::now();
        for s in self.stages.iter_mut() {
            if let Some(child) = s.child.as_mut() {
                if let Ok(Some(status)) = child.try_wait() {
                    let ran = now.duration_since(s.started);
                    if ran.as_secs_f64() >= self.cfg.stable_after_s {
                        s.backoff.reset();
                    }
                    let delay = s.backoff.next_delay();
                    warn!(
                        "stage {} exited ({status}) after {:.1} s; restarting in {} ms",
                        s.stage.name(),
                        ran.as_secs_f64(),
                        delay.as_millis()
                    );
                    let _ = writeln!(
                        out,
                        "pipetrack: stage {} exited ({status}); restart in {} ms",
                        s.stage.name(),
                        delay.as_millis()
                    );
                    s.child = None;
                    s.last_hb = None;
                    s.restart_at = Some(now + delay);
                }
            }
            if s.child.is_none() && s.restart_at.is_some_and(|t| now >= t) {
                match spawn(s, &self.config, &self.cfg.log_dir) {
                    Ok(c) => {
                        if !self.first_start {
                            s.restarts += 1;
                        }
                        info!("started {} (pid {})", s.stage.name(), c.id());
                        s.child = Some(c);
                        s.started = now;
                        s.restart_at = None;
                    }
                    Err(e) => {
                        let delay = s.backoff.next_delay();
                        warn!(
                            "cannot start {}: {e}; retry in {} ms",
                            s.stage.name(),
                            delay.as_millis()
                        );
                        s.restart_at = Some(now + delay);
                    }
                }
            }
            if let Ok(Some((hb, _))) = s.heartbeat.latest() {
                // Only this child's heartbeats (not a dead predecessor's history).
                if s.child.as_ref().is_some_and(|c| c.id() == hb.pid) {
                    s.last_hb = Some(hb);
                }
            }
            s.heartbeat.drain_events();
        }
        self.first_start = false;
    }

    /// Every stage runs and has sent a heartbeat (its ports exist).
    pub fn all_up(&self) -> bool {
        self.stages.iter().all(|s| s.child.is_some() && s.last_hb.is_some())
    }

    /// Restarts so far, all stages together.
    pub fn restarts(&self) -> u32 {
        self.stages.iter().map(|s| s.restarts).sum()
    }

    /// The pid of `stage`'s running process.
    pub fn pid(&self, stage: StageId) -> Option<u32> {
        self.stages
            .iter()
            .find(|s| s.stage == stage)
            .and_then(|s| s.child.as_ref())
            .map(Child::id)
    }

    /// One line: each stage's state and rate (`capture running 30.0 Hz | …`).
    pub fn status_line(&self) -> String {
        status_line(&self.stages)
    }

    /// Stops every stage: SIGTERM, then SIGKILL after `stop_timeout_ms`.
    /// Idempotent; also done on drop.
    pub fn stop(&mut self) {
        for s in self.stages.iter() {
            if let Some(c) = &s.child {
                signal(c, libc::SIGTERM);
            }
        }
        let deadline = Instant::now() + Duration::from_millis(self.cfg.stop_timeout_ms);
        for s in self.stages.iter_mut() {
            if let Some(mut c) = s.child.take() {
                loop {
                    match c.try_wait() {
                        Ok(Some(_)) => break,
                        Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
                        _ => {
                            warn!("stage {} did not stop in time; killing it", s.stage.name());
                            let _ = c.kill();
                            let _ = c.wait();
                            break;
                        }
                    }
                }
            }
            s.restart_at = None;
        }
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        self.stop();
    }
}

/// `pipetrack up`: runs the stages until SIGINT or SIGTERM (rules in the
/// crate documentation). Status lines go to `out`.
///
/// Errors: the configuration cannot be read or fails a stage's check (the
/// message names the stage, file and key), a binary is missing, the fake
/// leg controller or the iceoryx2 node cannot be created.
pub fn up(opts: &UpOptions, out: &mut dyn Write) -> Result<(), String> {
    quiet_iceoryx2();
    let args = StageArgs {
        config: opts.config.clone(),
        sets: Vec::new(),
        check: false,
    };
    let table = args.table().map_err(|e| e.to_string())?;
    let origin = args.origin();
    let cfg: SupervisorConfig = section_of(&table, "supervisor", &origin).map_err(|e| e.to_string())?;
    cfg.validate().map_err(|e| format!("config `{origin}`: {e}"))?;
    let topics = TopicsConfig::load(&args)?;
    if let Some(p) = &opts.config {
        let graph = pipetrack_common::stage::load_graph(p).map_err(|e| e.to_string())?;
        if !graph.is_empty() {
            pipetrack_common::stage::check_graph(&graph).map_err(|e| format!("config `{origin}`: {e}"))?;
        }
    }
    let fake_cfg: pipetrack_fakelegs::FakeLegsConfig =
        section_of(&table, "fake_legs", &origin).map_err(|e| e.to_string())?;
    let iox = topics.iceoryx2().map_err(|e| e.to_string())?;
    let (node, cleanup) =
        open_node(&topics::node_name(&topics.prefix, "supervisor"), iox.as_ref()).map_err(|e| e.to_string())?;
    if cleanup.removed > 0 {
        info!("removed the resources of {} dead node(s)", cleanup.removed);
    }

    // The fake controller's port is known only once it runs; the checks
    // run with a placeholder (motion does not open its port on --check).
    let fake = if cfg.fake_legs {
        let (handle, path) = pipetrack_fakelegs::spawn_on_pty(fake_cfg).map_err(|e| format!("fake legs: {e}"))?;
        info!("fake leg controller on {path}");
        Some((handle, path))
    } else {
        None
    };
    let port = fake.as_ref().map(|(_, p)| p.clone());
    let mut fleet = Fleet::new(&node, &topics, &cfg, opts.config.clone(), |stage| {
        match (&port, stage) {
            (Some(path), StageId::Motion) => vec!["--set".to_string(), format!("motion.link.port={path:?}")],
            _ => Vec::new(),
        }
    })?;

    let show_every = Duration::from_millis(cfg.show_every_ms);
    let mut next_show = Instant::now() + show_every;
    while node.wait(Duration::from_millis(10)).is_ok() {
        fleet.poll(out);
        let now = Instant::now();
        if !show_every.is_zero() && now >= next_show {
            let _ = writeln!(out, "{}", fleet.status_line());
            let _ = out.flush();
            next_show = now + show_every;
        }
    }

    let _ = writeln!(out, "pipetrack up: stopping");
    fleet.stop();
    drop(fleet);
    // Whatever a killed stage left behind.
    let _ = node.try_cleanup_dead_nodes();
    if let Some((handle, _)) = fake {
        let legs = handle.stop();
        info!("fake legs stopped: {:?}", legs.counters());
    }
    let _ = writeln!(out, "pipetrack up: stopped");
    Ok(())
}

/// One stage as `pipetrack status` sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct StageStatus {
    /// The stage.
    pub stage: StageId,
    /// Live iceoryx2 nodes of this stage (normally 0 or 1).
    pub alive_nodes: usize,
    /// Dead nodes of this stage whose resources were not yet removed.
    pub dead_nodes: usize,
    /// The latest heartbeat, if one was received.
    pub heartbeat: Option<Heartbeat>,
    /// Age of that heartbeat, seconds.
    pub heartbeat_age_s: f64,
    /// Live: a live node and a heartbeat younger than 3 heartbeat intervals.
    pub live: bool,
}

/// Collects [`StageStatus`] for every stage under the configuration's
/// prefix, waiting up to `wait` for heartbeats.
///
/// Errors: the configuration is invalid, or iceoryx2 cannot list nodes or
/// open the heartbeat topics.
pub fn collect_status(config: Option<&Path>, wait: Duration) -> Result<Vec<StageStatus>, String> {
    quiet_iceoryx2();
    let args = StageArgs {
        config: config.map(Path::to_path_buf),
        sets: Vec::new(),
        check: false,
    };
    let topics = TopicsConfig::load(&args)?;
    let iox = topics.iceoryx2().map_err(|e| e.to_string())?;
    let own = format!("{}/status-{}", topics.prefix, std::process::id());
    let (node, _) = open_node(&own, iox.as_ref()).map_err(|e| e.to_string())?;
    let mut nodes: BTreeMap<String, (usize, usize)> = BTreeMap::new();
    let config = node.config().clone();
    Node::<Ipc>::list(&config, |state| {
        let (name, alive) = match &state {
            NodeState::Alive(v) => (v.details().as_ref().map(|d| d.name().to_string()), true),
            NodeState::Dead(v) => (v.details().as_ref().map(|d| d.name().to_string()), false),
            _ => (None, false),
        };
        if let Some(n) = name {
            let e = nodes.entry(n).or_default();
            if alive {
                e.0 += 1;
            } else {
                e.1 += 1;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("cannot list iceoryx2 nodes: {e:?}"))?;
    let mut inlets = Vec::new();
    for stage in StageId::ALL {
        let inlet = Inlet::<Heartbeat>::create(
            &node,
            &topics::heartbeat_service_name(&topics.prefix, stage),
            &HEARTBEAT,
        )
        .map_err(|e| e.to_string())?;
        inlets.push((stage, inlet, None::<Heartbeat>));
    }
    let until = Instant::now() + wait;
    while Instant::now() < until && inlets.iter().any(|(_, _, h)| h.is_none()) {
        for (_, inlet, last) in inlets.iter_mut() {
            if let Ok(Some((hb, _))) = inlet.latest() {
                *last = Some(hb);
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let now = monotonic_ns();
    let limit = 3.0 * topics.heartbeat().as_secs_f64();
    Ok(inlets
        .into_iter()
        .map(|(stage, _, hb)| {
            let (alive, dead) = nodes
                .get(&topics::node_name(&topics.prefix, stage.name()))
                .copied()
                .unwrap_or_default();
            let age = hb
                .map(|h| now.saturating_sub(h.timestamp_ns) as f64 * 1e-9)
                .unwrap_or(f64::INFINITY);
            let stopping = hb.is_some_and(|h| h.state == StageState::Stopping as u8);
            StageStatus {
                stage,
                alive_nodes: alive,
                dead_nodes: dead,
                heartbeat: hb,
                heartbeat_age_s: age,
                live: alive > 0 && age < limit && !stopping,
            }
        })
        .collect())
}

/// The topic each stage's output rate measures.
fn output_topic(stage: StageId) -> &'static str {
    match stage {
        StageId::Capture => "frames",
        StageId::Vision => "detections",
        StageId::Tracker => "track",
        StageId::Motion => "commands",
    }
}

/// `pipetrack status`: prints one line per stage (live/dead, pid, state,
/// its output topic's rate, counters) to `out`. Returns whether all four
/// stages are live.
///
/// Errors: as [`collect_status`].
pub fn status(config: Option<&Path>, out: &mut dyn Write) -> Result<bool, String> {
    let st = collect_status(config, Duration::from_millis(600))?;
    let _ = writeln!(
        out,
        "{:<8} {:<5} {:>7} {:<9} {:<11} {:>8} {:>10}  skipped",
        "stage", "live", "pid", "state", "topic", "rate_hz", "published"
    );
    for s in &st {
        let (pid, state, rate, published, skipped) = match &s.heartbeat {
            Some(h) => (
                h.pid.to_string(),
                h.stage_state().map(StageState::name).unwrap_or("?").to_string(),
                format!("{:.1}", if s.live { h.rate_hz } else { 0.0 }),
                h.published.to_string(),
                SkipReason::ALL
                    .iter()
                    .filter(|r| h.skipped[**r as usize] > 0)
                    .map(|r| format!("{}={}", r.name(), h.skipped[*r as usize]))
                    .collect::<Vec<_>>()
                    .join(","),
            ),
            None => ("-".into(), "-".into(), "0.0".into(), "-".into(), String::new()),
        };
        let _ = writeln!(
            out,
            "{:<8} {:<5} {:>7} {:<9} {:<11} {:>8} {:>10}  {}{}",
            s.stage.name(),
            if s.live { "yes" } else { "no" },
            pid,
            state,
            output_topic(s.stage),
            rate,
            published,
            skipped,
            if s.dead_nodes > 0 {
                format!(" ({} dead node(s) not yet cleaned)", s.dead_nodes)
            } else {
                String::new()
            }
        );
    }
    Ok(st.iter().all(|s| s.live))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_defaults_and_checks() {
        let c = SupervisorConfig::default();
        assert!(c.validate().is_ok());
        let bad = SupervisorConfig {
            restart_max_ms: 10,
            ..SupervisorConfig::default()
        };
        assert!(bad.validate().unwrap_err().contains("restart_min_ms"));
        let t: toml::Table = "[supervisor]\nrestart_min_ms = 50\n".parse().unwrap();
        let c: SupervisorConfig = section_of(&t, "supervisor", "t").unwrap();
        assert_eq!(c.restart_min_ms, 50);
        let t: toml::Table = "[supervisor]\nrestart_min = 50\n".parse().unwrap();
        assert!(section_of::<SupervisorConfig>(&t, "supervisor", "t")
            .unwrap_err()
            .to_string()
            .contains("restart_min"));
    }

    #[test]
    fn stage_args_carry_config_and_overrides() {
        let a = stage_args(&Some(PathBuf::from("/x.toml")), &["--set".into(), "a=1".into()]);
        assert_eq!(a, ["--config", "/x.toml", "--set", "a=1"]);
        assert!(stage_args(&None, &[]).is_empty());
    }
}
