//! Messages known only by their definition: a `.msg` schema (as rosbag2 and MCAP embed it,
//! the main definition followed by `MSG: pkg/Type` blocks) parsed into fields, and a CDR
//! payload decoded against it into a tree of [`Value`]s. This is how the stimulus node reads
//! audio message types it has no Rust mirror for, whichever package variant a bag carries.
//!
//! CDR (XCDR1, little or big endian per the 4-byte encapsulation header): primitives aligned to
//! their size from the start of the body, strings as `u32` length (with the NUL) and bytes,
//! sequences as a `u32` count and the elements, fixed arrays without a count.

use std::collections::HashMap;

/// Most elements of a type with no data (no bytes in the payload) in one sequence or array.
const MAX_EMPTY_ELEMENTS: usize = 1024;

/// A decoding or schema error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynamicError {
    /// The schema names a type it does not define.
    #[error("the schema does not define `{0}`")]
    UnknownType(String),
    /// A field line that is not `type name`.
    #[error("bad field line in the schema of `{ty}`: {line:?}")]
    BadField {
        /// The message type.
        ty: String,
        /// The line.
        line: String,
    },
    /// The payload ends early or is malformed.
    #[error("payload of `{ty}` is malformed at byte {at}: {why}")]
    Payload {
        /// The message type.
        ty: String,
        /// Byte offset.
        at: usize,
        /// What went wrong.
        why: &'static str,
    },
}

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// Any unsigned integer or bool.
    UInt(u64),
    /// Any signed integer.
    Int(i64),
    /// float32 or float64.
    Float(f64),
    /// A string.
    Str(String),
    /// A message: its fields in order.
    Struct(Vec<(String, Value)>),
    /// A sequence or array of bytes (uint8, byte, char).
    Bytes(Vec<u8>),
    /// Any other sequence or array.
    List(Vec<Value>),
}

impl Value {
    /// The field `name` of a message.
    pub fn field(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Struct(f) => f.iter().find(|(n, _)| n == name).map(|(_, v)| v),
            _ => None,
        }
    }

    /// The value at a dotted path (`audio.info.rate`).
    pub fn path(&self, path: &str) -> Option<&Value> {
        path.split('.').try_fold(self, |v, name| v.field(name))
    }

    /// As a number.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::UInt(u) => Some(*u as f64),
            Value::Int(i) => Some(*i as f64),
            Value::Float(f) => Some(*f),
            _ => None,
        }
    }

    /// As text.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    ty: String,
    /// None: scalar; Some(None): unbounded or bounded sequence; Some(Some(n)): fixed array.
    array: Option<Option<usize>>,
}

/// A parsed schema: every message type it defines, by full name (`pkg/msg/Type`).
#[derive(Debug, Clone)]
pub struct Schema {
    root: String,
    types: HashMap<String, Vec<Field>>,
}

const PRIMITIVES: [&str; 16] = [
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32",
    "float64", "string", "wstring", "time",
];

fn full_name(ty: &str, package: &str) -> String {
    match ty.split('/').collect::<Vec<_>>().as_slice() {
        [name] if *name == "Header" => "std_msgs/msg/Header".into(),
        [name] => format!("{package}/msg/{name}"),
        [pkg, name] => format!("{pkg}/msg/{name}"),
        _ => ty.to_string(),
    }
}

impl Schema {
    /// Parses the definition of `root` (`pkg/msg/Type` or `pkg/Type`): its own fields first,
    /// then blocks separated by a line of `=` and headed `MSG: pkg/Type`.
    pub fn parse(root: &str, text: &str) -> Result<Self, DynamicError> {
        let root = full_name(root, "");
        let mut types = HashMap::new();
        let mut current = root.clone();
        let mut fields = Vec::new();
        for raw in text.lines() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.starts_with("===") {
                continue;
            }
            if let Some(name) = line.strip_prefix("MSG:") {
                types.insert(std::mem::replace(&mut current, full_name(name.trim(), "")), std::mem::take(&mut fields));
                continue;
            }
            if line.is_empty() {
                continue;
            }
            let mut parts = line.split_whitespace();
            let (Some(ty), Some(name)) = (parts.next(), parts.next()) else {
                return Err(DynamicError::BadField { ty: current.clone(), line: line.into() });
            };
            // Constants (`uint8 X=1`) and defaults after the name carry no data.
            if name.contains('=') || parts.next().is_some_and(|p| p.starts_with('=')) {
                continue;
            }
            let (base, array) = match ty.split_once('[') {
                Some((b, rest)) => {
                    let inside = rest.trim_end_matches(']');
                    let fixed = if inside.is_empty() || inside.starts_with("<=") { None } else { inside.parse().ok() };
                    (b, Some(fixed))
                }
                None => (ty, None),
            };
            let base = base.split("<=").next().unwrap_or(base);
            let package = current.split('/').next().unwrap_or("");
            let ty = if PRIMITIVES.contains(&base) { base.to_string() } else { full_name(base, package) };
            fields.push(Field { name: name.to_string(), ty, array });
        }
        types.insert(current, fields);
        // The standard types a schema may leave out.
        types.entry("builtin_interfaces/msg/Time".into()).or_insert_with(|| {
            vec![
                Field { name: "sec".into(), ty: "int32".into(), array: None },
                Field { name: "nanosec".into(), ty: "uint32".into(), array: None },
            ]
        });
        types.entry("std_msgs/msg/Header".into()).or_insert_with(|| {
            vec![
                Field { name: "stamp".into(), ty: "builtin_interfaces/msg/Time".into(), array: None },
                Field { name: "frame_id".into(), ty: "string".into(), array: None },
            ]
        });
        Ok(Self { root, types })
    }

    /// Whether the root message (or a type it uses) has a field named `name`.
    pub fn has_field(&self, name: &str) -> bool {
        self.types.values().flatten().any(|f| f.name == name)
    }

    /// Decodes one CDR payload (with its encapsulation header).
    pub fn decode(&self, payload: &[u8]) -> Result<Value, DynamicError> {
        let err = |at, why| DynamicError::Payload { ty: self.root.clone(), at, why };
        if payload.len() < 4 {
            return Err(err(0, "shorter than the encapsulation header"));
        }
        let little = match payload[1] {
            0 | 2 => false,
            1 | 3 => true,
            _ => return Err(err(1, "unknown encapsulation")),
        };
        let mut r = Reader { b: &payload[4..], at: 0, little, ty: &self.root };
        self.read_struct(&self.root, &mut r, 0)
    }

    fn read_struct(&self, ty: &str, r: &mut Reader, depth: usize) -> Result<Value, DynamicError> {
        if depth > 32 {
            return Err(r.fail("nested too deeply"));
        }
        let fields = self.types.get(ty).ok_or_else(|| DynamicError::UnknownType(ty.to_string()))?;
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let v = match f.array {
                None => self.read_one(&f.ty, r, depth)?,
                Some(fixed) => {
                    let n = match fixed {
                        Some(n) => n,
                        None => r.u32()? as usize,
                    };
                    if n > r.b.len().saturating_sub(r.at) && f.ty != "string" && !self.types.contains_key(&f.ty) {
                        return Err(r.fail("sequence longer than the payload"));
                    }
                    if matches!(f.ty.as_str(), "uint8" | "byte" | "char") {
                        Value::Bytes(r.take(n)?.to_vec())
                    } else {
                        let mut list = Vec::with_capacity(n.min(1 << 20));
                        for k in 0..n {
                            let at = r.at;
                            list.push(self.read_one(&f.ty, r, depth)?);
                            // Elements of a type that occupies no bytes (a message without
                            // fields) cost work but no payload: a count of 2^32 from four
                            // bytes would loop for minutes and fill memory.
                            if k == 0 && r.at == at && n > MAX_EMPTY_ELEMENTS {
                                return Err(r.fail("sequence of more than 1024 elements of a type with no data"));
                            }
                        }
                        Value::List(list)
                    }
                }
            };
            out.push((f.name.clone(), v));
        }
        Ok(Value::Struct(out))
    }

    fn read_one(&self, ty: &str, r: &mut Reader, depth: usize) -> Result<Value, DynamicError> {
        Ok(match ty {
            "bool" | "byte" | "char" | "uint8" => Value::UInt(u64::from(r.take(1)?[0])),
            "int8" => Value::Int(i64::from(r.take(1)?[0] as i8)),
            "uint16" => Value::UInt(u64::from(u16::from_le_bytes(r.prim::<2>()?))),
            "int16" => Value::Int(i64::from(i16::from_le_bytes(r.prim::<2>()?))),
            "uint32" => Value::UInt(u64::from(r.u32()?)),
            "int32" => Value::Int(i64::from(i32::from_le_bytes(r.prim::<4>()?))),
            "uint64" => Value::UInt(u64::from_le_bytes(r.prim::<8>()?)),
            "int64" => Value::Int(i64::from_le_bytes(r.prim::<8>()?)),
            "float32" => Value::Float(f64::from(f32::from_le_bytes(r.prim::<4>()?))),
            "float64" => Value::Float(f64::from_le_bytes(r.prim::<8>()?)),
            "string" => {
                let n = r.u32()? as usize;
                let bytes = r.take(n)?;
                Value::Str(String::from_utf8_lossy(bytes.strip_suffix(&[0]).unwrap_or(bytes)).into_owned())
            }
            other => self.read_struct(other, r, depth + 1)?,
        })
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
    little: bool,
    ty: &'a str,
}

impl<'a> Reader<'a> {
    fn fail(&self, why: &'static str) -> DynamicError {
        DynamicError::Payload { ty: self.ty.to_string(), at: self.at + 4, why }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], DynamicError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len()).ok_or_else(|| self.fail("ends early"))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }

    /// `N` bytes aligned to `N`, in little-endian order.
    fn prim<const N: usize>(&mut self) -> Result<[u8; N], DynamicError> {
        self.at = self.at.div_ceil(N) * N;
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N)?);
        if !self.little {
            out.reverse();
        }
        Ok(out)
    }

    fn u32(&mut self) -> Result<u32, DynamicError> {
        Ok(u32::from_le_bytes(self.prim::<4>()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::example::Example;
    use crate::msg::StapesMotion;

    const STAPES: &str = "std_msgs/Header header\nuint32 stream_id\nuint64 first_sample_index\nfloat64 sample_rate\n\
        uint8 DISPLACEMENT=0\nuint8 quantity\nbool end_of_stream\nfloat64[] samples\n";

    #[test]
    fn decodes_what_the_serde_mirror_encodes() {
        let m = StapesMotion::example();
        let bytes = crate::cdr::encode(&m).unwrap();
        let v = Schema::parse("corti_msgs/msg/StapesMotion", STAPES).unwrap().decode(&bytes).unwrap();
        assert_eq!(v.path("header.frame_id").and_then(Value::as_str), Some(m.header.frame_id.as_str()));
        assert_eq!(v.path("first_sample_index").and_then(Value::as_f64), Some(m.first_sample_index as f64));
        assert_eq!(v.path("sample_rate").and_then(Value::as_f64), Some(m.sample_rate));
        let Some(Value::List(s)) = v.field("samples") else { panic!("{v:?}") };
        assert_eq!(s.iter().filter_map(Value::as_f64).collect::<Vec<_>>(), m.samples);
        // Truncated payloads are errors.
        for cut in [3, 10, bytes.len() - 1] {
            assert!(Schema::parse("corti_msgs/StapesMotion", STAPES).unwrap().decode(&bytes[..cut]).is_err());
        }
    }

    /// A count from four bytes cannot buy unbounded work: sequences and fixed arrays of a type
    /// with no data are refused past 1024 elements, at once; every other element costs bytes.
    #[test]
    fn elements_without_data_are_capped() {
        let empty = "pkg/Empty[] items\n================\nMSG: pkg/Empty\n";
        let nested = "pkg/Outer[] items\n===\nMSG: pkg/Outer\npkg/Empty[3] none\n===\nMSG: pkg/Empty\n";
        let fixed = "pkg/Empty[4000000000] items\n===\nMSG: pkg/Empty\n";
        let strings = "string[] items\n";
        let count = |n: u32| [&[0u8, 1, 0, 0][..], &n.to_le_bytes()].concat();
        for (schema, payload) in
            [(empty, count(u32::MAX)), (nested, count(u32::MAX)), (fixed, vec![0, 1, 0, 0]), (empty, count(1025))]
        {
            let e = Schema::parse("pkg/Root", schema).unwrap().decode(&payload).unwrap_err();
            assert!(e.to_string().contains("type with no data"), "{e}");
        }
        // Strings cost at least their 4-byte length: a huge count simply ends early.
        let e = Schema::parse("pkg/Root", strings).unwrap().decode(&count(u32::MAX)).unwrap_err();
        assert!(e.to_string().contains("ends early"), "{e}");
        // Up to the cap, empty elements decode.
        let v = Schema::parse("pkg/Root", empty).unwrap().decode(&count(1024)).unwrap();
        assert!(matches!(v.field("items"), Some(Value::List(l)) if l.len() == 1024));
    }
}
