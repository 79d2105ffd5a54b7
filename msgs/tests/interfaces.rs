//! The interface package against independent implementations: Debian's rosidl validates every
//! `.msg`/`.srv` (as colcon would), and the `rosbags` CDR implementation (PyPI) decodes the
//! bytes our Rust code produces and produces bytes our Rust code decodes, for every type.
//! `.ci/run` installs both; without them these tests fail and say what to install.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use corti_wire::cdr;
use corti_wire::example::Example;
use corti_wire::msg::*;
use corti_wire::names::RosType;
use corti_wire::srv::*;
use serde::de::DeserializeOwned;
use serde::Serialize;

fn root() -> PathBuf {
    // The repository root: the msgs crate sits one level below it.
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

fn package() -> PathBuf {
    root().join("msgs/ros/corti_msgs")
}

fn scratch(name: &str) -> PathBuf {
    corti_testkit::scratch::fresh("interfaces", name)
}

fn interface_files(pkg: &Path) -> Vec<String> {
    let mut files = Vec::new();
    for kind in ["msg", "srv"] {
        let Ok(dir) = std::fs::read_dir(pkg.join(kind)) else { continue };
        for e in dir {
            files.push(format!("{kind}/{}", e.unwrap().file_name().to_str().unwrap()));
        }
    }
    files.sort();
    files
}

fn rosidl(pkg: &Path, out: &Path) -> std::process::Output {
    Command::new("rosidl")
        .arg("translate")
        .args(["--to", "idl", "-o"])
        .arg(out)
        .arg("corti_msgs")
        .args(interface_files(pkg))
        .current_dir(pkg)
        .output()
        .expect("`rosidl` runs: apt-get install python3-rosidl rosidl-tools python3-catkin-pkg python3-empy")
}

#[test]
fn rosidl_accepts_every_interface_and_rejects_a_bad_one() {
    let out = scratch("idl");
    let run = rosidl(&package(), &out);
    assert!(run.status.success(), "rosidl failed:\n{}", String::from_utf8_lossy(&run.stderr));
    for f in interface_files(&package()) {
        let idl = out.join(f.replace(".msg", ".idl").replace(".srv", ".idl"));
        let text = std::fs::read_to_string(&idl).unwrap_or_else(|_| panic!("{} not written", idl.display()));
        assert!(text.contains("module corti_msgs"), "{}", idl.display());
    }
    // Negative control: a type rosidl does not know fails the same call.
    let bad = scratch("bad-package");
    std::fs::create_dir_all(bad.join("msg")).unwrap();
    std::fs::write(bad.join("msg/Broken.msg"), "float65 value\n").unwrap();
    let run = rosidl(&bad, &bad.join("out"));
    assert!(!run.status.success(), "rosidl accepted `float65`");
}

/// Decodes bytes into the case's type and compares with its example.
type Check = Box<dyn Fn(&[u8]) -> Result<(), String>>;

struct Case {
    name: &'static str,
    ros_type: String,
    json: String,
    rust_cdr: Vec<u8>,
    check: Check,
}

fn case<T>(name: &'static str) -> Case
where
    T: Example + Serialize + DeserializeOwned + PartialEq + std::fmt::Debug + RosType + 'static,
{
    let value = T::example();
    Case {
        name,
        ros_type: T::ros_name(),
        json: serde_json::to_string(&value).unwrap(),
        rust_cdr: cdr::encode(&value).unwrap(),
        check: Box::new(move |bytes| {
            let back: T = cdr::decode(bytes).map_err(|e| e.to_string())?;
            if back == T::example() {
                Ok(())
            } else {
                Err(format!("decoded {back:?}"))
            }
        }),
    }
}

#[test]
fn rosbags_and_rust_read_each_others_cdr() {
    let cases = vec![
        case::<StapesMotion>("stapes_motion"),
        case::<StimulusSpec>("stimulus_spec"),
        case::<CochleaGeometry>("cochlea_geometry"),
        case::<CochleaProfile>("cochlea_profile"),
        case::<CochleaStatus>("cochlea_status"),
        case::<CharacteristicPlace>("characteristic_place"),
        case::<NeuralDrive>("neural_drive"),
        case::<NeuralSpikes>("neural_spikes"),
        case::<OtoacousticEmission>("otoacoustic_emission"),
        case::<DpoaeResult>("dpoae_result"),
        case::<StimulusStream>("stimulus_stream"),
        case::<PlayStimulusRequest>("play_request"),
        case::<PlayStimulusResponse>("play_response"),
        case::<Header>("header"),
    ];
    let dir = scratch("cdr");
    for c in &cases {
        std::fs::write(dir.join(format!("{}.type", c.name)), &c.ros_type).unwrap();
        std::fs::write(dir.join(format!("{}.json", c.name)), &c.json).unwrap();
        std::fs::write(dir.join(format!("{}.rust.cdr", c.name)), &c.rust_cdr).unwrap();
    }
    let run = Command::new("python3")
        .arg(root().join("tests/peers/rosbags_cdr.py"))
        .arg(&dir)
        .arg(package())
        .output()
        .expect("python3 runs");
    assert!(
        run.status.success(),
        "rosbags check failed (pip install rosbags numpy):\n{}{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    let report = String::from_utf8_lossy(&run.stdout);
    for c in &cases {
        assert!(report.contains(&c.ros_type), "rosbags did not check {}:\n{report}", c.ros_type);
        let theirs = std::fs::read(dir.join(format!("{}.py.cdr", c.name))).unwrap();
        // Both encoders agree to the byte (alignment, padding, string terminators).
        assert_eq!(theirs, c.rust_cdr, "{}: rosbags and Rust encode differently", c.name);
        (c.check)(&theirs).unwrap_or_else(|e| panic!("{}: Rust could not read rosbags' bytes: {e}", c.name));
    }
}

#[test]
fn bad_payloads_are_errors_not_panics() {
    assert!(matches!(cdr::decode::<StapesMotion>(&[0, 1]), Err(cdr::CdrError::Truncated(2))));
    assert!(matches!(cdr::decode::<StapesMotion>(&[0, 7, 0, 0, 1, 2]), Err(cdr::CdrError::Encapsulation(_))));
    let mut bytes = cdr::encode(&StapesMotion::example()).unwrap();
    bytes.truncate(bytes.len() - 5);
    assert!(matches!(cdr::decode::<StapesMotion>(&bytes), Err(cdr::CdrError::Body(_))));
    // A sequence length far beyond the payload.
    let mut huge = cdr::encode(&NeuralDrive { characteristic_frequency: vec![1.0], ..NeuralDrive::example() }).unwrap();
    let n = huge.len();
    // The characteristic_frequency length: before its one value and three 3-value rate lists.
    huge[n - 56..n - 52].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(cdr::decode::<NeuralDrive>(&huge).is_err());
}

/// The launch file and the rclpy examples are valid Python (they need ROS 2 to run, which this
/// machine does not have).
#[test]
fn launch_file_and_rclpy_examples_compile() {
    for f in [
        "launch/corti.launch.py",
        "examples/rclpy/play_tone.py",
        "examples/rclpy/listen.py",
        "examples/rclpy/dpgram.py",
    ] {
        let path = root().join(f);
        let code = "import ast, sys; ast.parse(open(sys.argv[1]).read(), sys.argv[1])";
        let out = Command::new("python3").args(["-c", code]).arg(&path).output().expect("python3 runs");
        assert!(out.status.success(), "{f}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

/// The README's node table and topic notes name every topic of the table, latched ones as
/// "(latched)", and every `corti_msgs` type of the table has its `.msg` in the package.
#[test]
fn the_readme_and_the_package_follow_the_topic_table() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    for row in corti_wire::topics::ALL {
        let quoted = format!("`{}`", row.name);
        assert!(readme.contains(&quoted), "README.md does not mention {quoted}");
        assert_eq!(
            readme.contains(&format!("{quoted} (latched)")),
            row.latched(),
            "README.md and the topic table disagree on whether {quoted} is latched"
        );
        if row.ros_type.0 == "corti_msgs" {
            let msg = root().join(format!("msgs/ros/corti_msgs/msg/{}.msg", row.ros_type.1));
            assert!(msg.exists(), "{} has no {}", row.name, msg.display());
        }
    }
}
