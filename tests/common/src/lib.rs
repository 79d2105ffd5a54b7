//! Test support shared by the workspace's integration tests (a dev-dependency only).
//!
//! - [`netns`]: runs a shell script whose processes speak DDS inside a private network
//!   namespace that has nothing but loopback (the project's hard rule: no DDS process
//!   multicasts on a real network in tests or CI).
//! - [`scratch`]: a fresh folder per test under the system's temporary folder.
//! - [`domains`]: the `ROS_DOMAIN_ID` of every DDS test, in one table, so that tests that
//!   share a namespace (all of them, under `scripts/test.sh`) never meet.
//! - [`fuzz`]: deterministic mutation fuzzing of decoders and parsers, run by every test run.

#![allow(clippy::expect_used, reason = "test support: a failure here is a failed test")]

pub mod domains;
pub mod fuzz;
pub mod netns;
pub mod scratch;
