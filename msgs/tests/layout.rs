//! The Rust mirrors against the `.msg` / `.srv` files: every field's name, type and position.
//!
//! The `.msg` side is parsed from the interface package; the Rust side is read off the serde
//! serialisation of each example value (the same walk that produces CDR), so a renamed,
//! retyped or reordered field on either side fails here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use corti_wire::example::Example;
use corti_wire::msg::*;
use corti_wire::srv::*;
use serde::ser::{self, Serialize};

/// What serde tells about a value's type.
#[derive(Debug, Clone, PartialEq)]
enum Shape {
    Prim(&'static str),
    Seq(Box<Shape>),
    Struct(&'static str, Vec<(&'static str, Shape)>),
}

#[derive(Debug)]
struct Unsupported(String);
impl std::fmt::Display for Unsupported {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for Unsupported {}
impl ser::Error for Unsupported {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Unsupported(msg.to_string())
    }
}

struct ShapeOf;
struct SeqShape(Option<Shape>);
struct StructShape(&'static str, Vec<(&'static str, Shape)>);

macro_rules! prim {
    ($($f:ident: $t:ty => $n:literal),*) => { $(fn $f(self, _: $t) -> Result<Shape, Unsupported> { Ok(Shape::Prim($n)) })* };
}
macro_rules! unsupported {
    ($($f:ident($($a:ty),*)),*) => {
        $(fn $f(self, $(_: $a),*) -> Result<Shape, Unsupported> { Err(Unsupported(stringify!($f).into())) })*
    };
}

impl ser::Serializer for ShapeOf {
    type Ok = Shape;
    type Error = Unsupported;
    type SerializeSeq = SeqShape;
    type SerializeTuple = ser::Impossible<Shape, Unsupported>;
    type SerializeTupleStruct = ser::Impossible<Shape, Unsupported>;
    type SerializeTupleVariant = ser::Impossible<Shape, Unsupported>;
    type SerializeMap = ser::Impossible<Shape, Unsupported>;
    type SerializeStruct = StructShape;
    type SerializeStructVariant = ser::Impossible<Shape, Unsupported>;
    prim!(serialize_bool: bool => "bool", serialize_i8: i8 => "int8", serialize_i16: i16 => "int16",
          serialize_i32: i32 => "int32", serialize_i64: i64 => "int64", serialize_u8: u8 => "uint8",
          serialize_u16: u16 => "uint16", serialize_u32: u32 => "uint32", serialize_u64: u64 => "uint64",
          serialize_f32: f32 => "float32", serialize_f64: f64 => "float64", serialize_char: char => "char",
          serialize_str: &str => "string");
    unsupported!(
        serialize_bytes(&[u8]),
        serialize_none(),
        serialize_unit(),
        serialize_unit_struct(&'static str),
        serialize_unit_variant(&'static str, u32, &'static str)
    );
    fn serialize_some<T: ?Sized + Serialize>(self, _: &T) -> Result<Shape, Unsupported> {
        Err(Unsupported("option".into()))
    }
    fn serialize_newtype_struct<T: ?Sized + Serialize>(self, _: &'static str, v: &T) -> Result<Shape, Unsupported> {
        v.serialize(ShapeOf)
    }
    fn serialize_newtype_variant<T: ?Sized + Serialize>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<Shape, Unsupported> {
        Err(Unsupported("enum".into()))
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<SeqShape, Unsupported> {
        Ok(SeqShape(None))
    }
    fn serialize_tuple(self, _: usize) -> Result<Self::SerializeTuple, Unsupported> {
        Err(Unsupported("tuple".into()))
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self::SerializeTupleStruct, Unsupported> {
        Err(Unsupported("tuple struct".into()))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, Unsupported> {
        Err(Unsupported("tuple variant".into()))
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self::SerializeMap, Unsupported> {
        Err(Unsupported("map".into()))
    }
    fn serialize_struct(self, name: &'static str, _: usize) -> Result<StructShape, Unsupported> {
        Ok(StructShape(name, Vec::new()))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, Unsupported> {
        Err(Unsupported("struct variant".into()))
    }
}

impl ser::SerializeSeq for SeqShape {
    type Ok = Shape;
    type Error = Unsupported;
    fn serialize_element<T: ?Sized + Serialize>(&mut self, v: &T) -> Result<(), Unsupported> {
        let s = v.serialize(ShapeOf)?;
        match &self.0 {
            Some(prev) if *prev != s => Err(Unsupported("mixed sequence".into())),
            _ => {
                self.0 = Some(s);
                Ok(())
            }
        }
    }
    fn end(self) -> Result<Shape, Unsupported> {
        self.0.map(|s| Shape::Seq(Box::new(s))).ok_or_else(|| Unsupported("empty sequence in an example".into()))
    }
}

impl ser::SerializeStruct for StructShape {
    type Ok = Shape;
    type Error = Unsupported;
    fn serialize_field<T: ?Sized + Serialize>(&mut self, key: &'static str, v: &T) -> Result<(), Unsupported> {
        self.1.push((key, v.serialize(ShapeOf)?));
        Ok(())
    }
    fn end(self) -> Result<Shape, Unsupported> {
        Ok(Shape::Struct(self.0, self.1))
    }
}

/// The `.msg` spelling of a shape (nested structs by their package-relative names).
fn msg_type(s: &Shape) -> String {
    match s {
        Shape::Prim(p) => (*p).to_string(),
        Shape::Seq(e) => format!("{}[]", msg_type(e)),
        Shape::Struct(name, _) => match *name {
            "Header" => "std_msgs/Header".into(),
            "Time" => "builtin_interfaces/Time".into(),
            other => other.to_string(),
        },
    }
}

fn rust_fields<T: Serialize + Example>() -> Vec<(String, String)> {
    match T::example().serialize(ShapeOf).unwrap() {
        Shape::Struct(_, fields) => fields.iter().map(|(n, s)| (n.to_string(), msg_type(s))).collect(),
        other => panic!("not a struct: {other:?}"),
    }
}

fn package() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("ros/corti_msgs")
}

/// `(name, type)` of each field, `(type, name, value)` of each constant.
type Parsed = (Vec<(String, String)>, Vec<(String, String, String)>);

/// Fields and constants of a `.msg` text (or one half of a `.srv`).
fn parse(text: &str) -> Parsed {
    let mut fields = Vec::new();
    let mut constants = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let (ty, rest) = line.split_once(char::is_whitespace).expect("type and name");
        let rest = rest.trim();
        if let Some((name, value)) = rest.split_once('=') {
            constants.push((ty.to_string(), name.trim().to_string(), value.trim().to_string()));
        } else {
            fields.push((rest.to_string(), ty.to_string()));
        }
    }
    (fields, constants)
}

fn msg(name: &str) -> Parsed {
    parse(&std::fs::read_to_string(package().join("msg").join(format!("{name}.msg"))).unwrap())
}

fn check<T: Serialize + Example>(name: &str, msg_fields: &[(String, String)]) {
    let rust = rust_fields::<T>();
    assert_eq!(rust, msg_fields, "{name}: Rust fields (left) differ from the interface file (right)");
}

#[test]
fn every_message_matches_its_msg_file() {
    check::<StapesMotion>("StapesMotion", &msg("StapesMotion").0);
    check::<StimulusSpec>("StimulusSpec", &msg("StimulusSpec").0);
    check::<CochleaGeometry>("CochleaGeometry", &msg("CochleaGeometry").0);
    check::<CochleaProfile>("CochleaProfile", &msg("CochleaProfile").0);
    check::<CochleaStatus>("CochleaStatus", &msg("CochleaStatus").0);
    check::<CharacteristicPlace>("CharacteristicPlace", &msg("CharacteristicPlace").0);
    check::<NeuralDrive>("NeuralDrive", &msg("NeuralDrive").0);
    check::<NeuralSpikes>("NeuralSpikes", &msg("NeuralSpikes").0);
    check::<OtoacousticEmission>("OtoacousticEmission", &msg("OtoacousticEmission").0);
    check::<DpoaeResult>("DpoaeResult", &msg("DpoaeResult").0);
    check::<StimulusStream>("StimulusStream", &msg("StimulusStream").0);
    // The standard types as ROS 2 defines them.
    let header =
        vec![("stamp".to_string(), "builtin_interfaces/Time".to_string()), ("frame_id".into(), "string".into())];
    check::<Header>("Header", &header);
    check::<Time>("Time", &[("sec".into(), "int32".into()), ("nanosec".into(), "uint32".into())]);
}

#[test]
fn the_service_matches_its_srv_file() {
    let text = std::fs::read_to_string(package().join("srv/PlayStimulus.srv")).unwrap();
    let (request, response) = text.split_once("\n---\n").expect("request --- response");
    check::<PlayStimulusRequest>("PlayStimulus request", &parse(request).0);
    check::<PlayStimulusResponse>("PlayStimulus response", &parse(response).0);
    check::<TriggerRequest>("Trigger request", &[("structure_needs_at_least_one_member".into(), "uint8".into())]);
    check::<TriggerResponse>(
        "Trigger response",
        &[("success".into(), "bool".into()), ("message".into(), "string".into())],
    );
}

#[test]
fn constants_match() {
    let want = |ty: &str, name: &str, v: u8| (ty.to_string(), name.to_string(), v.to_string());
    assert_eq!(
        msg("StapesMotion").1,
        vec![
            want("uint8", "DISPLACEMENT", StapesMotion::DISPLACEMENT),
            want("uint8", "VELOCITY", StapesMotion::VELOCITY),
            want("uint8", "ACCELERATION", StapesMotion::ACCELERATION),
        ]
    );
    assert_eq!(
        msg("StimulusSpec").1,
        vec![
            want("uint8", "SILENCE", StimulusSpec::SILENCE),
            want("uint8", "TONE", StimulusSpec::TONE),
            want("uint8", "TWO_TONE", StimulusSpec::TWO_TONE),
            want("uint8", "CLICK", StimulusSpec::CLICK),
            want("uint8", "CHIRP", StimulusSpec::CHIRP),
            want("uint8", "NOISE", StimulusSpec::NOISE),
            want("uint8", "WAV_FILE", StimulusSpec::WAV_FILE),
            want("uint8", "BAG", StimulusSpec::BAG),
            want("uint8", "DPOAE", StimulusSpec::DPOAE),
        ]
    );
    assert_eq!(
        msg("CochleaProfile").1,
        vec![
            want("uint8", "SNAPSHOT", CochleaProfile::SNAPSHOT),
            want("uint8", "PEAK_ABS", CochleaProfile::PEAK_ABS),
            want("uint8", "RMS", CochleaProfile::RMS),
        ]
    );
    assert_eq!(
        msg("NeuralSpikes").1,
        vec![
            want("uint8", "HSR", NeuralSpikes::HSR),
            want("uint8", "MSR", NeuralSpikes::MSR),
            want("uint8", "LSR", NeuralSpikes::LSR),
        ]
    );
}

/// The CMakeLists names every interface file, and package.xml declares what colcon needs.
#[test]
fn the_package_lists_every_interface() {
    let cmake = std::fs::read_to_string(package().join("CMakeLists.txt")).unwrap();
    let mut files: Vec<String> = std::fs::read_dir(package().join("msg"))
        .unwrap()
        .chain(std::fs::read_dir(package().join("srv")).unwrap())
        .map(|e| e.unwrap().path())
        .map(|p| {
            format!(
                "{}/{}",
                p.parent().unwrap().file_name().unwrap().to_str().unwrap(),
                p.file_name().unwrap().to_str().unwrap()
            )
        })
        .collect();
    files.sort();
    assert_eq!(files.len(), 12);
    for f in &files {
        assert!(cmake.contains(&format!("\"{f}\"")), "CMakeLists.txt does not list {f}");
    }
    assert!(cmake.contains("DEPENDENCIES builtin_interfaces std_msgs"));
    let xml = std::fs::read_to_string(package().join("package.xml")).unwrap();
    for needed in [
        "<package format=\"3\">",
        "<name>corti_msgs</name>",
        "<buildtool_depend>rosidl_default_generators</buildtool_depend>",
        "<exec_depend>rosidl_default_runtime</exec_depend>",
        "<member_of_group>rosidl_interface_packages</member_of_group>",
        "<depend>std_msgs</depend>",
        "<depend>builtin_interfaces</depend>",
    ] {
        assert!(xml.contains(needed), "package.xml lacks {needed}");
    }
}
