//! The cochlea's input queue: blocks wait here between the DDS reader and the model thread,
//! and when the model falls behind a real-time source the oldest are shed, so that the wait
//! stays bounded.
//!
//! The queue holds at most `max_backlog` samples of stream time behind the job at its front
//! (`max_backlog_s / dt`). The oldest blocks go first, and a block is shed only when the block
//! after it continues the same stream (same `stream_id`, a later `first_sample_index`) and it
//! is neither the stream's first (index 0) nor its last: stream starts, ends and control jobs
//! always reach the model. The samples
//! shed before a block travel with it (`shed_before`), so that the model continues the stream
//! from the new position without calling it a gap. A source that paces itself by the
//! cochlea's progress (the stimulus node's `as_fast_as_possible`, `credit_s` ahead) never
//! queues more than its credit and so never loses a sample while `credit_s < max_backlog_s`.
//!
//! With a sample rate of 100 kHz and the defaults, the model waits at most
//! `max_backlog_s / real_time_factor` for a sample: 60 ms at real time, 100 ms at 0.6×.
//!
//! Memory is bounded whatever arrives: beyond `cap` samples or [`MAX_JOBS`] jobs (e.g. with
//! shedding off, or a flood of interleaved streams) the newest block is refused and counted.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};

use corti_wire::msg::StapesMotion;

/// Most jobs queued at once (blocks and control jobs).
pub const MAX_JOBS: usize = 4096;

/// What the model thread does next, in arrival order.
#[derive(Debug)]
pub enum Job {
    /// A `stapes_motion` block, with the samples of its stream shed just before it.
    Block {
        /// The block.
        msg: StapesMotion,
        /// Samples of the same stream shed between the previous block stepped and this one.
        shed_before: u64,
    },
    /// `stream_timeout_s` passed without a block: end the running stream.
    TimeOut,
    /// The `reset` service: the model at rest, then the reply.
    Reset(tokio::sync::oneshot::Sender<()>),
    /// The node stops: the model thread ends (taken before anything queued).
    Stop,
}

/// Totals of what the queue did not hand on, samples and blocks.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Losses {
    /// Samples shed (the oldest of a stream the model was behind).
    pub shed_samples: u64,
    /// Blocks shed.
    pub shed_blocks: u64,
    /// Samples refused because the queue was full.
    pub refused_samples: u64,
    /// Blocks refused.
    pub refused_blocks: u64,
}

impl Losses {
    /// Samples shed or refused.
    pub fn samples(&self) -> u64 {
        self.shed_samples + self.refused_samples
    }
}

/// What pushing one block did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Pushed {
    /// Samples shed to make room (older blocks).
    pub shed_samples: u64,
    /// The block itself was refused: the queue was full.
    pub refused: bool,
}

#[derive(Debug, Default)]
struct Queue {
    jobs: VecDeque<Job>,
    /// Samples in the queued blocks.
    samples: u64,
    losses: Losses,
    stop: bool,
}

/// The queue between the DDS reader (push) and the model thread (pop).
#[derive(Debug)]
pub struct Backlog {
    queue: Mutex<Queue>,
    ready: Condvar,
    /// Samples kept behind the front block (0: never shed).
    max_backlog: u64,
    /// Samples queued at most (then the newest block is refused).
    cap: u64,
}

impl Backlog {
    /// A queue that keeps `max_backlog` samples behind its front (0: never shed) and holds at
    /// most `cap` samples.
    pub fn new(max_backlog: u64, cap: u64) -> Self {
        Self { queue: Mutex::new(Queue::default()), ready: Condvar::new(), max_backlog, cap: cap.max(1) }
    }

    /// Queues a block; sheds the oldest blocks it makes redundant, or refuses it when full.
    pub fn push_block(&self, msg: StapesMotion) -> Pushed {
        let Ok(mut q) = self.queue.lock() else { return Pushed { refused: true, ..Pushed::default() } };
        let len = msg.samples.len() as u64;
        if q.jobs.len() >= MAX_JOBS || q.samples + len > self.cap {
            // Room first from the stream's oldest, if it can be shed.
            let before = q.losses.shed_samples;
            self.shed(&mut q, self.cap.saturating_sub(len));
            if q.jobs.len() >= MAX_JOBS || q.samples + len > self.cap {
                q.losses.refused_samples += len;
                q.losses.refused_blocks += 1;
                return Pushed { shed_samples: q.losses.shed_samples - before, refused: true };
            }
        }
        q.jobs.push_back(Job::Block { msg, shed_before: 0 });
        q.samples += len;
        let before = q.losses.shed_samples;
        if self.max_backlog > 0 {
            self.shed(&mut q, self.max_backlog);
        }
        let shed_samples = q.losses.shed_samples - before;
        drop(q);
        self.ready.notify_one();
        Pushed { shed_samples, refused: false }
    }

    /// Queues a control job (never shed or refused: they are few).
    pub fn push(&self, job: Job) {
        if let Ok(mut q) = self.queue.lock() {
            if matches!(job, Job::Stop) {
                q.stop = true;
            } else {
                q.jobs.push_back(job);
            }
        }
        self.ready.notify_one();
    }

    /// The next job, waiting for one; `Stop` once the node stops (before anything queued).
    pub fn pop(&self) -> Job {
        let Ok(mut q) = self.queue.lock() else { return Job::Stop };
        loop {
            if q.stop {
                return Job::Stop;
            }
            if let Some(job) = q.jobs.pop_front() {
                if let Job::Block { msg, .. } = &job {
                    q.samples -= msg.samples.len() as u64;
                }
                return job;
            }
            q = match self.ready.wait(q) {
                Ok(q) => q,
                Err(_) => return Job::Stop,
            };
        }
    }

    /// Samples queued now.
    pub fn queued_samples(&self) -> u64 {
        self.queue.lock().map_or(0, |q| q.samples)
    }

    /// What has been shed and refused so far.
    pub fn losses(&self) -> Losses {
        self.queue.lock().map_or_else(|_| Losses::default(), |q| q.losses)
    }

    /// Sheds the oldest sheddable blocks while more than `keep` samples wait behind the front
    /// job. A block can be shed when the job after it continues its stream (see the module).
    fn shed(&self, q: &mut Queue, keep: u64) {
        loop {
            let front_len = match q.jobs.front() {
                Some(Job::Block { msg, .. }) => msg.samples.len() as u64,
                _ => 0,
            };
            if q.samples - front_len <= keep {
                return;
            }
            let Some(i) = (0..q.jobs.len().saturating_sub(1)).find(|&i| sheddable(&q.jobs[i], &q.jobs[i + 1])) else {
                return;
            };
            let Some(Job::Block { msg, shed_before }) = q.jobs.remove(i) else { return };
            let len = msg.samples.len() as u64;
            q.samples -= len;
            q.losses.shed_samples += len;
            q.losses.shed_blocks += 1;
            if let Some(Job::Block { shed_before: next, .. }) = q.jobs.get_mut(i) {
                *next += shed_before + len;
            }
        }
    }
}

/// Whether `job` may be shed with `next` behind it: a block that is neither the first (index
/// 0) nor the last of its stream, and `next` a later block of the same stream.
fn sheddable(job: &Job, next: &Job) -> bool {
    match (job, next) {
        (Job::Block { msg: f, .. }, Job::Block { msg: n, .. }) => {
            !f.end_of_stream
                && f.first_sample_index > 0
                && n.stream_id == f.stream_id
                && n.first_sample_index > f.first_sample_index
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(stream_id: u32, first: u64, n: usize) -> StapesMotion {
        StapesMotion { stream_id, first_sample_index: first, samples: vec![0.0; n], ..Default::default() }
    }

    fn blocks(b: &Backlog) -> Vec<(u32, u64, u64)> {
        let mut out = Vec::new();
        let q = b.queue.lock().unwrap();
        for j in &q.jobs {
            if let Job::Block { msg, shed_before } = j {
                out.push((msg.stream_id, msg.first_sample_index, *shed_before));
            }
        }
        out
    }

    /// Behind a slow model the queue keeps the newest `max_backlog` samples; what it sheds
    /// travels with the next block, and the stream's samples all add up.
    #[test]
    fn the_oldest_blocks_of_a_stream_are_shed_and_counted() {
        let b = Backlog::new(300, 1_000_000);
        for k in 0..10 {
            b.push_block(block(1, k * 100, 100));
        }
        // 400 samples queued: the front (the stream's first block, kept) plus 300 behind it.
        assert_eq!(b.queued_samples(), 400);
        assert_eq!(blocks(&b), vec![(1, 0, 0), (1, 700, 600), (1, 800, 0), (1, 900, 0)]);
        let l = b.losses();
        assert_eq!((l.shed_samples, l.shed_blocks, l.refused_samples), (600, 6, 0));
        // Popped in order; the shed count is handed over with the block after the shed ones.
        let Job::Block { msg, shed_before } = b.pop() else { panic!("a block") };
        assert_eq!((msg.first_sample_index, shed_before), (0, 0));
        let Job::Block { msg, shed_before } = b.pop() else { panic!("a block") };
        assert_eq!((msg.first_sample_index, shed_before), (700, 600));
        b.push_block(block(1, 1000, 100));
        assert_eq!(b.queued_samples(), 300);
    }

    /// Stream boundaries, the last block and control jobs are never shed; a block of another
    /// stream stops the shedding.
    #[test]
    fn stream_starts_ends_and_control_jobs_are_kept() {
        let b = Backlog::new(100, 1_000_000);
        let mut last = block(1, 0, 100);
        last.end_of_stream = true;
        b.push_block(last);
        b.push_block(block(2, 0, 100));
        b.push(Job::TimeOut);
        b.push_block(block(2, 100, 100));
        b.push_block(block(2, 200, 100));
        // Stream 1's last block, stream 2's first, the timeout: none can go; the block after
        // the timeout can.
        assert_eq!(b.losses().shed_samples, 100);
        assert_eq!(blocks(&b), vec![(1, 0, 0), (2, 0, 0), (2, 200, 100)]);
        // Index 0 again (a restarted source) is a boundary too.
        let b = Backlog::new(100, 1_000_000);
        b.push_block(block(3, 500, 100));
        b.push_block(block(3, 0, 100));
        b.push_block(block(3, 100, 100));
        assert_eq!(blocks(&b), vec![(3, 500, 0), (3, 0, 0), (3, 100, 0)]);
    }

    /// With shedding off the queue still holds at most `cap` samples: the newest is refused.
    #[test]
    fn a_full_queue_refuses_the_newest() {
        let b = Backlog::new(0, 250);
        let r: Vec<bool> = (0..4).map(|k| b.push_block(block(1, k * 100, 100)).refused).collect();
        assert_eq!(r, vec![false, false, true, true]);
        let l = b.losses();
        assert_eq!((l.shed_samples, l.refused_samples, l.refused_blocks), (0, 200, 2));
        assert_eq!(b.queued_samples(), 200);
    }

    /// `Stop` goes before anything queued, and `pop` waits for a job from another thread.
    #[test]
    fn stop_jumps_the_queue_and_pop_waits() {
        let b = std::sync::Arc::new(Backlog::new(0, 1000));
        b.push_block(block(1, 0, 10));
        b.push(Job::Stop);
        assert!(matches!(b.pop(), Job::Stop));
        let b = std::sync::Arc::new(Backlog::new(0, 1000));
        let waiter = {
            let b = b.clone();
            std::thread::spawn(move || matches!(b.pop(), Job::TimeOut))
        };
        std::thread::sleep(std::time::Duration::from_millis(20));
        b.push(Job::TimeOut);
        assert!(waiter.join().unwrap());
    }
}
