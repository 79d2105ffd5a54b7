//! The private network namespace of every DDS test.
//!
//! `scripts/test.sh` runs the whole suite inside one (loopback up, multicast on, a route for
//! 224.0.0.0/4) and says so with `CORTI_PRIVATE_NETNS=1`; then a script runs as it is.
//! Otherwise each script is wrapped in `unshare -n` (or `unshare -r -n` without root) with
//! the same set-up, and when no namespace can be made the test panics rather than start DDS
//! processes on this host's network.

use std::path::Path;
use std::process::{Command, Output};

/// Brings up loopback with multicast in a fresh namespace.
pub const SETUP: &str = "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo";

/// The exit code of a wrapped script whose namespace set-up failed.
const SETUP_FAILED: i32 = 97;

/// True when this process already runs in the private namespace of `scripts/test.sh`.
pub fn already_private() -> bool {
    std::env::var("CORTI_PRIVATE_NETNS").as_deref() == Ok("1")
}

/// Runs `script` (sh) in a private network namespace, in the folder `cwd`, with `$B` set to
/// `bin_dir` (where the binaries are). Panics when no private namespace can be made.
pub fn run(bin_dir: &Path, cwd: &Path, script: &str) -> Output {
    let full = format!("B={}; {script}", bin_dir.display());
    if already_private() {
        return Command::new("sh").arg("-c").arg(&full).current_dir(cwd).output().expect("running sh");
    }
    let wrapped = format!("{SETUP} || exit {SETUP_FAILED}; {full}");
    for flags in [["-n"].as_slice(), ["-r", "-n"].as_slice()] {
        let out = Command::new("unshare").args(flags).args(["sh", "-c", &wrapped]).current_dir(cwd).output();
        if let Ok(o) = out {
            let refused =
                o.status.code() == Some(SETUP_FAILED) || String::from_utf8_lossy(&o.stderr).contains("unshare failed");
            if !refused {
                return o;
            }
        }
    }
    panic!("cannot create a private network namespace (unshare -n): refusing to start DDS processes here");
}
