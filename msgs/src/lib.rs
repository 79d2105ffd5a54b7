//! # corti_wire
//!
//! What travels between Corti's nodes and their users, without any transport:
//!
//! - [`msg`], [`srv`]: serde mirrors of the `corti_msgs` interface package
//!   (`msgs/ros/corti_msgs/`), field for field in the order of the `.msg` files, which is the
//!   order of their CDR encoding; plus the `std_msgs`, `builtin_interfaces` and `std_srvs`
//!   types they use.
//! - [`names`]: topic and service names (relative, so a namespace per ear works) and DDS type
//!   names.
//! - [`qos`]: the QoS of every topic, as plain data for the transport layer to map.
//! - [`frames`]: the typed header of the full-rate frames on shared memory.
//! - [`cdr`]: the CDR payload (encapsulation header and body) of any of these types, as
//!   rosbag2 stores it and DDS sends it.
//!
//! Units are SI (REP 103) except `StimulusSpec::level_db_spl`, in dB re 20 µPa.

pub mod cdr;
pub mod diagnostics;
pub mod dynamic;
pub mod example;
pub mod frames;
pub mod msg;
pub mod names;
pub mod qos;
pub mod srv;
pub mod topics;
