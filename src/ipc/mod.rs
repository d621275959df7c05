//! Shared memory (iceoryx2): the loop's streams out (stats, feedback,
//! snapshots, topologies) and its inputs in (tool poses, control), as
//! separate services under a prefix, so that trackers, viewers and
//! loggers in other processes attach without touching the loop's timing.
//!
//! The [`Ports`] plug into every tick as its [`crate::rt::Outlet`]: the
//! inputs are received on the loop's own thread (iceoryx2's `ipc` ports
//! are not `Send`), and what goes out is handed to a publisher thread
//! over bounded channels, since iceoryx2 0.10 allocates a small shared
//! state for every sample it loans. The publisher thread sleeps until the
//! loop's hand-over wakes it, and after sending feedback or a snapshot it
//! notifies the event service `<prefix>/events`, on which clients wait
//! instead of polling.
//!
//! - `frame`: the device's frame ([`DeviceFrame`]);
//! - [`services`]: the services with grm's settings, the node and the
//!   configuration (what client processes use too);
//! - `ports`: the loop's ports, made at start-up ([`Ports::new`]);
//! - `outlet`: what they do inside a tick ([`outlet`]);
//! - `publisher`: the publisher thread;
//! - `nudge`: connections iceoryx2 does not try again by itself
//!   ([`Nudge`]);
//! - [`topology`] and [`msg`]: the wire (`docs/ipc.md`);
//! - the errors, one enum per operation ([`NodeError`], [`ServiceError`],
//!   [`PortError`], [`PortsError`], [`FinishError`]).
//!
//! Every service has safe overflow: a slow subscriber loses its oldest
//! samples, and no publisher ever waits.

mod error;
mod frame;
pub mod msg;
mod nudge;
mod outlet;
mod ports;
mod publisher;
pub mod services;
pub mod topology;

pub use error::{FinishError, NodeError, PortError, PortsError, ServiceError};
pub use frame::DeviceFrame;
pub use nudge::{NUDGE_AFTER, NUDGE_MAX, Nudge, nudge_publishers, nudge_subscribers};
pub use outlet::{outlet, outlet_in_frame, outlet_in_frames};
pub use ports::{OUT_CAPACITY, Ports, SNAPSHOT_BUFFERS, TOPOLOGY_CHUNK, TOPOLOGY_POOL};
pub use services::{
    FEEDBACK_BUFFER, FEEDBACK_EVENT, INPUT_BUFFER, SNAPSHOT_BUFFER, SNAPSHOT_EVENT, STATS_BUFFER,
    TOPOLOGY_BUFFER, TOPOLOGY_SUBSCRIBERS, config, node, service_name,
};

/// Where the services are and how often snapshots go.
#[derive(Debug, Clone)]
pub struct IpcOptions {
    /// Service names are `<prefix>/stats`, `<prefix>/feedback`, … (the
    /// scene's name by default).
    pub prefix: String,
    /// iceoryx2's file prefix (default `iox2_`): processes with different
    /// ones never meet (each test uses its own).
    pub file_prefix: Option<String>,
    /// A snapshot every this many ticks (0: none).
    pub snapshot_every: u32,
    /// Voxels a topology pass gathers per tick, and an eighth as many
    /// elements (0: no topology).
    pub topology_chunk: u32,
}
