//! Mutation fuzzing of the nodes' command line and parameters (`corti_testkit::fuzz`):
//! `--ros-args` vectors, parameter files in the ROS layout and `-p` values, read into each
//! node's typed parameters and range-checked. Each must return (an error names the key or
//! the file) and never panic. No DDS here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use corti_ros::args::{self, RosArgs};
use corti_ros::params::{self, ParamMap};
use corti_ros::{cochlea::CochleaParams, readout::ReadoutParams, stimulus::StimulusParams};
use corti_testkit::fuzz;

/// Every node's typed parameters and checks, from a merged map.
fn check_all(map: &ParamMap) {
    if let Ok(p) = params::typed::<CochleaParams>("cochlea", map) {
        if p.validate().is_ok() {
            let _ = p.config(corti_model::active::StapesInput::Velocity);
        }
    }
    if let Ok(p) = params::typed::<StimulusParams>("stimulus", map) {
        let _ = p.validate();
    }
    if let Ok(p) = params::typed::<ReadoutParams>("readout", map) {
        let _ = p.validate();
    }
}

#[test]
fn the_ros_args_parser_never_panics() {
    let seeds: Vec<Vec<u8>> = [
        "--ros-args -r __node:=left_cochlea -r __ns:=/left -p segments:=350 -p dt_s:=2e-5",
        "--ros-args -p met:=linear --params-file /nonexistent.yaml -r cochlea:stapes_motion:=/x --ros-args -p frames:=false",
        "--config x --ros-args -p pace:=as_fast_as_possible -p \"sound_roots:=['/tmp']\" -r __ns:=/a/b",
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    fuzz::run("ros-args", &seeds, fuzz::cases(4000), |b| {
        let argv: Vec<String> = String::from_utf8_lossy(b).split(' ').map(str::to_string).collect();
        if let Ok((_, ros)) = args::parse(argv) {
            let ros = RosArgs { params_files: Vec::new(), ..ros };
            for node in ["cochlea", "stimulus", "readout"] {
                if let Ok(map) = params::collect(&ros, node, "/") {
                    check_all(&map);
                }
            }
        }
    });
}

#[test]
fn the_parameter_file_loader_never_panics() {
    let seed = include_str!("../../params/corti.yaml").as_bytes().to_vec();
    let small =
        b"/**:\n  ros__parameters:\n    use_sim_time: false\ncochlea:\n  ros__parameters:\n    segments: [1, {a: 2}]\n"
            .to_vec();
    fuzz::run("params yaml", &[seed, small], fuzz::cases(3000), |b| {
        let text = String::from_utf8_lossy(b);
        for node in ["cochlea", "stimulus", "readout"] {
            let mut map = ParamMap::new();
            if params::load_text(&text, "fuzz.yaml", node, "/", &mut map).is_ok() {
                check_all(&map);
            }
        }
    });
}
