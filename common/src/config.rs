//! Loading one stage's section of a TOML configuration file.
//!
//! Every stage has a config struct (serde, `deny_unknown_fields`, `default`)
//! that owns one section of the shared file, e.g. `[tracker]` or `[motion]`.
//! [`load_section`] reads the file and deserialises just that section;
//! [`section_from_str`] does the same from text (tests, embedded defaults).
//! Errors say which file, which section and, where the parser knows it, which
//! key was wrong.

use std::fmt;
use std::path::Path;

use serde::de::DeserializeOwned;

/// Why a configuration section could not be loaded.
#[derive(Debug)]
pub enum ConfigError {
    /// The file could not be read.
    Io { origin: String, error: std::io::Error },
    /// The file is not valid TOML.
    Syntax { origin: String, message: String },
    /// The section is absent (only from [`load_section`] / [`section_from_str`],
    /// not from the `_or_default` variants).
    MissingSection { origin: String, section: String },
    /// The section exists but does not fit the stage's struct: an unknown key,
    /// a wrong type, a value out of range.
    Section {
        origin: String,
        section: String,
        message: String,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigError::Io { origin, error } => write!(f, "config `{origin}`: cannot read: {error}"),
            ConfigError::Syntax { origin, message } => write!(f, "config `{origin}`: invalid TOML: {message}"),
            ConfigError::MissingSection { origin, section } => {
                write!(f, "config `{origin}`: no section [{section}]")
            }
            ConfigError::Section {
                origin,
                section,
                message,
            } => write!(f, "config `{origin}`, section [{section}]: {message}"),
        }
    }
}

impl std::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ConfigError::Io { error, .. } => Some(error),
            _ => None,
        }
    }
}

/// A value that parsed but that a stage cannot work with.
#[derive(Clone, Debug, PartialEq)]
pub struct InvalidConfig {
    /// The offending key, as `section.key`.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

impl InvalidConfig {
    /// An error about `field` (`section.key`) with `reason`.
    pub fn new(field: &'static str, reason: impl Into<String>) -> Self {
        InvalidConfig {
            field,
            reason: reason.into(),
        }
    }
}

impl fmt::Display for InvalidConfig {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid config `{}`: {}", self.field, self.reason)
    }
}

impl std::error::Error for InvalidConfig {}

/// Reads the TOML file at `path` and deserialises its section `section` into `T`.
///
/// `section` may be dotted (`"motion.mixer"`) to reach a nested table.
/// Errors: [`ConfigError::Io`] if the file cannot be read,
/// [`ConfigError::Syntax`] if it is not TOML, [`ConfigError::MissingSection`]
/// if the section is absent, [`ConfigError::Section`] if it does not fit `T`.
pub fn load_section<T: DeserializeOwned>(path: &Path, section: &str) -> Result<T, ConfigError> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Io {
        origin: origin.clone(),
        error,
    })?;
    section_from_str(&text, section, &origin)
}

/// Like [`load_section`], but an absent section (or an absent file) gives
/// `T::default()`. A present section that does not fit is still an error.
pub fn load_section_or_default<T: DeserializeOwned + Default>(path: &Path, section: &str) -> Result<T, ConfigError> {
    match load_section(path, section) {
        Err(ConfigError::MissingSection { .. }) => Ok(T::default()),
        Err(ConfigError::Io { error, .. }) if error.kind() == std::io::ErrorKind::NotFound => Ok(T::default()),
        other => other,
    }
}

/// Deserialises section `section` of the TOML document `text` into `T`;
/// `origin` names the text in error messages (a file name, "test").
///
/// Same rules and errors as [`load_section`], without the I/O.
pub fn section_from_str<T: DeserializeOwned>(text: &str, section: &str, origin: &str) -> Result<T, ConfigError> {
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| ConfigError::Syntax {
        origin: origin.to_string(),
        message: one_line(e.message()),
    })?;
    let mut value = toml::Value::Table(table);
    for part in section.split('.') {
        let next = match value {
            toml::Value::Table(mut t) => t.remove(part),
            _ => None,
        };
        value = next.ok_or_else(|| ConfigError::MissingSection {
            origin: origin.to_string(),
            section: section.to_string(),
        })?;
    }
    value.try_into().map_err(|e: toml::de::Error| ConfigError::Section {
        origin: origin.to_string(),
        section: section.to_string(),
        message: one_line(e.message()),
    })
}

/// Like [`section_from_str`], but an absent section gives `T::default()`.
pub fn section_from_str_or_default<T: DeserializeOwned + Default>(
    text: &str,
    section: &str,
    origin: &str,
) -> Result<T, ConfigError> {
    match section_from_str(text, section, origin) {
        Err(ConfigError::MissingSection { .. }) => Ok(T::default()),
        other => other,
    }
}

fn one_line(s: &str) -> String {
    s.trim().replace('\n', " ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Inner {
        gain: f64,
    }
    impl Default for Inner {
        fn default() -> Self {
            Inner { gain: 1.0 }
        }
    }

    #[derive(Debug, Default, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct Stage {
        rate: u32,
        inner: Inner,
    }

    #[test]
    fn reads_a_section_with_defaults_for_missing_keys() {
        let s: Stage = section_from_str("[stage]\nrate = 7\n[other]\nx = 1\n", "stage", "t").unwrap();
        assert_eq!(
            s,
            Stage {
                rate: 7,
                inner: Inner { gain: 1.0 }
            }
        );
        let g: Inner = section_from_str("[stage.inner]\ngain = 2.5\n", "stage.inner", "t").unwrap();
        assert_eq!(g.gain, 2.5);
    }

    #[test]
    fn unknown_keys_are_rejected_by_name() {
        let e = section_from_str::<Stage>("[stage]\nrat = 7\n", "stage", "cfg.toml").unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("cfg.toml") && msg.contains("[stage]") && msg.contains("rat"),
            "{msg}"
        );
        let e = section_from_str::<Stage>("[stage.inner]\ngainz = 7\n", "stage", "cfg.toml").unwrap_err();
        assert!(e.to_string().contains("gainz"), "{e}");
    }

    #[test]
    fn wrong_types_and_syntax_are_reported() {
        let e = section_from_str::<Stage>("[stage]\nrate = \"fast\"\n", "stage", "c").unwrap_err();
        assert!(matches!(e, ConfigError::Section { .. }), "{e}");
        let e = section_from_str::<Stage>("[stage\nrate = 1\n", "stage", "c").unwrap_err();
        assert!(matches!(e, ConfigError::Syntax { .. }), "{e}");
    }

    #[test]
    fn missing_section_is_an_error_or_the_default() {
        let e = section_from_str::<Stage>("[other]\n", "stage", "c").unwrap_err();
        assert!(matches!(e, ConfigError::MissingSection { .. }));
        assert_eq!(e.to_string(), "config `c`: no section [stage]");
        let s: Stage = section_from_str_or_default("[other]\n", "stage", "c").unwrap();
        assert_eq!(s, Stage::default());
    }

    #[test]
    fn loads_from_a_file() {
        let dir = std::env::temp_dir().join(format!("pipetrack-config-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.toml");
        std::fs::write(&path, "[stage]\nrate = 3\n").unwrap();
        let s: Stage = load_section(&path, "stage").unwrap();
        assert_eq!(s.rate, 3);
        let missing = dir.join("absent.toml");
        assert!(matches!(
            load_section::<Stage>(&missing, "stage"),
            Err(ConfigError::Io { .. })
        ));
        assert_eq!(
            load_section_or_default::<Stage>(&missing, "stage").unwrap(),
            Stage::default()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
