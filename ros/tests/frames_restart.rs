//! A frame publisher killed with SIGKILL (a crashed cochlea) leaves its iceoryx2 node behind in
//! shared memory. The next publisher removes it, and a subscriber that stayed (the readout)
//! receives from the new one. In a test binary of its own: no other test may start or kill
//! iceoryx2 nodes meanwhile (any new node would clean the dead one too).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::io::BufRead;
use std::time::{Duration, Instant};

use corti_ros::frames::{Frame, FramePublisher, FrameSubscriber, OUTPUTS};

const CHILD: &str = "CORTI_FRAMES_RESTART_CHILD";
const SEGMENTS: usize = 50;
const STEPS: usize = 10;

/// The child: publishes frames of stream `stream_id`, one a millisecond, `count` of them
/// (0: until killed), after printing how many dead nodes it removed.
fn child(ns: &str, stream_id: u64, count: u64) {
    let mut publisher = FramePublisher::start(ns, SEGMENTS, STEPS).unwrap();
    println!("cleaned {}", publisher.cleaned_dead_nodes);
    let data = vec![0.25f32; SEGMENTS * STEPS * OUTPUTS];
    let mut k = 0;
    while count == 0 || k < count {
        let frame = Frame {
            sequence: 0,
            stream_id,
            first_step: k * STEPS as u64,
            segments: SEGMENTS,
            steps: STEPS,
            dt_ns: 10_000,
            data: data.clone(),
        };
        publisher.offer(frame);
        std::thread::sleep(Duration::from_millis(1));
        k += 1;
    }
    std::thread::sleep(Duration::from_millis(300));
}

fn spawn(ns: &str, mode: &str, stdout: std::process::Stdio) -> std::process::Child {
    std::process::Command::new(std::env::current_exe().unwrap())
        .args(["a_killed_publisher_is_removed_and_the_next_one_reaches_the_subscriber", "--exact", "--nocapture"])
        .env(CHILD, format!("{mode}:{ns}"))
        .stdout(stdout)
        .spawn()
        .unwrap()
}

/// Frames of `stream_id` that arrive within `wait`.
fn receive(sub: &mut FrameSubscriber, stream_id: u64, want: usize, wait: Duration) -> Vec<Frame> {
    let (mut got, until) = (Vec::new(), Instant::now() + wait);
    while got.len() < want && Instant::now() < until {
        match sub.rx.try_recv() {
            Ok(f) if f.stream_id == stream_id => got.push(f),
            Ok(_) => {}
            Err(_) => std::thread::sleep(Duration::from_micros(500)),
        }
    }
    got
}

#[test]
fn a_killed_publisher_is_removed_and_the_next_one_reaches_the_subscriber() {
    if let Ok(v) = std::env::var(CHILD) {
        let (mode, ns) = v.split_once(':').unwrap();
        match mode {
            "forever" => child(ns, 1, 0),
            _ => child(ns, 2, 400),
        }
        return;
    }
    let ns = format!("restart{}", std::process::id());
    let mut sub = FrameSubscriber::start(&ns).unwrap();
    let mut first = spawn(&ns, "forever", std::process::Stdio::null());
    assert_eq!(receive(&mut sub, 1, 50, Duration::from_secs(20)).len(), 50, "no frames from the first publisher");
    first.kill().unwrap(); // SIGKILL: no clean-up of its own
    first.wait().unwrap();
    let mut second = spawn(&ns, "after", std::process::Stdio::piped());
    // Its stdout, read to the end on a thread (the test harness writes there too).
    let out = second.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(out).lines().map_while(Result::ok) {
            if let Some(n) = line.trim().strip_prefix("cleaned ") {
                let _ = tx.send(n.parse::<u64>().unwrap_or(0));
            }
        }
    });
    let cleaned = rx.recv_timeout(Duration::from_secs(20)).unwrap_or(0);
    assert!(cleaned >= 1, "the dead publisher's node was not removed (cleaned {cleaned})");
    let got = receive(&mut sub, 2, 300, Duration::from_secs(20));
    assert_eq!(got.len(), 300, "frames from the new publisher");
    // The new publisher counts from 0 again.
    assert!(got[0].sequence < 100 && got.windows(2).all(|w| w[1].sequence > w[0].sequence), "{:?}", got[0].sequence);
    assert!(second.wait().unwrap().success());
}
