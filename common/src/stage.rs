//! What every stage binary does around its library: command line, logging,
//! the `[topics]` configuration, heartbeats, and systemd notifications.
//!
//! A stage's `main` is [`stage_main`] (which does [`StageArgs::parse`] and
//! [`init_tracing`]) around its `run`: load its sections
//! ([`TopicsConfig::load`] and its own) → [`open_stage_node`] → open ports
//! → [`Systemd::ready`] → loop { wait in a `WaitSet` → take → call the
//! library → publish → [`Beat::tick`] → [`Systemd::ping`] } until the node
//! reports a termination request (SIGTERM or SIGINT).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use iceoryx2::prelude::Node;
use serde::{Deserialize, Serialize};

use crate::config::{load_section_or_default, ConfigError};
use crate::ipc::{monotonic_ns, open_node, Ipc, IpcError, Outlet};
use crate::topics::{self, Heartbeat, SkipReason, StageId, StageState, TopicSpec, ALL_TOPICS, HEARTBEAT};

/// The command line every stage binary accepts.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StageArgs {
    /// `--config FILE`: the TOML file with `[topics]` and the stage's
    /// section. Without it every setting has its default.
    pub config: Option<PathBuf>,
    /// `--set KEY=VALUE` overrides, in order: `KEY` a dotted path
    /// (`motion.link.port`), `VALUE` a TOML value (a bare word that is not
    /// valid TOML is taken as a string). The supervisor uses this to point
    /// motion at the fake leg controller's pseudo terminal.
    pub sets: Vec<(String, String)>,
    /// `--check`: load and validate the configuration, print `config ok`,
    /// exit 0 (or the error, exit 1) without opening any port. The
    /// supervisor runs this for every stage before starting any.
    pub check: bool,
}

impl StageArgs {
    /// Parses `args` (without the program name): `--config FILE` (or
    /// `--config=FILE`), `--help`, `--version`.
    ///
    /// Returns `Err(text)` for `--help`/`--version` (text to print, exit 0)
    /// as [`ArgsOutcome::Exit`] and for bad arguments as
    /// [`ArgsOutcome::Error`] (print, exit 2).
    pub fn parse_from<I: IntoIterator<Item = String>>(stage: &str, args: I) -> Result<Self, ArgsOutcome> {
        let mut out = StageArgs::default();
        let mut it = args.into_iter();
        while let Some(a) = it.next() {
            if a == "--help" || a == "-h" {
                return Err(ArgsOutcome::Exit(format!(
                    "pipetrack-{stage}: the {stage} stage of pipetrack\n\n\
                     usage: pipetrack-{stage} [--config FILE] [--set KEY=VALUE]... [--check]\n\n\
                     --config FILE     TOML configuration ([topics] and [{stage}] sections; see deploy/pipetrack.toml)\n\
                     --set KEY=VALUE   override one setting, e.g. --set {stage}.key=value\n\
                     --check           validate the configuration and exit\n\
                     Logging: RUST_LOG (default info). Stops on SIGTERM or SIGINT."
                )));
            } else if a == "--version" || a == "-V" {
                return Err(ArgsOutcome::Exit(format!(
                    "pipetrack-{stage} {}",
                    env!("CARGO_PKG_VERSION")
                )));
            } else if a == "--config" {
                match it.next() {
                    Some(p) => out.config = Some(PathBuf::from(p)),
                    None => return Err(ArgsOutcome::Error("--config needs a FILE".into())),
                }
            } else if let Some(p) = a.strip_prefix("--config=") {
                out.config = Some(PathBuf::from(p));
            } else if a == "--check" {
                out.check = true;
            } else if a == "--set" || a.starts_with("--set=") {
                let kv = match a.strip_prefix("--set=") {
                    Some(kv) => kv.to_string(),
                    None => it
                        .next()
                        .ok_or_else(|| ArgsOutcome::Error("--set needs KEY=VALUE".into()))?,
                };
                let (k, v) = kv
                    .split_once('=')
                    .filter(|(k, _)| !k.is_empty())
                    .ok_or_else(|| ArgsOutcome::Error(format!("--set {kv:?}: expected KEY=VALUE")))?;
                out.sets.push((k.to_string(), v.to_string()));
            } else {
                return Err(ArgsOutcome::Error(format!(
                    "unexpected argument {a:?} (usage: pipetrack-{stage} [--config FILE])"
                )));
            }
        }
        Ok(out)
    }

    /// Parses the process's arguments; prints and exits on `--help`,
    /// `--version` (status 0) and on bad arguments (status 2).
    pub fn parse(stage: &str) -> Self {
        match Self::parse_from(stage, std::env::args().skip(1)) {
            Ok(a) => a,
            Err(ArgsOutcome::Exit(text)) => {
                println!("{text}");
                std::process::exit(0)
            }
            Err(ArgsOutcome::Error(text)) => {
                eprintln!("pipetrack-{stage}: {text}");
                std::process::exit(2)
            }
        }
    }

    /// The whole configuration as a TOML table: the file's (empty without
    /// `--config`) with the `--set` overrides applied.
    ///
    /// Errors: the file cannot be read or is not TOML; an override's path
    /// runs through a value that is not a table.
    pub fn table(&self) -> Result<toml::Table, ConfigError> {
        let origin = self.origin();
        let mut table = match &self.config {
            None => toml::Table::new(),
            Some(path) => {
                let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
                    origin: origin.clone(),
                    error,
                })?;
                text.parse().map_err(|e: toml::de::Error| ConfigError::Syntax {
                    origin: origin.clone(),
                    message: e.message().trim().replace('\n', " "),
                })?
            }
        };
        for (key, raw) in &self.sets {
            let value = format!("v = {raw}")
                .parse::<toml::Table>()
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(raw.clone()));
            let mut parts: Vec<&str> = key.split('.').collect();
            let last = parts.pop().unwrap_or_default();
            let mut t = &mut table;
            for p in parts {
                let entry = t
                    .entry(p.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
                t = entry.as_table_mut().ok_or_else(|| ConfigError::Section {
                    origin: origin.clone(),
                    section: key.clone(),
                    message: format!("--set {key}: `{p}` is not a table"),
                })?;
            }
            t.insert(last.to_string(), value);
        }
        Ok(table)
    }

    /// Names the configuration in messages: the file, or `defaults`.
    pub fn origin(&self) -> String {
        match &self.config {
            Some(p) => p.display().to_string(),
            None => "defaults".to_string(),
        }
    }

    /// Loads `section` (dotted for nested tables) of [`StageArgs::table`]
    /// into `T`: the default when the section is absent. A file that was
    /// given but cannot be read is an error (unlike
    /// [`load_section_or_default`]), and so is an unknown key.
    pub fn section<T: serde::de::DeserializeOwned + Default>(&self, section: &str) -> Result<T, ConfigError> {
        let table = self.table()?;
        section_of(&table, section, &self.origin())
    }
}

/// Deserialises `section` (dotted) of `table` into `T`, the default when
/// absent; `origin` names the configuration in errors.
pub fn section_of<T: serde::de::DeserializeOwned + Default>(
    table: &toml::Table,
    section: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    let mut value = Some(toml::Value::Table(table.clone()));
    for part in section.split('.') {
        value = match value {
            Some(toml::Value::Table(mut t)) => t.remove(part),
            _ => None,
        };
    }
    match value {
        None => Ok(T::default()),
        Some(v) => v.try_into().map_err(|e: toml::de::Error| ConfigError::Section {
            origin: origin.to_string(),
            section: section.to_string(),
            message: e.message().trim().replace('\n', " "),
        }),
    }
}

/// Why [`StageArgs::parse_from`] did not give arguments.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ArgsOutcome {
    /// `--help` or `--version`: print this and exit 0.
    Exit(String),
    /// Bad arguments: print this and exit 2.
    Error(String),
}

/// Sets up `tracing` to stderr (journald picks it up under systemd), level
/// from `RUST_LOG` (default `info`), colours only on a terminal, and quiets
/// iceoryx2's own logger to errors (it would warn on every start that no
/// iceoryx2 config file exists).
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(filter)
        .with_target(false)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
}

/// The whole `main` of the stage binary `pipetrack-{stage}`: parses its
/// command line ([`StageArgs::parse`], which exits on `--help` or bad
/// arguments), starts [`init_tracing`], and calls `run`. An error from
/// `run` is logged and printed to stderr as `pipetrack-{stage}: {error}`
/// (stderr alone may be all an operator sees when tracing is filtered out)
/// and gives exit status 1, which systemd's `Restart=on-failure` acts on;
/// `Ok` gives 0.
pub fn stage_main(stage: &str, run: impl FnOnce(&StageArgs) -> Result<(), String>) -> ExitCode {
    let args = StageArgs::parse(stage);
    init_tracing();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e}");
            eprintln!("pipetrack-{stage}: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Opens the iceoryx2 node of stage `stage` ([`topics::node_name`] under
/// `topics.prefix`, with the iceoryx2 configuration `iox`, see
/// [`TopicsConfig::iceoryx2`]) and logs how many dead nodes' resources the
/// opening removed (a stage that crashed leaves its services' resources
/// behind until the next node cleans them up).
///
/// Errors: the node cannot be created, as a message naming it.
pub fn open_stage_node(
    topics: &TopicsConfig,
    stage: &str,
    iox: Option<&iceoryx2::prelude::Config>,
) -> Result<Node<Ipc>, String> {
    let (node, cleanup) = open_node(&topics::node_name(&topics.prefix, stage), iox).map_err(|e| e.to_string())?;
    if cleanup.removed + cleanup.failed > 0 {
        tracing::info!(
            "removed the resources of {} dead node(s) ({} failed)",
            cleanup.removed,
            cleanup.failed
        );
    }
    Ok(node)
}

/// The `[topics]` section: where the services live and how often stages
/// report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TopicsConfig {
    /// Service-name prefix ([`topics::check_prefix`]). Default `pipetrack`.
    pub prefix: String,
    /// Heartbeat interval, milliseconds (10–10000). Default 200.
    pub heartbeat_ms: u64,
    /// iceoryx2 configuration file; default: iceoryx2's own search
    /// (`/etc/iceoryx2/iceoryx2.toml` is what `deploy/install.sh` installs).
    pub iceoryx2_config: Option<PathBuf>,
}

impl Default for TopicsConfig {
    fn default() -> Self {
        TopicsConfig {
            prefix: topics::DEFAULT_PREFIX.to_string(),
            heartbeat_ms: 200,
            iceoryx2_config: None,
        }
    }
}

impl TopicsConfig {
    /// Loads and checks `[topics]` from the arguments' config file.
    ///
    /// Errors: the file cannot be read or parsed, an unknown key, a bad
    /// prefix or a heartbeat interval outside 10–10000 ms (the message names
    /// the file and key).
    pub fn load(args: &StageArgs) -> Result<Self, String> {
        let cfg: TopicsConfig = args.section("topics").map_err(|e| e.to_string())?;
        cfg.validate().map_err(|e| match &args.config {
            Some(p) => format!("config `{}`, section [topics]: {e}", p.display()),
            None => e,
        })?;
        Ok(cfg)
    }

    /// Checks the prefix and the heartbeat interval.
    pub fn validate(&self) -> Result<(), String> {
        topics::check_prefix(&self.prefix).map_err(|e| format!("prefix: {e}"))?;
        if !(10..=10_000).contains(&self.heartbeat_ms) {
            return Err(format!("heartbeat_ms must be 10..=10000, got {}", self.heartbeat_ms));
        }
        Ok(())
    }

    /// The heartbeat interval.
    pub fn heartbeat(&self) -> Duration {
        Duration::from_millis(self.heartbeat_ms)
    }

    /// `<prefix>/<spec.name>`.
    pub fn service(&self, spec: &TopicSpec) -> String {
        topics::service_name(&self.prefix, spec)
    }

    /// The iceoryx2 configuration to use, `None` for iceoryx2's search.
    pub fn iceoryx2(&self) -> Result<Option<iceoryx2::prelude::Config>, IpcError> {
        self.iceoryx2_config
            .as_deref()
            .map(crate::ipc::load_iceoryx2_config)
            .transpose()
    }
}

/// One edge of the `[graph]` section of `deploy/pipetrack.toml`: documents
/// the dataflow; [`check_graph`] holds it to [`ALL_TOPICS`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphEdge {
    /// The publishing stage.
    pub publisher: String,
    /// The subscribing stages (observers not listed).
    pub subscribers: Vec<String>,
    /// Payload type name.
    pub payload: String,
    /// Nominal rate, Hz.
    pub rate_hz: f64,
}

/// Checks a `[graph]` table against the topic specs: the same topics, and
/// for each the same publisher, subscribers and payload type.
///
/// Errors: the first difference, in words.
pub fn check_graph(graph: &BTreeMap<String, GraphEdge>) -> Result<(), String> {
    for spec in ALL_TOPICS {
        let e = graph
            .get(spec.name)
            .ok_or_else(|| format!("[graph.{}] is missing", spec.name))?;
        if e.publisher != spec.publisher {
            return Err(format!(
                "[graph.{}] publisher {:?} ≠ {:?}",
                spec.name, e.publisher, spec.publisher
            ));
        }
        if e.subscribers
            .iter()
            .map(String::as_str)
            .ne(spec.subscribers.iter().copied())
        {
            return Err(format!(
                "[graph.{}] subscribers {:?} ≠ {:?}",
                spec.name, e.subscribers, spec.subscribers
            ));
        }
        let payload = match spec.payload {
            topics::PayloadKind::Frame => "pipetrack.FrameHeader.v1 + [u8]",
            topics::PayloadKind::Fixed { type_name, .. } => type_name,
        };
        if e.payload != payload {
            return Err(format!("[graph.{}] payload {:?} ≠ {:?}", spec.name, e.payload, payload));
        }
    }
    if let Some(extra) = graph.keys().find(|k| !ALL_TOPICS.iter().any(|s| s.name == k.as_str())) {
        return Err(format!("[graph.{extra}] is not a topic"));
    }
    Ok(())
}

/// Reads the `[graph]` section of a config file (empty when absent).
pub fn load_graph(path: &Path) -> Result<BTreeMap<String, GraphEdge>, ConfigError> {
    load_section_or_default(path, "graph")
}

/// A stage's heartbeat: counters the stage updates as it works, published
/// every interval on `heartbeat/<stage>`.
pub struct Beat {
    outlet: Outlet<Heartbeat>,
    hb: Heartbeat,
    interval_ns: u64,
    next_ns: u64,
    last_ns: u64,
    last_published: u64,
    last_received: u64,
    degraded: bool,
    stopping: bool,
}

impl Beat {
    /// A heartbeat publisher for `stage` under `prefix`, every `interval`.
    pub fn create(node: &Node<Ipc>, prefix: &str, stage: StageId, interval: Duration) -> Result<Self, IpcError> {
        let outlet = Outlet::create(node, &topics::heartbeat_service_name(prefix, stage), &HEARTBEAT)?;
        let now = monotonic_ns();
        Ok(Beat {
            outlet,
            hb: Heartbeat {
                stage: stage as u8,
                state: StageState::Starting as u8,
                pid: std::process::id(),
                started_ns: now,
                ..Heartbeat::default()
            },
            interval_ns: interval.as_nanos() as u64,
            next_ns: now,
            last_ns: now,
            last_published: 0,
            last_received: 0,
            degraded: false,
            stopping: false,
        })
    }

    /// Counts one input taken.
    pub fn received(&mut self) {
        self.hb.received += 1;
    }

    /// Counts one output published, for the frame `seq`.
    pub fn published(&mut self, seq: u64) {
        self.hb.published += 1;
        self.hb.last_seq = seq;
    }

    /// Counts `n` inputs skipped for `reason`.
    pub fn skipped(&mut self, reason: SkipReason, n: u64) {
        self.hb.skipped[reason as usize] += n;
    }

    /// Counts one reconnection (capture source, motion serial link).
    pub fn reconnected(&mut self) {
        self.hb.reconnects += 1;
    }

    /// Marks the stage degraded (source lost, fail-safe) or not.
    pub fn set_degraded(&mut self, degraded: bool) {
        self.degraded = degraded;
    }

    /// Sets motion's safe-state reason.
    pub fn set_safe_reason(&mut self, reason: topics::SafeReason) {
        self.hb.safe_reason = reason as u8;
    }

    /// The counters so far.
    pub fn counters(&self) -> &Heartbeat {
        &self.hb
    }

    /// Time until the next heartbeat is due (zero if overdue).
    pub fn due_in(&self, now_ns: u64) -> Duration {
        Duration::from_nanos(self.next_ns.saturating_sub(now_ns))
    }

    /// Publishes a heartbeat if one is due at `now_ns`; returns whether it did.
    ///
    /// State rules: Stopping after [`Beat::send_stopping`]; Degraded while
    /// set; Running when something was published since the last heartbeat;
    /// Starting while nothing was ever received or published; Idle
    /// otherwise. `rate_hz` = outputs since the last heartbeat / seconds
    /// since it.
    pub fn tick(&mut self, now_ns: u64) -> bool {
        if now_ns < self.next_ns {
            return false;
        }
        self.send(now_ns);
        true
    }

    /// Publishes a final heartbeat in state Stopping.
    pub fn send_stopping(&mut self) {
        self.stopping = true;
        self.send(monotonic_ns());
    }

    fn send(&mut self, now_ns: u64) {
        let dt = (now_ns.saturating_sub(self.last_ns)) as f64 * 1e-9;
        let published = self.hb.published - self.last_published;
        let received = self.hb.received - self.last_received;
        self.hb.rate_hz = if dt > 0.0 { (published as f64 / dt) as f32 } else { 0.0 };
        let state = if self.stopping {
            StageState::Stopping
        } else if self.degraded {
            StageState::Degraded
        } else if published > 0 {
            StageState::Running
        } else if self.hb.received == 0 && self.hb.published == 0 {
            StageState::Starting
        } else if received > 0 {
            StageState::Running
        } else {
            StageState::Idle
        };
        self.hb.state = state as u8;
        self.hb.timestamp_ns = now_ns;
        if let Err(e) = self.outlet.send(&self.hb) {
            tracing::warn!("heartbeat: {e}");
        }
        self.hb.seq += 1;
        self.last_ns = now_ns;
        self.last_published = self.hb.published;
        self.last_received = self.hb.received;
        // Keep a fixed cadence; after a long stall, restart it from now.
        self.next_ns = (self.next_ns + self.interval_ns).max(now_ns + self.interval_ns / 2);
    }
}

/// systemd notifications: readiness and watchdog pings. Every call is a
/// no-op when the process was not started by systemd (no `NOTIFY_SOCKET`).
#[derive(Debug)]
pub struct Systemd {
    watchdog: Option<Duration>,
    last_ping: std::time::Instant,
}

impl Default for Systemd {
    fn default() -> Self {
        Self::new()
    }
}

impl Systemd {
    /// Reads the watchdog interval (`WATCHDOG_USEC`) systemd gave this process.
    pub fn new() -> Self {
        Systemd {
            watchdog: sd_notify::watchdog_enabled(),
            last_ping: std::time::Instant::now(),
        }
    }

    /// The watchdog interval, if systemd set one.
    pub fn watchdog(&self) -> Option<Duration> {
        self.watchdog
    }

    /// Reports READY=1 with a status line.
    pub fn ready(&mut self, status: &str) {
        let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready, sd_notify::NotifyState::Status(status)]);
        self.last_ping = std::time::Instant::now();
    }

    /// Sends WATCHDOG=1 if half the watchdog interval has passed since the
    /// last ping. Call it from the main loop only (a stuck loop stops the
    /// pings and systemd restarts the stage).
    pub fn ping(&mut self) {
        if let Some(w) = self.watchdog {
            if self.last_ping.elapsed() >= w / 2 {
                let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
                self.last_ping = std::time::Instant::now();
            }
        }
    }

    /// Longest the main loop may sleep and still ping in time (`None`
    /// without a watchdog).
    pub fn max_sleep(&self) -> Option<Duration> {
        self.watchdog.map(|w| w / 4)
    }

    /// `wait`, shortened to [`Systemd::max_sleep`] when that is shorter:
    /// how long a main loop may sleep now.
    pub fn limit(&self, wait: Duration) -> Duration {
        self.max_sleep().map_or(wait, |m| wait.min(m))
    }

    /// Reports STOPPING=1.
    pub fn stopping(&self) {
        let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);
    }
}

/// Exponential backoff for reconnects and restarts.
///
/// The first delay after [`Backoff::reset`] (or creation) is `min`; each
/// further [`Backoff::next_delay`] doubles it, capped at `max`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Backoff {
    min: Duration,
    max: Duration,
    next: Duration,
    attempts: u32,
}

impl Backoff {
    /// A backoff from `min` doubling to `max` (`max` is raised to `min` if smaller).
    pub fn new(min: Duration, max: Duration) -> Self {
        Backoff {
            min,
            max: max.max(min),
            next: min,
            attempts: 0,
        }
    }

    /// The delay to wait now; the following call returns twice as much (capped).
    pub fn next_delay(&mut self) -> Duration {
        let d = self.next;
        self.next = (self.next * 2).min(self.max);
        self.attempts += 1;
        d
    }

    /// Delays handed out since the last reset.
    pub fn attempts(&self) -> u32 {
        self.attempts
    }

    /// Back to `min`.
    pub fn reset(&mut self) {
        self.next = self.min;
        self.attempts = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(v: &[&str]) -> Result<StageArgs, ArgsOutcome> {
        StageArgs::parse_from("vision", v.iter().map(|s| s.to_string()))
    }

    #[test]
    fn backoff_doubles_to_the_cap_and_resets() {
        let ms = Duration::from_millis;
        let mut b = Backoff::new(ms(100), ms(450));
        let d: Vec<_> = (0..5).map(|_| b.next_delay()).collect();
        assert_eq!(d, [ms(100), ms(200), ms(400), ms(450), ms(450)]);
        assert_eq!(b.attempts(), 5);
        b.reset();
        assert_eq!((b.next_delay(), b.attempts()), (ms(100), 1));
    }

    #[test]
    fn parses_the_command_line() {
        assert_eq!(args(&[]).unwrap(), StageArgs::default());
        assert_eq!(
            args(&["--config", "a.toml"]).unwrap().config,
            Some(PathBuf::from("a.toml"))
        );
        assert_eq!(
            args(&["--config=b.toml"]).unwrap().config,
            Some(PathBuf::from("b.toml"))
        );
        assert!(matches!(args(&["--config"]), Err(ArgsOutcome::Error(_))));
        assert!(matches!(args(&["--bogus"]), Err(ArgsOutcome::Error(m)) if m.contains("--bogus")));
        assert!(matches!(args(&["--help"]), Err(ArgsOutcome::Exit(m)) if m.contains("pipetrack-vision")));
        let a = args(&["--set", "motion.link.port=/dev/pts/3", "--set=topics.heartbeat_ms=50"]).unwrap();
        assert_eq!(a.sets.len(), 2);
        assert!(matches!(args(&["--set", "novalue"]), Err(ArgsOutcome::Error(_))));
        assert!(args(&["--check"]).unwrap().check);
    }

    #[test]
    fn overrides_apply_over_the_file() {
        let a = args(&[
            "--set",
            "motion.link.port=/dev/pts/3",
            "--set",
            "topics.heartbeat_ms=50",
        ])
        .unwrap();
        let t = a.table().unwrap();
        assert_eq!(t["motion"]["link"]["port"].as_str(), Some("/dev/pts/3"));
        assert_eq!(t["topics"]["heartbeat_ms"].as_integer(), Some(50));
        let c: TopicsConfig = a.section("topics").unwrap();
        assert_eq!(c.heartbeat_ms, 50);
        let bad = args(&["--set", "topics.heartbeat_ms=50", "--set", "topics.heartbeat_ms.x=1"]).unwrap();
        assert!(bad.table().is_err());
    }

    #[test]
    fn topics_section_is_checked() {
        let dir = std::env::temp_dir().join(format!("pipetrack-stage-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("c.toml");
        std::fs::write(&p, "[topics]\nprefix = \"a/b\"\n").unwrap();
        let a = StageArgs {
            config: Some(p.clone()),
            ..StageArgs::default()
        };
        let e = TopicsConfig::load(&a).unwrap_err();
        assert!(e.contains("c.toml") && e.contains("prefix"), "{e}");
        std::fs::write(&p, "[topics]\nprefx = \"x\"\n").unwrap();
        let e = TopicsConfig::load(&a).unwrap_err();
        assert!(e.contains("prefx"), "{e}");
        std::fs::write(&p, "[topics]\nprefix = \"t1\"\nheartbeat_ms = 50\n").unwrap();
        let c = TopicsConfig::load(&a).unwrap();
        assert_eq!((c.prefix.as_str(), c.heartbeat_ms), ("t1", 50));
        let missing = StageArgs {
            config: Some(dir.join("absent.toml")),
            ..StageArgs::default()
        };
        assert!(TopicsConfig::load(&missing).unwrap_err().contains("cannot read"));
        assert_eq!(
            TopicsConfig::load(&StageArgs::default()).unwrap(),
            TopicsConfig::default()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn heartbeats_carry_counters_state_and_rate() {
        let prefix = format!("stage-test-{}", std::process::id());
        let (node, _) = crate::ipc::open_node(&format!("{prefix}/n"), None).unwrap();
        let inlet = crate::ipc::Inlet::<Heartbeat>::create(
            &node,
            &topics::heartbeat_service_name(&prefix, StageId::Tracker),
            &HEARTBEAT,
        )
        .unwrap();
        let mut beat = Beat::create(&node, &prefix, StageId::Tracker, Duration::from_millis(100)).unwrap();
        let t0 = monotonic_ns();
        assert!(beat.tick(t0), "the first heartbeat is due at once");
        let hb = inlet.latest().unwrap().unwrap().0;
        assert_eq!(
            (hb.stage_id(), hb.stage_state()),
            (Some(StageId::Tracker), Some(StageState::Starting))
        );
        assert!(!beat.tick(t0 + 1_000_000), "not due yet");
        for seq in 0..10 {
            beat.received();
            beat.published(seq);
        }
        beat.skipped(SkipReason::Missed, 2);
        assert!(beat.tick(t0 + 100_000_000));
        let hb = inlet.latest().unwrap().unwrap().0;
        assert_eq!(hb.stage_state(), Some(StageState::Running));
        assert_eq!(
            (hb.published, hb.last_seq, hb.skipped[SkipReason::Missed as usize]),
            (10, 9, 2)
        );
        // 10 outputs in the ~100 ms since the first heartbeat.
        assert!((50.0..=110.0).contains(&hb.rate_hz), "{}", hb.rate_hz);
        assert!(beat.tick(t0 + 200_000_000));
        assert_eq!(inlet.latest().unwrap().unwrap().0.stage_state(), Some(StageState::Idle));
        beat.set_degraded(true);
        assert!(beat.tick(t0 + 300_000_000));
        assert_eq!(
            inlet.latest().unwrap().unwrap().0.stage_state(),
            Some(StageState::Degraded)
        );
        beat.send_stopping();
        assert_eq!(
            inlet.latest().unwrap().unwrap().0.stage_state(),
            Some(StageState::Stopping)
        );
    }

    #[test]
    fn the_deployed_iceoryx2_config_loads() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/iceoryx2.toml");
        let c = crate::ipc::load_iceoryx2_config(&path).unwrap();
        assert_eq!(c.global.root_path().to_string(), "/run/pipetrack/iceoryx2/");
        assert_eq!(c.defaults.publish_subscribe.max_subscribers, 3);
    }

    #[test]
    fn the_deployed_graph_matches_the_topic_specs() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/pipetrack.toml");
        let graph = load_graph(&path).unwrap();
        check_graph(&graph).unwrap();
        let mut broken = graph.clone();
        broken.get_mut("track").unwrap().publisher = "vision".into();
        assert!(check_graph(&broken).unwrap_err().contains("[graph.track]"));
    }
}
