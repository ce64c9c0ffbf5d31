//! The recorder on its own thread: producers serialize messages into [`Batch`]es (or copy in
//! bytes already serialized) and hand them over a bounded queue, so compression and disk I/O
//! never run on the producer's thread. The writer hands each batch back emptied, over a second
//! bounded queue ([`RecorderThread::spare`]): a producer that reuses them allocates nothing in
//! steady state.

use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Condvar, Mutex, OnceLock, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use super::{ChannelId, RecordError, RecordStats, Recorder};
use crate::ros::msgs::to_cdr;
use crate::time::Stamp;

#[derive(Clone, Copy, Debug)]
struct Entry {
    ch: ChannelId,
    log_time: Stamp,
    publish_time: Stamp,
    end: usize,
}

/// Serialized messages on their way to the recorder: one buffer, no allocation per message once
/// its buffers have grown to a batch's size (reuse one: [`Batch::clear`] keeps them).
#[derive(Debug, Default)]
pub struct Batch {
    entries: Vec<Entry>,
    data: Vec<u8>,
    scratch: Vec<u8>,
}

impl Batch {
    /// Serializes `msg` as CDR, logged and published at `t`.
    pub fn push<T: Serialize>(&mut self, ch: ChannelId, t: Stamp, msg: &T) {
        let mut s = std::mem::take(&mut self.scratch);
        to_cdr(msg, &mut s);
        self.push_raw(ch, t, t, &s);
        self.scratch = s;
    }

    /// Adds a message already serialized as CDR (encapsulation header included: exactly what
    /// `ros::msgs::to_cdr` writes), logged and published at `t`.
    pub fn push_cdr(&mut self, ch: ChannelId, t: Stamp, cdr: &[u8]) {
        self.push_raw(ch, t, t, cdr);
    }

    /// Adds an already serialized message.
    pub fn push_raw(&mut self, ch: ChannelId, log_time: Stamp, publish_time: Stamp, data: &[u8]) {
        self.data.extend_from_slice(data);
        self.entries.push(Entry {
            ch,
            log_time,
            publish_time,
            end: self.data.len(),
        });
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Empties the batch, keeping its buffers.
    pub fn clear(&mut self) {
        self.entries.clear();
        self.data.clear();
    }

    fn write_to<W: Write + Seek>(&self, rec: &mut Recorder<W>) -> Result<(), RecordError> {
        let mut start = 0;
        for e in &self.entries {
            rec.write_raw(e.ch, e.log_time, e.publish_time, &self.data[start..e.end])?;
            start = e.end;
        }
        Ok(())
    }
}

enum Job {
    Batch(Batch),
    Metadata(String, BTreeMap<String, String>),
    Flush,
    /// Channels to add, in order (a vehicle spawned mid-session).
    Topics(Vec<NewTopic>),
}

/// A channel to add: (topic, type, QoS).
pub type NewTopic = (
    String,
    &'static crate::ros::schema::MsgType,
    crate::ros::qos::Qos,
);

/// The recorder's queue was closed because the writer thread failed; [`RecorderThread::finish`]
/// returns why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriterGone;

/// Room made in the queue: the writer counts each job it takes and wakes a producer waiting for
/// room. (A producer could wait in `SyncSender::send`, but std's channel allocates its waiter
/// the first time a thread waits there: a lockstep loop that first waits for the writer an hour
/// into its run would allocate in a tick. A mutex and condvar wait on a futex, allocation-free.)
#[derive(Debug, Default)]
struct Room {
    taken: Mutex<u64>,
    cv: Condvar,
}

impl Room {
    /// The writer took a job.
    fn made(&self) {
        *self.taken.lock().unwrap_or_else(PoisonError::into_inner) += 1;
        self.cv.notify_one();
    }

    fn taken(&self) -> u64 {
        *self.taken.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Waits until the writer has taken a job since it had taken `seen` (or a while has passed:
    /// a writer that stopped takes none, and the caller's next try finds the queue closed).
    fn wait_past(&self, seen: u64) {
        let taken = self.taken.lock().unwrap_or_else(PoisonError::into_inner);
        let _ = self
            .cv
            .wait_timeout_while(taken, Duration::from_millis(5), |t| *t == seen);
    }
}

/// A [`Recorder`] running on its own thread behind a bounded queue of batches.
pub struct RecorderThread<W: Write + Seek + Send + 'static> {
    tx: SyncSender<Job>,
    room: Arc<Room>,
    /// Batches the writer has emptied, for the producer to fill again.
    spare: Receiver<Batch>,
    join: JoinHandle<Result<(W, RecordStats), RecordError>>,
    progress: Arc<Progress>,
}

/// Written so far, updated by the writer thread after each job, and the writer's error once it
/// has failed.
#[derive(Debug, Default)]
struct Progress {
    messages: AtomicU64,
    bytes: AtomicU64,
    error: OnceLock<String>,
}

/// A look at a [`RecorderThread`] from any thread: what it has written and why it failed.
#[derive(Clone, Debug)]
pub struct RecorderWatch(Arc<Progress>);

impl RecorderWatch {
    /// The writer's error (with its causes), once it has failed.
    pub fn error(&self) -> Option<&str> {
        self.0.error.get().map(String::as_str)
    }
}

fn serve<W: Write + Seek>(
    rec: Recorder<W>,
    rx: Receiver<Job>,
    room: &Room,
    spare: SyncSender<Batch>,
    progress: &Progress,
) -> Result<(W, RecordStats), RecordError> {
    // `rx` outlives the error being set: a sender that sees the queue closed finds the error.
    let r = write_jobs(rec, &rx, room, &spare, progress);
    if let Err(e) = &r {
        let _ = progress.error.set(e.to_string());
    }
    r
}

fn write_jobs<W: Write + Seek>(
    mut rec: Recorder<W>,
    rx: &Receiver<Job>,
    room: &Room,
    spare: &SyncSender<Batch>,
    progress: &Progress,
) -> Result<(W, RecordStats), RecordError> {
    for job in rx {
        room.made();
        match job {
            Job::Batch(mut b) => {
                b.write_to(&mut rec)?;
                b.clear();
                // Full (the producer keeps enough) or gone (it finished): the batch is dropped.
                let _ = spare.try_send(b);
            }
            Job::Metadata(name, m) => rec.metadata(&name, m)?,
            Job::Flush => rec.flush()?,
            Job::Topics(topics) => {
                for (name, ty, qos) in topics {
                    rec.add_topic(&name, ty, &qos)?;
                }
            }
        }
        let s = rec.stats();
        progress.messages.store(s.messages, Ordering::Relaxed);
        progress.bytes.store(s.payload_bytes, Ordering::Relaxed);
    }
    rec.finish()
}

impl<W: Write + Seek + Send + 'static> RecorderThread<W> {
    /// Moves `rec` onto a new thread that accepts up to `depth` queued jobs.
    pub fn spawn(rec: Recorder<W>, depth: usize) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel(depth);
        // A pool of batches, all made here: more than can be away from the spare queue at once
        // (`depth` queued, one being written, one being filled), so that a producer always
        // finds one (taken in turn, each has grown to a batch's size after a round) and none
        // is ever dropped for want of room.
        let pool = depth + 3;
        let (spare_tx, spare) = sync_channel(pool);
        for _ in 0..pool {
            let _ = spare_tx.try_send(Batch::default());
        }
        let progress = Arc::new(Progress::default());
        let room = Arc::new(Room::default());
        let (p, r) = (progress.clone(), room.clone());
        let join = std::thread::Builder::new()
            .name("quadsim-recorder".into())
            .spawn(move || serve(rec, rx, &r, spare_tx, &p))?;
        Ok(RecorderThread {
            tx,
            room,
            spare,
            join,
            progress,
        })
    }

    /// A batch of the pool, emptied by the writer (its buffers kept), if one is waiting: one
    /// always is for a producer that takes one for each batch it hands over.
    pub fn spare(&self) -> Option<Batch> {
        self.spare.try_recv().ok()
    }

    /// (messages, payload bytes) written so far.
    pub fn progress(&self) -> (u64, u64) {
        (
            self.progress.messages.load(Ordering::Relaxed),
            self.progress.bytes.load(Ordering::Relaxed),
        )
    }

    pub fn watch(&self) -> RecorderWatch {
        RecorderWatch(self.progress.clone())
    }

    /// Queues a batch, waiting while the queue is full (offline runs lose nothing). Allocates
    /// nothing, waiting or not (see [`Room`]).
    pub fn send(&self, batch: Batch) -> Result<(), WriterGone> {
        self.send_job(Job::Batch(batch))
    }

    fn send_job(&self, mut job: Job) -> Result<(), WriterGone> {
        loop {
            let seen = self.room.taken();
            match self.tx.try_send(job) {
                Ok(()) => return Ok(()),
                Err(TrySendError::Disconnected(_)) => return Err(WriterGone),
                Err(TrySendError::Full(j)) => {
                    job = j;
                    self.room.wait_past(seen);
                }
            }
        }
    }

    /// Queues a batch without waiting; gives it back when the queue is full.
    pub fn try_send(&self, batch: Batch) -> Result<(), Result<Batch, WriterGone>> {
        self.tx.try_send(Job::Batch(batch)).map_err(|e| match e {
            TrySendError::Full(Job::Batch(b)) => Ok(b),
            _ => Err(WriterGone),
        })
    }

    /// Queues a metadata record.
    pub fn metadata(
        &self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), WriterGone> {
        self.send_job(Job::Metadata(name.to_string(), entries))
    }

    /// Queues channels to add (in order: their ids follow the existing channels').
    pub fn add_topics(&self, topics: Vec<NewTopic>) -> Result<(), WriterGone> {
        self.send_job(Job::Topics(topics))
    }

    /// Asks the writer to close its open chunk (crash safety).
    pub fn flush(&self) -> Result<(), WriterGone> {
        self.send_job(Job::Flush)
    }

    /// [`RecorderThread::flush`] without waiting; skipped when the queue is full (the next one
    /// will do).
    pub fn try_flush(&self) -> Result<(), WriterGone> {
        match self.tx.try_send(Job::Flush) {
            Ok(()) | Err(TrySendError::Full(_)) => Ok(()),
            Err(TrySendError::Disconnected(_)) => Err(WriterGone),
        }
    }

    /// Writes everything queued, finishes the file, and returns the writer and what was written
    /// (or the first error the writer met).
    pub fn finish(self) -> Result<(W, RecordStats), RecordError> {
        drop(self.tx);
        self.join
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::msgs::{PoseStamped, Vector3};
    use crate::ros::qos::Qos;
    use crate::ros::schema;
    use std::io::Cursor;

    #[test]
    fn batches_arrive_in_order_and_the_file_reads_back() {
        let mut rec = Recorder::new(Cursor::new(Vec::new())).unwrap();
        let pose = rec
            .add_topic("/quad/pose", &schema::POSE_STAMPED, &Qos::STATE)
            .unwrap();
        let th = RecorderThread::spawn(rec, 2).unwrap();
        for k in 0..10u64 {
            let mut b = Batch::default();
            for j in 0..100u64 {
                let mut m = PoseStamped::default();
                m.pose.position = Vector3 {
                    x: (k * 100 + j) as f64,
                    y: 0.0,
                    z: 0.0,
                };
                b.push(pose, Stamp::from_nanos(k * 100 + j), &m);
            }
            th.send(b).unwrap();
        }
        th.metadata("end", BTreeMap::from([("k".into(), "v".into())]))
            .unwrap();
        let (w, stats) = th.finish().unwrap();
        assert_eq!(stats.messages, 1000);
        let bytes = w.into_inner();
        let mut xs = Vec::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let p: PoseStamped = crate::ros::msgs::from_cdr(&m.data).unwrap();
            assert_eq!(m.log_time as f64, p.pose.position.x);
            assert_eq!(
                m.sequence as usize,
                xs.len() + 1,
                "numbered in the order written"
            );
            xs.push(p.pose.position.x);
        }
        assert_eq!(xs, (0..1000).map(|i| i as f64).collect::<Vec<_>>());
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.stats.unwrap().message_count, 1000);
    }

    /// A disk that fills up after `room` bytes.
    #[derive(Debug)]
    struct FullDisk {
        inner: Cursor<Vec<u8>>,
        room: usize,
    }
    impl Write for FullDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.inner.get_ref().len() + buf.len() > self.room {
                return Err(std::io::Error::other("no space left on device"));
            }
            self.inner.write(buf)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    impl Seek for FullDisk {
        fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
            self.inner.seek(pos)
        }
    }

    #[test]
    fn a_failing_writer_closes_the_queue_and_finish_reports_the_error() {
        let disk = FullDisk {
            inner: Cursor::new(Vec::new()),
            room: 64 * 1024,
        };
        let mut rec = Recorder::new(disk).unwrap();
        let pose = rec
            .add_topic("/quad/pose", &schema::POSE_STAMPED, &Qos::STATE)
            .unwrap();
        let th = RecorderThread::spawn(rec, 4).unwrap();
        let watch = th.watch();
        assert_eq!(watch.error(), None);
        let mut refused = false;
        for k in 0..10_000u64 {
            let mut b = Batch::default();
            b.push(pose, Stamp::from_nanos(k), &PoseStamped::default());
            th.flush().ok();
            if th.send(b).is_err() {
                refused = true;
                break;
            }
        }
        assert!(refused, "the queue stayed open after the disk filled");
        // Whoever sees the queue closed can already read why.
        assert!(watch.error().unwrap().contains("no space left"));
        let e = th.finish().map(|_| ()).unwrap_err();
        assert!(e.to_string().contains("no space left"), "{e}");
    }
}
