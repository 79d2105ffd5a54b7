//! ROS 2 parameters: YAML files in the ROS layout and `-p` overrides, merged in order and read
//! into a node's typed, validated struct.
//!
//! ```yaml
//! /**:                       # every node
//!   ros__parameters:
//!     use_sim_time: false
//! cochlea:                   # this node (also `/ns/cochlea` or `/**/cochlea`)
//!   ros__parameters:
//!     segments: 700
//! ```
//!
//! Files apply in command-line order, each with its wildcard entries before the node's own;
//! `-p name:=value` comes last. So the rightmost setting wins, and a node's key beats `/**`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::de::DeserializeOwned;
use serde_yaml_ng::Value;

use crate::args::RosArgs;

/// Merged parameters, by dotted name.
pub type ParamMap = BTreeMap<String, Value>;

/// Why parameters could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ParamsError {
    /// The file could not be read (missing, not a regular file, over 16 MiB, not text).
    #[error("parameter file: {0}")]
    Read(#[from] corti_io::file::FileError),
    /// The file is not YAML in the ROS layout.
    #[error("parameter file {path}: {message}")]
    Layout {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A `-p` value is not YAML.
    #[error("-p {name}:={value}: {message}")]
    Override {
        /// Parameter.
        name: String,
        /// Value text.
        value: String,
        /// Why.
        message: String,
    },
    /// The merged set does not fit the node (unknown key, wrong type).
    #[error("parameters of `{node}`: {message}")]
    Typed {
        /// The node.
        node: String,
        /// serde's message (names the key).
        message: String,
    },
    /// A value outside its bound.
    #[error("parameter `{name}` = {value} is out of range: it must be {bound}")]
    OutOfRange {
        /// Parameter.
        name: &'static str,
        /// Its value, as text.
        value: String,
        /// The bound.
        bound: &'static str,
    },
}

fn flatten(prefix: &str, v: &Value, out: &mut ParamMap) {
    match v {
        Value::Mapping(m) => {
            for (k, v) in m {
                let key = match k.as_str() {
                    Some(s) => s.to_string(),
                    None => format!("{k:?}"),
                };
                let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
                flatten(&name, v, out);
            }
        }
        other => {
            out.insert(prefix.to_string(), other.clone());
        }
    }
}

/// Does a top-level key of a parameter file select this node?
fn selects(key: &str, node: &str, namespace: &str) -> Option<bool> {
    let fq = if namespace == "/" { format!("/{node}") } else { format!("{namespace}/{node}") };
    match key {
        "/**" | "**" => Some(false),
        k if k == node || k == fq || k == fq.trim_start_matches('/') || k == format!("/**/{node}") => Some(true),
        _ => None,
    }
}

/// Loads one file's entries for the node, wildcard entries first.
pub fn load_file(path: &Path, node: &str, namespace: &str, out: &mut ParamMap) -> Result<(), ParamsError> {
    let shown = path.display().to_string();
    let text = corti_io::file::read_text(path)?;
    load_text(&text, &shown, node, namespace, out)
}

/// Loads the entries of a parameter file's text (`shown` names it in errors).
pub fn load_text(text: &str, shown: &str, node: &str, namespace: &str, out: &mut ParamMap) -> Result<(), ParamsError> {
    let shown = shown.to_string();
    let doc: Value = serde_yaml_ng::from_str(text)
        .map_err(|e| ParamsError::Layout { path: shown.clone(), message: e.to_string() })?;
    let Value::Mapping(top) = doc else {
        return Err(ParamsError::Layout { path: shown, message: "expected `<node>: ros__parameters: {...}`".into() });
    };
    let mut wildcard = Vec::new();
    let mut specific = Vec::new();
    for (k, v) in &top {
        let Some(key) = k.as_str() else { continue };
        let Some(is_specific) = selects(key, node, namespace) else { continue };
        let params = v.get("ros__parameters").ok_or_else(|| ParamsError::Layout {
            path: shown.clone(),
            message: format!("`{key}` has no `ros__parameters`"),
        })?;
        if is_specific {
            specific.push(params);
        } else {
            wildcard.push(params);
        }
    }
    for p in wildcard.into_iter().chain(specific) {
        flatten("", p, out);
    }
    Ok(())
}

/// The embedded defaults of the three nodes (`params/corti.yaml`).
pub const DEFAULTS: &str = include_str!("../../params/corti.yaml");

/// Merges every file and `-p` override of `ros` for `node` in `namespace`.
pub fn collect(ros: &RosArgs, node: &str, namespace: &str) -> Result<ParamMap, ParamsError> {
    let mut out = ParamMap::new();
    for f in &ros.params_files {
        load_file(f, node, namespace, &mut out)?;
    }
    for (name, value) in &ros.params {
        let v: Value = serde_yaml_ng::from_str(value).map_err(|e| ParamsError::Override {
            name: name.clone(),
            value: value.clone(),
            message: e.to_string(),
        })?;
        out.insert(name.clone(), v);
    }
    Ok(out)
}

/// Reads the merged parameters into `T` (whose defaults fill what is missing; unknown keys
/// are errors).
pub fn typed<T: DeserializeOwned>(node: &str, map: &ParamMap) -> Result<T, ParamsError> {
    // One `key: value` line per parameter, so that serde's line number names the key.
    let mut text = String::new();
    let mut keys = Vec::with_capacity(map.len());
    for (k, v) in map {
        // JSON is YAML on one line, whatever the value; but JSON writes NaN and infinities as
        // null ("invalid type: unit value"), so those keep their YAML spelling and reach the
        // range checks as numbers.
        let yaml_special = v.as_f64().filter(|x| !x.is_finite()).map(|x| {
            if x.is_nan() {
                ".nan".to_string()
            } else if x > 0.0 {
                ".inf".to_string()
            } else {
                "-.inf".to_string()
            }
        });
        let value = match yaml_special {
            Some(s) => Ok(s),
            None => serde_json::to_string(v),
        };
        let (key, value) = match (serde_json::to_string(k), value) {
            (Ok(a), Ok(b)) => (a, b),
            _ => return Err(ParamsError::Typed { node: node.into(), message: format!("`{k}`: not representable") }),
        };
        text.push_str(&format!("{key}: {value}\n"));
        keys.push(k.clone());
    }
    if text.is_empty() {
        text.push_str("{}");
    }
    serde_yaml_ng::from_str(&text).map_err(|e| {
        let key = e.location().and_then(|l| keys.get(l.line().saturating_sub(1)));
        let message = match key {
            Some(k) if !e.to_string().contains(k.as_str()) => format!("`{k}`: {e}"),
            _ => e.to_string(),
        };
        ParamsError::Typed { node: node.into(), message }
    })
}

/// `Err(OutOfRange)` unless `ok`.
pub fn check(
    name: &'static str,
    value: impl std::fmt::Display,
    ok: bool,
    bound: &'static str,
) -> Result<(), ParamsError> {
    if ok {
        Ok(())
    } else {
        Err(ParamsError::OutOfRange { name, value: value.to_string(), bound })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize, PartialEq)]
    #[serde(deny_unknown_fields, default)]
    struct P {
        use_sim_time: bool,
        segments: usize,
        window_s: f64,
    }
    impl Default for P {
        fn default() -> Self {
            Self { use_sim_time: false, segments: 700, window_s: 0.01 }
        }
    }

    #[test]
    fn files_and_overrides_merge_rightmost_wins_node_beats_wildcard() {
        let dir = std::env::temp_dir().join(format!("corti-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = dir.join("a.yaml");
        std::fs::write(&a, "cochlea:\n  ros__parameters:\n    segments: 900\n/**:\n  ros__parameters:\n    segments: 100\n    use_sim_time: true\nreadout:\n  ros__parameters:\n    window_s: 0.5\n").unwrap();
        let b = dir.join("b.yaml");
        std::fs::write(&b, "/left/cochlea:\n  ros__parameters:\n    window_s: 0.02\n").unwrap();
        let ros = RosArgs { params_files: vec![a.clone(), b.clone()], ..Default::default() };
        let p: P = typed("cochlea", &collect(&ros, "cochlea", "/left").unwrap()).unwrap();
        assert_eq!(p, P { use_sim_time: true, segments: 900, window_s: 0.02 });
        let ros = RosArgs {
            params_files: vec![a.clone()],
            params: vec![("segments".into(), "800".into())],
            ..Default::default()
        };
        let p: P = typed("cochlea", &collect(&ros, "cochlea", "/").unwrap()).unwrap();
        assert_eq!(p.segments, 800);
        // Unknown keys and wrong types name the key.
        let ros = RosArgs { params: vec![("segmnets".into(), "1".into())], ..Default::default() };
        let e = typed::<P>("cochlea", &collect(&ros, "cochlea", "/").unwrap()).unwrap_err().to_string();
        assert!(e.contains("segmnets"), "{e}");
        let ros = RosArgs { params: vec![("segments".into(), "many".into())], ..Default::default() };
        let e = typed::<P>("cochlea", &collect(&ros, "cochlea", "/").unwrap()).unwrap_err().to_string();
        assert!(e.contains("segments"), "{e}");
        // NaN and infinities arrive as numbers (for the range checks to name), not as null.
        for (text, nan) in [(".nan", true), (".inf", false), ("-.inf", false)] {
            let ros = RosArgs { params: vec![("window_s".into(), text.into())], ..Default::default() };
            let p: P = typed("cochlea", &collect(&ros, "cochlea", "/").unwrap()).unwrap();
            assert!(if nan { p.window_s.is_nan() } else { p.window_s.is_infinite() }, "{text}: {p:?}");
        }
        // Missing and malformed files name the file.
        let ros = RosArgs { params_files: vec![dir.join("missing.yaml")], ..Default::default() };
        assert!(collect(&ros, "cochlea", "/").unwrap_err().to_string().contains("missing.yaml"));
        let bad = dir.join("bad.yaml");
        std::fs::write(&bad, "cochlea: [1, 2\n").unwrap();
        let ros = RosArgs { params_files: vec![bad], ..Default::default() };
        assert!(collect(&ros, "cochlea", "/").unwrap_err().to_string().contains("bad.yaml"));
    }
}
