//! Full-rate frames over iceoryx2 shared memory, between processes on one host.
//!
//! Service `corti/<ns>/frames` (`corti/frames` in the root namespace; see [`service_name`] for
//! domains other than 0), publish–subscribe of `[f32]` with the user header
//! [`FrameHeader`] (as its `[u64; 6]` words):
//!
//! ```text
//! header  = FrameHeader { sequence, stream_id, first_step, segments, steps, dt_ns }
//! payload = for each step s: rl_displacement[0..N] (m), rl_velocity[0..N] (m/s)
//! ```
//!
//! A frame whose payload does not match its header is dropped and counted as lost.
//! `sequence` counts frames from 0 for each publisher; a subscriber detects lost frames from
//! it. Up to 8 subscribers, each buffering 16 frames (16 ms of a real-time cochlea; with 8
//! frames the readout lost a few frames a minute to scheduling stalls on a 2-core machine).
//! The service's data segment holds a slot for every frame that can be in flight
//! ([`segment_bytes`]: 82 MB for 8 subscribers of 700 × 100 × 2 floats). It is mapped from
//! `/dev/shm` and filled as frames go out, so a mount too small for it would end the cochlea
//! with SIGBUS: the publisher first looks at the mount's free space and serves as many
//! subscribers as fit ([`subscribers_for`]), or refuses to start with the sizes named (the
//! cochlea then runs without frames and the readout takes the profiles).
//! The publisher never blocks the solver: a subscriber's buffer overflows by dropping its
//! oldest frame (iceoryx2's safe overflow), and the cochlea hands frames to the publishing
//! thread through a bounded queue that drops, and counts, when full. The iceoryx2 nodes leave
//! signals alone (`SignalHandlingMode::Disabled`), so Ctrl-C reaches the ROS node.
//!
//! A cochlea killed without cleaning up leaves its iceoryx2 node and publisher behind in shared
//! memory; the next publisher removes them before it opens the service ([`remove_dead_nodes`]),
//! and a subscriber that stayed (the readout) receives from the new publisher, whose sequence
//! starts again at 0.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{anyhow, Result};
pub use corti_wire::frames::{FrameHeader, OUTPUTS};
use iceoryx2::prelude::*;

/// Frames each subscriber buffers.
const SUBSCRIBER_BUFFER: usize = 16;
/// Subscribers at most.
pub const MAX_SUBSCRIBERS: usize = 8;
/// The mount iceoryx2 maps its shared memory from (Linux).
pub const SHM_DIR: &str = "/dev/shm";
/// Free space left on [`SHM_DIR`] for everything else, bytes.
const SHM_SPARE: u64 = 4 << 20;

/// Bytes of shared memory the frame service's data segment takes, for frames of `max_len`
/// floats and `subscribers` subscribers: one slot (the payload rounded up to 4 KiB) for each
/// frame that can be in flight, a subscriber's buffer and 2 it may hold, and 2 the publisher
/// may loan. (Measured: 81.8 MB, 146 slots, for 8 subscribers of 700 × 100 × 2 floats;
/// this gives 81.9 MB.)
pub fn segment_bytes(max_len: usize, subscribers: usize) -> u64 {
    let slot = ((max_len * 4 + HEADER * 8).div_ceil(4096) * 4096) as u64;
    (subscribers * (SUBSCRIBER_BUFFER + 2) + 2) as u64 * slot
}

/// How many subscribers (at most [`MAX_SUBSCRIBERS`]) the frame service for frames of
/// `max_len` floats can serve with `free` bytes free on the shared-memory mount, keeping a few
/// MB for everything else; `None` when not even one fits.
pub fn subscribers_for(free: u64, max_len: usize) -> Option<usize> {
    (1..=MAX_SUBSCRIBERS).rev().find(|&k| segment_bytes(max_len, k) + SHM_SPARE <= free)
}

/// Free bytes on [`SHM_DIR`] (`None` where it cannot be read: then no limit is assumed).
fn shm_free() -> Option<u64> {
    let st = rustix::fs::statvfs(SHM_DIR).ok()?;
    Some(st.f_bavail.saturating_mul(st.f_frsize))
}

/// Header words.
pub const HEADER: usize = FrameHeader::WORDS;

/// One frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Frame counter of the publisher.
    pub sequence: u64,
    /// Stream of the stimulus.
    pub stream_id: u64,
    /// Step index (in the stream) of the first step.
    pub first_step: u64,
    /// Segments per output.
    pub segments: usize,
    /// Steps.
    pub steps: usize,
    /// Time step, ns.
    pub dt_ns: u64,
    /// `steps × OUTPUTS × segments` values.
    pub data: Vec<f32>,
}

/// The service name of a namespace: `corti/<ns>/frames` in ROS domain 0, and
/// `corti/domain<id>/<ns>/frames` in any other, because shared memory is per host, not per
/// domain or network namespace (two domains with the same namespace would share frames).
pub fn service_name(namespace: &str) -> String {
    let ns = namespace.trim_matches('/');
    let domain = match crate::domain_id() {
        Ok(0) | Err(_) => String::new(),
        Ok(d) => format!("domain{d}/"),
    };
    if ns.is_empty() {
        format!("corti/{domain}frames")
    } else {
        format!("corti/{domain}{ns}/frames")
    }
}

/// The cochlea's side: a thread that owns the iceoryx2 publisher.
#[derive(Debug)]
pub struct FramePublisher {
    tx: SyncSender<Frame>,
    /// Payload buffers the thread has copied out and handed back, for the next frames (a
    /// frame of 700 × 100 × 2 floats is 560 KB: allocating one per chunk cost page faults on
    /// the model's thread).
    spare: Receiver<Vec<f32>>,
    /// Frames dropped because the publishing thread fell behind.
    pub dropped: Arc<AtomicU64>,
    /// Dead iceoryx2 nodes (of processes killed without cleaning up, e.g. a cochlea before a
    /// restart) whose stale shared-memory resources this publisher removed when it started.
    pub cleaned_dead_nodes: u64,
    /// Subscribers the service serves at most (fewer than [`MAX_SUBSCRIBERS`] when the
    /// shared-memory mount is small).
    pub subscribers: usize,
    next: u64,
}

impl FramePublisher {
    /// Opens or creates the service for frames of `segments × steps` and starts the thread;
    /// refuses, naming the sizes, when the shared-memory mount cannot hold it for one reader.
    pub fn start(namespace: &str, segments: usize, steps: usize) -> Result<Self> {
        let max_len = segments * steps * OUTPUTS;
        let subscribers = match shm_free() {
            None => MAX_SUBSCRIBERS,
            Some(free) => subscribers_for(free, max_len).ok_or_else(|| {
                anyhow!(
                    "{SHM_DIR} has {:.1} MB free; frames of {segments} segments × {steps} steps need {:.1} MB for \
                     one reader ({:.1} MB for {MAX_SUBSCRIBERS}) and {:.0} MB to spare (enlarge it, e.g. docker run \
                     --shm-size=128m)",
                    free as f64 / 1e6,
                    segment_bytes(max_len, 1) as f64 / 1e6,
                    segment_bytes(max_len, MAX_SUBSCRIBERS) as f64 / 1e6,
                    SHM_SPARE as f64 / 1e6
                )
            })?,
        };
        let (tx, rx) = sync_channel::<Frame>(8);
        let (spare_tx, spare) = sync_channel::<Vec<f32>>(10);
        let name = service_name(namespace);
        let (ready_tx, ready_rx) = sync_channel::<Result<u64, String>>(1);
        std::thread::Builder::new()
            .name("corti-frames-pub".into())
            .spawn(move || publish_loop(&name, max_len, subscribers, rx, spare_tx, ready_tx))
            .map_err(|e| anyhow!("starting the frame thread: {e}"))?;
        match ready_rx.recv_timeout(Duration::from_secs(10)) {
            Ok(Ok(cleaned)) => Ok(Self {
                tx,
                spare,
                dropped: Arc::new(AtomicU64::new(0)),
                cleaned_dead_nodes: cleaned,
                subscribers,
                next: 0,
            }),
            Ok(Err(e)) => Err(anyhow!("iceoryx2 frames: {e}")),
            Err(_) => Err(anyhow!("iceoryx2 frames: the publisher did not start")),
        }
    }

    /// An empty payload buffer of at least `capacity` floats: one the thread handed back, or
    /// a new one while none is back yet (the first few frames).
    pub fn buffer(&mut self, capacity: usize) -> Vec<f32> {
        let mut data = self.spare.try_recv().unwrap_or_default();
        data.clear();
        data.reserve(capacity);
        data
    }

    /// Hands a frame over without waiting (dropped and counted if the thread is behind).
    pub fn offer(&mut self, mut frame: Frame) {
        frame.sequence = self.next;
        self.next += 1;
        match self.tx.try_send(frame) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

/// iceoryx2 logs at warning level by default (e.g. that it runs without a config file); keep
/// only errors unless `IOX2_LOG_LEVEL` says otherwise.
fn quiet() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Removes the stale resources of dead iceoryx2 nodes (processes that died without cleaning
/// up) and returns how many were removed. A node that another process is cleaning, or that this
/// one may not touch, is skipped.
pub fn remove_dead_nodes() -> u64 {
    let mut removed = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                removed += 1;
            }
        }
        CallbackProgression::Continue
    });
    removed
}

fn publish_loop(
    name: &str,
    max_len: usize,
    subscribers: usize,
    rx: Receiver<Frame>,
    spare: SyncSender<Vec<f32>>,
    ready: SyncSender<Result<u64, String>>,
) {
    quiet();
    let setup = || -> Result<_, String> {
        // Before opening the service: a publisher of a killed cochlea would otherwise stay
        // registered in it until iceoryx2 notices.
        let cleaned = remove_dead_nodes();
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| format!("{e:?}"))?;
        let service_name: ServiceName = name.try_into().map_err(|e| format!("service name {name}: {e:?}"))?;
        let service = node
            .service_builder(&service_name)
            .publish_subscribe::<[f32]>()
            .user_header::<[u64; HEADER]>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .history_size(0)
            .max_subscribers(subscribers)
            .open_or_create()
            .map_err(|e| format!("{name}: {e:?}"))?;
        let publisher =
            service.publisher_builder().initial_max_slice_len(max_len).create().map_err(|e| format!("{e:?}"))?;
        Ok((node, service, publisher, cleaned))
    };
    let (_node, _service, publisher) = match setup() {
        Ok((node, service, publisher, cleaned)) => {
            let _ = ready.send(Ok(cleaned));
            (node, service, publisher)
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return;
        }
    };
    while let Ok(frame) = rx.recv() {
        let Ok(mut sample) = publisher.loan_slice_uninit(frame.data.len()) else { continue };
        *sample.user_header_mut() = FrameHeader {
            sequence: frame.sequence,
            stream_id: frame.stream_id,
            first_step: frame.first_step,
            segments: frame.segments as u64,
            steps: frame.steps as u64,
            dt_ns: frame.dt_ns,
        }
        .to_words();
        let sample = sample.write_from_fn(|i| frame.data[i]);
        let _ = sample.send();
        // Back to the model's thread for a later frame (dropped if it has enough).
        let _ = spare.try_send(frame.data);
    }
}

/// The readout's side: a thread that owns the iceoryx2 subscriber and forwards frames.
#[derive(Debug)]
pub struct FrameSubscriber {
    /// Frames, in order.
    pub rx: tokio::sync::mpsc::Receiver<Frame>,
    /// Frames missing from the sequence (lost to overflow), counted by the thread.
    pub lost: Arc<AtomicU64>,
}

impl FrameSubscriber {
    /// Starts a thread that opens the service of `namespace` as soon as the cochlea has created
    /// it (retrying every 50 ms) and forwards its frames. Returns at once; the thread ends when
    /// the receiver is dropped.
    pub fn start(namespace: &str) -> Result<Self> {
        let name = service_name(namespace);
        let (tx, rx) = tokio::sync::mpsc::channel::<Frame>(64);
        let lost = Arc::new(AtomicU64::new(0));
        let lost_thread = lost.clone();
        std::thread::Builder::new()
            .name("corti-frames-sub".into())
            .spawn(move || subscribe_loop(&name, tx, lost_thread))
            .map_err(|e| anyhow!("starting the frame thread: {e}"))?;
        Ok(Self { rx, lost })
    }
}

fn subscribe_loop(name: &str, tx: tokio::sync::mpsc::Sender<Frame>, lost: Arc<AtomicU64>) {
    quiet();
    let Ok(node) = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>()
    else {
        return;
    };
    let service_name: Result<ServiceName, _> = name.try_into();
    let Ok(service_name) = service_name else { return };
    let subscriber = loop {
        if tx.is_closed() {
            return;
        }
        let opened =
            node.service_builder(&service_name).publish_subscribe::<[f32]>().user_header::<[u64; HEADER]>().open();
        if let Ok(service) = opened {
            match service.subscriber_builder().create() {
                Ok(sub) => break sub,
                Err(_) => return,
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut expected: Option<u64> = None;
    while node.wait(Duration::from_millis(1)).is_ok() {
        if tx.is_closed() {
            return;
        }
        loop {
            let sample = match subscriber.receive() {
                Ok(Some(s)) => s,
                Ok(None) | Err(_) => break,
            };
            let h = FrameHeader::from_words(*sample.user_header());
            if let Some(e) = expected {
                if h.sequence > e {
                    lost.fetch_add(h.sequence - e, Ordering::Relaxed);
                }
            }
            expected = Some(h.sequence.saturating_add(1));
            if h.check(sample.payload().len()).is_err() {
                lost.fetch_add(1, Ordering::Relaxed);
                continue;
            }
            let frame = Frame {
                sequence: h.sequence,
                stream_id: h.stream_id,
                first_step: h.first_step,
                segments: h.segments as usize,
                steps: h.steps as usize,
                dt_ns: h.dt_ns,
                data: sample.payload().to_vec(),
            };
            match tx.try_send(frame) {
                Ok(()) => {}
                Err(tokio::sync::mpsc::error::TrySendError::Full(_)) => {
                    lost.fetch_add(1, Ordering::Relaxed);
                }
                Err(tokio::sync::mpsc::error::TrySendError::Closed(_)) => return,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The data segment grows with the readers served; a mount serves as many as fit, keeping
    /// a few MB spare, and none when one does not fit.
    #[test]
    fn readers_are_sized_to_the_shared_memory_mount() {
        let len = 700 * 100 * OUTPUTS;
        // 146 slots of 548 KiB for 8 readers: the 81.8 MB iceoryx2 maps (measured).
        let full = segment_bytes(len, MAX_SUBSCRIBERS) as f64;
        assert!((full - 81.78e6).abs() < 0.01 * 81.78e6, "{full}");
        assert_eq!(subscribers_for(24 << 30, len), Some(MAX_SUBSCRIBERS));
        assert_eq!(subscribers_for(64 << 20, len), Some(6), "Docker's default /dev/shm, 64 MiB");
        assert_eq!(subscribers_for(64_000_000, len), Some(5));
        assert_eq!(subscribers_for(30_000_000, len), Some(2));
        assert_eq!(subscribers_for(5_000_000, len), None);
        assert_eq!(subscribers_for(segment_bytes(len, 1) + SHM_SPARE, len), Some(1));
        assert_eq!(subscribers_for(segment_bytes(len, 1) + SHM_SPARE - 1, len), None);
    }
}
