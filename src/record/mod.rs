//! Session recording: rosbag2-compatible MCAP (profile `ros2`, `ros2msg` schemas, CDR messages,
//! `offered_qos_profiles`, statistics, chunk and message indexes) that `ros2 bag`, Foxglove and
//! the Python readers open as it is.

mod salvage;
mod session;
mod thread;
mod writer;

pub use salvage::{salvage, SalvageReport};
pub use session::{Dropped, Extras, SessionLog};
pub use thread::{Batch, RecorderThread, WriterGone};
pub use writer::{ChannelId, RecordError, RecordStats, Recorder};
