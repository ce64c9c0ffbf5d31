//! The recording as a [`Sink`]: each frame's messages (the input events among them) pushed into
//! the [`SessionLog`]'s batch and handed to the writer thread as [`Flush`] says, spawned
//! vehicles' channels added, the recorder's figures reported for /diagnostics, and the file
//! finished with the session's summary when the sink is closed.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::sync::{Arc, Mutex};

use super::{RecordError, RecordStats, RecorderWatch, SessionLog};
use crate::config::QosParams;
use crate::engine::{Health, RecorderHealth};
use crate::ros::topics::Topics;
use crate::sink::{Frame, Sink};

/// When the recorder sink hands its batch to the writer thread.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flush {
    /// Every `ticks` ticks, without waiting (a full queue drops the batch, counted), closing
    /// the chunk: real time, where a crash loses at most what came after.
    EveryNow { ticks: u64 },
    /// Every `ticks` ticks, waiting for room: sim-time modes, where time waits for the recorder.
    Every { ticks: u64 },
    /// Whenever `messages` are pending, waiting: offline runs.
    Pending { messages: usize },
}

/// How a closed recording ended, for whoever started it.
pub type Closed = Arc<Mutex<Option<Result<RecordStats, RecordError>>>>;

/// The MCAP recorder as a sink.
pub struct McapSink<W: Write + Seek + Send + 'static> {
    /// `None` once closed.
    log: Option<SessionLog<W>>,
    flush: Flush,
    /// The QoS a spawned vehicle's channels are offered with.
    qos: QosParams,
    failed: bool,
    scratch: Vec<u8>,
    watch: RecorderWatch,
    /// Where [`Sink::close`] leaves the result.
    closed: Closed,
}

impl<W: Write + Seek + Send + 'static> McapSink<W> {
    pub fn new(log: SessionLog<W>, flush: Flush, qos: QosParams) -> Self {
        McapSink {
            watch: log.watch(),
            log: Some(log),
            flush,
            qos,
            failed: false,
            scratch: Vec::new(),
            closed: Closed::default(),
        }
    }

    /// Where the result goes when the sink is closed (read it after [`Sink::close`]).
    pub fn closed(&self) -> Closed {
        self.closed.clone()
    }

    /// Whether handing over to the writer has failed (it stopped); nothing is recorded after.
    pub fn failed(&self) -> bool {
        self.failed
    }

    pub fn watch(&self) -> RecorderWatch {
        self.watch.clone()
    }

    /// Finishes the file with the closing statistics `stats`; the writer back.
    pub fn finish(
        mut self,
        stats: BTreeMap<String, String>,
    ) -> Result<(W, RecordStats), RecordError> {
        match self.log.take() {
            Some(l) => l.finish(stats),
            None => Err(RecordError::Io(std::io::Error::other(
                "the recording was closed",
            ))),
        }
    }
}

impl<W: Write + Seek + Send + 'static> Sink for McapSink<W> {
    fn frame(&mut self, f: &Frame<'_>) {
        let Some(log) = self.log.as_mut() else {
            return;
        };
        f.each(&mut self.scratch, |topic, v, t, data| {
            log.push_cdr(topic, v, t, data)
        });
        if self.failed {
            return;
        }
        let tick = f.out.tick;
        let r = match self.flush {
            Flush::EveryNow { ticks } if tick.is_multiple_of(ticks) => log.hand_over_now(),
            Flush::Every { ticks } if tick.is_multiple_of(ticks) => log.hand_over(),
            Flush::Pending { messages } if log.pending() >= messages => log.hand_over(),
            _ => Ok(()),
        };
        if r.is_err() {
            self.failed = true;
            log::error!(
                "the recorder failed at tick {tick}; the loop keeps running without recording"
            );
        }
    }

    fn add_vehicle(&mut self, topics: &Topics) -> Result<(), String> {
        let log = self.log.as_mut().ok_or("the recording is closed")?;
        log.add_vehicle(topics, &self.qos)
            .map_err(|e| format!("not recorded ({e})"))
    }

    fn health<'s>(&'s self, h: &mut Health<'s>) {
        let (written, bytes) = self.log.as_ref().map_or((0, 0), SessionLog::written);
        h.recorder = RecorderHealth {
            written,
            dropped: self.log.as_ref().map_or(0, |l| l.dropped().messages),
            bytes,
            failed: self.failed,
            error: self.watch.error().unwrap_or_default(),
        };
    }

    fn close(&mut self, summary: &BTreeMap<String, String>) {
        if let Some(log) = self.log.take() {
            let r = log.finish(summary.clone()).map(|(_, s)| s);
            if let Ok(mut slot) = self.closed.lock() {
                *slot = Some(r);
            }
        }
    }
}
