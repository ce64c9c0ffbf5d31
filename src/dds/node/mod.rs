//! The DDS side of `quadsim run` (ros2-client): one thread that owns the node, publishes what
//! the loop queues, takes each vehicle's commands, serves `~/reset`, `~/step`, the parameter
//! and Simulation Interfaces services, the `~/simulate_steps` action and each fleet vehicle's
//! `/<name>/reset`, and makes (or
//! drops) a vehicle's endpoints when one is spawned (or deleted). Nothing here runs on the loop
//! thread: `publish()` and `take()` cost microseconds and a stalled reliable reader could
//! otherwise block the loop.
//!
//! In parts: `thread` starts and stops the thread, `entities` makes the node's writers,
//! readers and servers, `frames` publishes each tick's frame, `calls` holds the
//! `Service` trait and the table of pending replies that `families`'
//! services go through, `action` the `SimulateSteps` action, `event_loop` runs them all on a poll whose readiness `ready`
//! keeps per reader; `drain` bounds each reader's share of a pass, `realtime` sets up the
//! thread's scheduling and `report` counts what it did.

mod action;
mod calls;
mod drain;
mod entities;
mod event_loop;
mod families;
mod frames;
mod ready;
mod realtime;
mod report;
mod thread;

pub use crate::dds::error::{DdsCause, NodeError};
pub use crate::dds::names::{absolute_namespace, domain_from_env, NodeIdentity};
pub use crate::dds::options::WriterFlow;
pub use entities::{Endpoints, WireCommand};
pub use realtime::DdsRealtime;
pub use report::{DdsReport, Handoff};
pub use thread::{spawn, DdsThread, TEARDOWN_GRACE};
