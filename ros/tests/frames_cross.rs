//! iceoryx2 full-rate frames across a process boundary (shared memory only, no DDS). In a
//! test binary of its own, so that no other test loads the machine while it counts frames.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use corti_ros::frames::{Frame, FramePublisher, FrameSubscriber, OUTPUTS};

/// Frames from another process (this test binary started again as the publisher) arrive
/// complete and in order: every sequence number from 0 to the last, at the pace of a cochlea
/// running about real time (one frame per millisecond).
#[test]
fn frames_cross_a_process_boundary_complete() {
    const CHILD: &str = "CORTI_FRAMES_TEST_PUBLISHER";
    let (segments, steps, total) = (700, 100, 500u64);
    if let Ok(ns) = std::env::var(CHILD) {
        // The publisher process.
        let mut publisher = FramePublisher::start(&ns, segments, steps).unwrap();
        std::thread::sleep(Duration::from_millis(500)); // the subscriber opens the service
        let data = vec![0.5f32; segments * steps * OUTPUTS];
        for k in 0..total {
            let frame = Frame {
                sequence: 0,
                stream_id: 3,
                first_step: k * steps as u64,
                segments,
                steps,
                dt_ns: 10_000,
                data: data.clone(),
            };
            publisher.offer(frame);
            std::thread::sleep(Duration::from_millis(1));
        }
        std::thread::sleep(Duration::from_millis(500));
        return;
    }
    let ns = format!("crossproc{}", std::process::id());
    let mut sub = FrameSubscriber::start(&ns).unwrap();
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["frames_cross_a_process_boundary_complete", "--exact", "--nocapture"])
        .env(CHILD, &ns)
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut seen = Vec::new();
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while seen.len() < total as usize && std::time::Instant::now() < deadline {
        match sub.rx.try_recv() {
            Ok(f) => {
                assert_eq!((f.segments, f.steps, f.data.len()), (segments, steps, segments * steps * OUTPUTS));
                assert_eq!(f.first_step, f.sequence * steps as u64);
                seen.push(f.sequence);
            }
            Err(_) => std::thread::sleep(Duration::from_micros(200)),
        }
    }
    assert!(child.wait().unwrap().success());
    assert_eq!(seen, (0..total).collect::<Vec<_>>(), "lost {}", sub.lost.load(std::sync::atomic::Ordering::Relaxed));
}
