//! The ROS 2 command-line conventions that `ros2 run` and `ros2 launch` pass to a node:
//!
//! ```text
//! NODE [own args] --ros-args -r __node:=NAME -r __ns:=/NS -r from:=to -p name:=value
//!      --params-file FILE [--log-level LEVEL] [--] [own args] [--ros-args ...]
//! ```
//!
//! Several `--ros-args` blocks may appear; a block ends at `--` or at the end. Later settings
//! win over earlier ones. A remap can be limited to one node with a `node:` prefix
//! (`stimulus:stapes_motion:=/left/stapes_motion`).

use std::path::PathBuf;

/// A malformed `--ros-args` block.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArgsError {
    /// A flag without its value.
    #[error("--ros-args: `{0}` needs a value")]
    MissingValue(String),
    /// A remap or parameter without `:=`.
    #[error("--ros-args: `{flag} {value}` must have the form name:=value")]
    NoAssignment {
        /// `-r` or `-p`.
        flag: String,
        /// What was given.
        value: String,
    },
    /// A flag ROS 2 does not define (or this suite does not support).
    #[error("--ros-args: unknown argument `{0}`")]
    Unknown(String),
    /// A bad node name or namespace.
    #[error("--ros-args: {0}")]
    BadName(String),
}

/// What the `--ros-args` blocks said.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-r __node:=NAME`.
    pub node_name: Option<String>,
    /// `-r __ns:=/NS`.
    pub namespace: Option<String>,
    /// `-r [node:]from:=to`, in order.
    pub remaps: Vec<Remap>,
    /// `-p name:=value` (value as YAML text), in order.
    pub params: Vec<(String, String)>,
    /// `--params-file FILE`, in order.
    pub params_files: Vec<PathBuf>,
    /// `--log-level LEVEL` (the last one).
    pub log_level: Option<String>,
    /// `--enclave NAME` (the last one): the DDS-Security enclave ([`crate::security`]).
    pub enclave: Option<String>,
}

/// One remapping rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Only for this node, if given.
    pub node: Option<String>,
    /// Name to replace (as written).
    pub from: String,
    /// Its replacement (as written).
    pub to: String,
}

fn assignment(flag: &str, value: &str) -> Result<(String, String), ArgsError> {
    value
        .split_once(":=")
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .ok_or_else(|| ArgsError::NoAssignment { flag: flag.into(), value: value.into() })
}

/// Splits `argv` (without the program name) into the node's own arguments and the ROS ones.
pub fn parse<I: IntoIterator<Item = String>>(argv: I) -> Result<(Vec<String>, RosArgs), ArgsError> {
    let mut own = Vec::new();
    let mut ros = RosArgs::default();
    let mut it = argv.into_iter();
    let mut in_ros = false;
    while let Some(arg) = it.next() {
        if arg == "--ros-args" {
            in_ros = true;
            continue;
        }
        if !in_ros {
            own.push(arg);
            continue;
        }
        let mut value = |flag: &str| it.next().ok_or_else(|| ArgsError::MissingValue(flag.into()));
        match arg.as_str() {
            "--" => in_ros = false,
            "-r" | "--remap" => {
                let v = value(&arg)?;
                let (from, to) = assignment(&arg, &v)?;
                match from.as_str() {
                    "__node" | "__name" => ros.node_name = Some(check_base(&to)?),
                    "__ns" => ros.namespace = Some(normalise_namespace(&to)?),
                    _ => {
                        // `node:from` limits the rule to one node (but `/x` and `~/x` have no prefix).
                        let (node, from) = match from.split_once(':') {
                            Some((n, f)) if !n.is_empty() && !n.contains('/') => (Some(n.to_string()), f.to_string()),
                            _ => (None, from),
                        };
                        ros.remaps.push(Remap { node, from, to });
                    }
                }
            }
            "-p" | "--param" => {
                let v = value(&arg)?;
                ros.params.push(assignment(&arg, &v)?);
            }
            "--params-file" => ros.params_files.push(PathBuf::from(value(&arg)?)),
            "--log-level" => ros.log_level = Some(value(&arg)?),
            "-e" | "--enclave" => ros.enclave = Some(value(&arg)?),
            "--disable-rosout-logs"
            | "--enable-rosout-logs"
            | "--disable-stdout-logs"
            | "--enable-stdout-logs"
            | "--disable-external-lib-logs"
            | "--enable-external-lib-logs" => {}
            other => return Err(ArgsError::Unknown(other.to_string())),
        }
    }
    Ok((own, ros))
}

fn valid_token(t: &str) -> bool {
    !t.is_empty()
        && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        && !t.starts_with(|c: char| c.is_ascii_digit())
        && !t.contains("__")
}

fn check_base(name: &str) -> Result<String, ArgsError> {
    if valid_token(name) {
        Ok(name.to_string())
    } else {
        Err(ArgsError::BadName(format!(
            "node name `{name}`: letters, digits and single underscores, not starting with a digit"
        )))
    }
}

/// `/left`, `left` or `/` as an absolute namespace without a trailing slash (`/` for the root).
pub fn normalise_namespace(ns: &str) -> Result<String, ArgsError> {
    let trimmed = ns.trim_matches('/');
    if trimmed.is_empty() {
        return Ok("/".into());
    }
    if trimmed.split('/').all(valid_token) {
        Ok(format!("/{trimmed}"))
    } else {
        Err(ArgsError::BadName(format!("namespace `{ns}`")))
    }
}

/// Resolves a topic or service name for a node: absolute names stay, `~/x` goes under the
/// node, relative names under its namespace. Then the remapping rules apply (the last matching
/// one wins), their sides resolved the same way.
pub fn resolve(name: &str, namespace: &str, node: &str, remaps: &[Remap]) -> String {
    let base = |n: &str| -> String {
        let ns = if namespace == "/" { "" } else { namespace };
        if let Some(rest) = n.strip_prefix("~/") {
            format!("{ns}/{node}/{rest}")
        } else if n.starts_with('/') {
            n.to_string()
        } else {
            format!("{ns}/{n}")
        }
    };
    let resolved = base(name);
    remaps
        .iter()
        .rev()
        .find(|r| r.node.as_deref().is_none_or(|n| n == node) && base(&r.from) == resolved)
        .map_or(resolved, |r| base(&r.to))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn argv(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn blocks_remaps_params_and_files() {
        let (own, r) = parse(argv(
            "--verbose --ros-args -r __node:=left_cochlea -r __ns:=/left -p segments:=900 \
             --params-file a.yaml -- extra --ros-args -p segments:=800 -r stimulus:stapes_motion:=/x \
             -r cochlea/status:=status --params-file b.yaml --log-level debug",
        ))
        .unwrap();
        assert_eq!(own, vec!["--verbose", "extra"]);
        assert_eq!(r.node_name.as_deref(), Some("left_cochlea"));
        assert_eq!(r.namespace.as_deref(), Some("/left"));
        assert_eq!(r.params, vec![("segments".into(), "900".into()), ("segments".into(), "800".into())]);
        assert_eq!(r.params_files, vec![PathBuf::from("a.yaml"), PathBuf::from("b.yaml")]);
        assert_eq!(r.remaps[0], Remap { node: Some("stimulus".into()), from: "stapes_motion".into(), to: "/x".into() });
        assert_eq!(r.log_level.as_deref(), Some("debug"));
    }

    #[test]
    fn bad_blocks_are_named() {
        assert_eq!(parse(argv("--ros-args -p")).unwrap_err(), ArgsError::MissingValue("-p".into()));
        assert!(matches!(parse(argv("--ros-args -p segments=9")), Err(ArgsError::NoAssignment { .. })));
        assert_eq!(parse(argv("--ros-args --frobnicate")).unwrap_err(), ArgsError::Unknown("--frobnicate".into()));
        assert!(matches!(parse(argv("--ros-args -r __ns:=/a//b")), Err(ArgsError::BadName(_))));
        assert!(matches!(parse(argv("--ros-args -r __node:=9lives")), Err(ArgsError::BadName(_))));
    }

    #[test]
    fn names_resolve_and_remap() {
        let rules = vec![
            Remap { node: None, from: "cochlea/status".into(), to: "/shared/status".into() },
            Remap { node: Some("readout".into()), from: "characteristic_place".into(), to: "place".into() },
        ];
        assert_eq!(resolve("stapes_motion", "/left", "cochlea", &rules), "/left/stapes_motion");
        assert_eq!(resolve("stapes_motion", "/", "cochlea", &rules), "/stapes_motion");
        assert_eq!(resolve("~/debug", "/left", "cochlea", &rules), "/left/cochlea/debug");
        assert_eq!(resolve("/abs", "/left", "cochlea", &rules), "/abs");
        assert_eq!(resolve("cochlea/status", "/left", "cochlea", &rules), "/shared/status");
        assert_eq!(resolve("characteristic_place", "/left", "readout", &rules), "/left/place");
        assert_eq!(resolve("characteristic_place", "/left", "cochlea", &rules), "/left/characteristic_place");
        assert_eq!(normalise_namespace("left/").unwrap(), "/left");
    }
}
