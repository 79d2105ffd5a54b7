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

/// How long one script may run before it and every process it started are stopped (s): a
/// hung process (a DDS deadlock, a node that ignores SIGINT) fails its test in minutes instead
/// of holding the whole suite until CI's limit. `CORTI_TEST_DEADLINE_S` overrides it. The
/// scripts wait on events; this is a backstop far above what any of them needs.
pub const DEADLINE_S: u64 = 300;

/// `timeout`'s exit code when the deadline stopped the script.
const TIMED_OUT: i32 = 124;

fn deadline_s() -> u64 {
    std::env::var("CORTI_TEST_DEADLINE_S").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(DEADLINE_S)
}

/// `timeout` (coreutils) with the deadline: at the deadline it sends SIGTERM to the script's
/// whole process group (its background nodes too), and SIGKILL 10 s later.
fn with_deadline() -> Command {
    let mut c = Command::new("timeout");
    c.args(["-k", "10", &deadline_s().to_string()]);
    c
}

/// Says in `o`'s stderr when the deadline stopped the script.
fn said(mut o: Output) -> Output {
    if o.status.code() == Some(TIMED_OUT) {
        let note =
            format!("\n[corti_testkit::netns] the script ran past its {} s deadline and was stopped\n", deadline_s());
        o.stderr.extend_from_slice(note.as_bytes());
    }
    o
}

/// Runs `script` (sh) in a private network namespace, in the folder `cwd`, with `$B` set to
/// `bin_dir` (where the binaries are), stopped at the deadline ([`DEADLINE_S`]). Panics when
/// no private namespace can be made.
pub fn run(bin_dir: &Path, cwd: &Path, script: &str) -> Output {
    let full = format!("B={}; {script}", bin_dir.display());
    if already_private() {
        return said(with_deadline().args(["sh", "-c", &full]).current_dir(cwd).output().expect("running sh"));
    }
    let wrapped = format!("{SETUP} || exit {SETUP_FAILED}; {full}");
    for flags in [["-n"].as_slice(), ["-r", "-n"].as_slice()] {
        let out = with_deadline().arg("unshare").args(flags).args(["sh", "-c", &wrapped]).current_dir(cwd).output();
        if let Ok(o) = out {
            let refused =
                o.status.code() == Some(SETUP_FAILED) || String::from_utf8_lossy(&o.stderr).contains("unshare failed");
            if !refused {
                return said(o);
            }
        }
    }
    panic!("cannot create a private network namespace (unshare -n): refusing to start DDS processes here");
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A script past its deadline is stopped with its background children, and says so.
    #[test]
    fn a_script_past_its_deadline_is_stopped_with_its_children() {
        let mut c = Command::new("timeout");
        c.args(["-k", "1", "1", "sh", "-c", "sleep 30 & sleep 30; echo never"]);
        let t0 = std::time::Instant::now();
        let o = said(c.output().expect("timeout"));
        // output() returns only when every holder of the pipes (the background sleep too) is gone.
        assert!(t0.elapsed() < std::time::Duration::from_secs(20), "{:?}", t0.elapsed());
        assert_eq!(o.status.code(), Some(TIMED_OUT));
        assert!(String::from_utf8_lossy(&o.stderr).contains("deadline"));
        assert!(!String::from_utf8_lossy(&o.stdout).contains("never"));
    }
}
