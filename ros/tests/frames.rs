//! iceoryx2 full-rate frames between a publisher and a deliberately slow subscriber (shared
//! memory only, no DDS): the publisher never waits for the reader, and the reader sees every
//! frame it lost as a gap in the sequence numbers.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use corti_ros::frames::{Frame, FramePublisher, FrameSubscriber, OUTPUTS};

#[test]
fn a_slow_frame_reader_never_holds_up_the_publisher() {
    let ns = format!("slowreader{}", std::process::id());
    let (segments, steps, total) = (700, 100, 300u64);
    let mut sub = FrameSubscriber::start(&ns).unwrap();
    let mut publisher = FramePublisher::start(&ns, segments, steps).unwrap();
    std::thread::sleep(Duration::from_millis(300)); // the subscriber opens the service
    let consumed = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let counter = consumed.clone();
    let reader = std::thread::spawn(move || {
        let mut seen = Vec::new();
        let mut idle = 0;
        // Until nothing has come for 1 s.
        while idle < 200 {
            match sub.rx.try_recv() {
                Ok(f) => {
                    idle = 0;
                    seen.push(f.sequence);
                    counter.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    std::thread::sleep(Duration::from_millis(5)); // 50 times slower than the offers
                }
                Err(_) => {
                    idle += 1;
                    std::thread::sleep(Duration::from_millis(5));
                }
            }
        }
        (seen, sub.lost.load(std::sync::atomic::Ordering::Relaxed))
    });
    let data = vec![0.25f32; segments * steps * OUTPUTS];
    for k in 0..total {
        publisher.offer(Frame {
            sequence: 0,
            stream_id: 1,
            first_step: k * steps as u64,
            segments,
            steps,
            dt_ns: 10_000,
            data: data.clone(),
        });
        std::thread::sleep(Duration::from_micros(100));
    }
    // Reading all of them would take 1.5 s; the offers took a few tens of ms, so the reader
    // cannot have kept up: the publisher did not wait for it.
    let read_while_offering = consumed.load(std::sync::atomic::Ordering::Relaxed);
    assert!(read_while_offering < total / 2, "the reader read {read_while_offering} of {total}");
    let (seen, lost) = reader.join().unwrap();
    assert!(seen.len() > 10, "the reader got {} frames", seen.len());
    assert!(seen.windows(2).all(|w| w[1] > w[0]), "sequence numbers go up: {seen:?}");
    let gaps: u64 = seen.windows(2).map(|w| w[1] - w[0] - 1).sum();
    assert!(gaps > 0 && lost >= gaps, "frames must have been dropped and counted: gaps {gaps}, lost {lost}");
    // What the reader saw plus the gaps between is the whole run from its first to its last.
    assert_eq!(seen.len() as u64 + gaps, seen[seen.len() - 1] - seen[0] + 1);
}
