//! Reading the project's TOML files (experiments, optimisation problems): the file read once,
//! hashed for provenance, parsed into a `toml::Table`, and typed accessors whose errors name the
//! key. The tables are walked by hand rather than through serde derive because serde's untagged
//! enums (number *or* table) lose the key name in their errors.

use std::path::Path;

use crate::error::{Error, Result};
use crate::io::sha256_hex;

/// Reads `path` as a TOML table, with the SHA-256 of its bytes.
///
/// # Errors
/// [`Error::Io`] when unreadable; [`Error::Config`] for invalid UTF-8 or TOML syntax.
pub(crate) fn read_table(path: &Path) -> Result<(toml::Table, String)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, &e))?;
    let sha = sha256_hex(&bytes);
    let text =
        String::from_utf8(bytes).map_err(|_| cfg(path, "(file)", "the file is not valid UTF-8"))?;
    let table = text
        .parse()
        .map_err(|e: toml::de::Error| cfg(path, "(syntax)", e.to_string()))?;
    Ok((table, sha))
}

/// An [`Error::Config`] for `key` of the file at `path`.
pub(crate) fn cfg(path: &Path, key: impl Into<String>, message: impl Into<String>) -> Error {
    Error::Config {
        path: path.to_path_buf(),
        key: key.into(),
        message: message.into(),
    }
}

/// A number (integer or float) at `key`.
pub(crate) fn number(path: &Path, key: &str, v: &toml::Value) -> Result<f64> {
    match v {
        toml::Value::Float(f) => Ok(*f),
        toml::Value::Integer(i) => Ok(*i as f64),
        other => Err(cfg(
            path,
            key,
            format!("expected a number, found {}", other.type_str()),
        )),
    }
}

/// A string at `key`.
pub(crate) fn string<'a>(path: &Path, key: &str, v: &'a toml::Value) -> Result<&'a str> {
    v.as_str().ok_or_else(|| {
        cfg(
            path,
            key,
            format!("expected a string, found {}", v.type_str()),
        )
    })
}

/// A boolean at `key`.
pub(crate) fn boolean(path: &Path, key: &str, v: &toml::Value) -> Result<bool> {
    v.as_bool().ok_or_else(|| {
        cfg(
            path,
            key,
            format!("expected true or false, found {}", v.type_str()),
        )
    })
}

/// Checks that `table` holds only `allowed` keys.
pub(crate) fn only_keys(
    path: &Path,
    prefix: &str,
    table: &toml::Table,
    allowed: &[&str],
) -> Result<()> {
    for k in table.keys() {
        if !allowed.contains(&k.as_str()) {
            return Err(cfg(
                path,
                format!("{prefix}{k}"),
                format!("unknown key (expected one of: {})", allowed.join(", ")),
            ));
        }
    }
    Ok(())
}
