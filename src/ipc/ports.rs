//! The loop's ports: its input subscribers (made on the loop's own
//! thread: iceoryx2's `ipc` ports are not `Send`), the bounded channel to
//! the publisher thread, and the buffers reserved for snapshots and
//! topologies. What they do inside a tick is [`super::outlet`]'s.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use crossbeam_channel::{Receiver, Sender};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::error::{FinishError, PortError, PortsError};
use super::nudge::Nudge;
use super::publisher::{Out, PublisherSide, TopologyPublisherSide, publish_thread};
use super::services::{self, Factory};
use super::topology::{self, TopologyBuffer};
use super::{IpcOptions, msg, node};
use crate::cut::surface::TopologyScan;
use crate::rt::OutletCounts;
use crate::rt::stats::TickRecord;

/// Topology buffers reserved at start-up: one being filled by the loop,
/// one with the publisher thread.
pub const TOPOLOGY_POOL: usize = 2;
/// Voxels a topology pass gathers per tick by default (and an eighth as
/// many elements).
pub const TOPOLOGY_CHUNK: u32 = 2048;
/// Snapshot buffers reserved at start-up and cycled between the loop and
/// the publisher thread.
pub const SNAPSHOT_BUFFERS: usize = 3;
/// Room in the channel of samples to the publisher thread.
pub const OUT_CAPACITY: usize = 4096;

/// The loop's side of the topology: a pass under way and its buffer.
pub(super) struct TopologyOut {
    pub scan: TopologyScan,
    pub buf: Option<TopologyBuffer>,
    pub free: Receiver<TopologyBuffer>,
    pub chunk: u32,
    /// Set by the publisher thread when it could not publish a topology:
    /// the loop gathers again, even if the tissue is still.
    pub retry: Arc<AtomicBool>,
    pub start_tick: u64,
    pub dims: [u32; 3],
    pub voxel_size: f32,
    pub max_level: u32,
}

/// The loop's ports: its inputs, and the way out to the publisher thread.
pub struct Ports {
    _node: Node<ipc::Service>,
    pub(super) services: (Factory<msg::Pose>, Factory<msg::Control>),
    pub(super) pose: Subscriber<ipc::Service, msg::Pose, ()>,
    pub(super) control: Subscriber<ipc::Service, msg::Control, ()>,
    out: Sender<Out>,
    pub(super) free: Receiver<Box<[f32]>>,
    publisher: Option<std::thread::JoinHandle<OutletCounts>>,
    /// The publisher thread, unparked after each tick's hand-over.
    pub(super) wake: std::thread::Thread,
    pub(super) snapshot_every: u32,
    /// Per tool id, the last mode its poses asked for.
    pub(super) last_mode: [u8; crate::rt::TOOL_CAPACITY],
    /// Per tool id, the `seq` and `timestamp_ns` of its newest pose
    /// received: what its next feedback answers.
    pub(super) answers: [(u64, u64); crate::rt::TOOL_CAPACITY],
    /// Per tool id, the frame its poses arrive in and its feedback goes
    /// back in (`tool.device_frame`, or each of `tools`'s).
    pub(super) frames: [super::DeviceFrame; crate::rt::TOOL_CAPACITY],
    /// A snapshot buffer whose hand-over failed, used first next time.
    pub(super) spare: Option<Box<[f32]>>,
    pub(super) topology: Option<TopologyOut>,
    /// A tracker registered on the pose service whose poses do not come:
    /// the loop's side of its connection may have failed, which iceoryx2
    /// does not try again by itself; the publisher thread then nudges the
    /// input services' subscribers (this thread's) with a publisher of
    /// its own, made and dropped there.
    pub(super) pose_nudge: Nudge,
    pub(super) nudge_inputs: Arc<AtomicBool>,
    pub counts: OutletCounts,
}

impl Ports {
    /// Opens the services: the input ports on the calling thread (the
    /// loop's), the output ports on a publisher thread started here. The
    /// model's vertex capacity sizes the snapshot buffers, the topology's
    /// capacities the topology buffers.
    pub fn new(
        opts: &IpcOptions,
        model: &crate::model::Model,
        topology: &crate::tissue::Topology,
    ) -> Result<Ports, PortsError> {
        let max_vertices = model.vertex_capacity();
        let node = node(opts, "grm-run")?;
        let p = opts.prefix.as_str();
        let s_pose = services::pose(&node, p)?;
        let s_control = services::control(&node, p)?;
        let port = |service| move |source| PortError::Subscriber { service, source };
        let pose = s_pose.subscriber_builder().create().map_err(port("pose"))?;
        let control = (s_control.subscriber_builder().create()).map_err(port("control"))?;
        let (out, out_rx) = crossbeam_channel::bounded(OUT_CAPACITY);
        let (free_tx, free) = crossbeam_channel::bounded(SNAPSHOT_BUFFERS);
        if opts.snapshot_every > 0 {
            for _ in 0..SNAPSHOT_BUFFERS {
                let _ = free_tx.send(vec![0f32; 6 * max_vertices.max(1)].into_boxed_slice());
            }
        }
        let (topology, topology_side) = if opts.topology_chunk > 0 {
            let (topo_tx, topo_free) = crossbeam_channel::bounded(TOPOLOGY_POOL);
            let room = topology.topology_room();
            for _ in 0..TOPOLOGY_POOL {
                let _ = topo_tx.send(TopologyBuffer::new(room));
            }
            let t = TopologyOut {
                scan: TopologyScan::default(),
                buf: None,
                free: topo_free,
                chunk: opts.topology_chunk,
                retry: Default::default(),
                start_tick: 0,
                dims: topology.dims(),
                voxel_size: topology.voxel_size() as f32,
                max_level: topology.max_level() as u32,
            };
            // Room in shared memory for the topology now, with a margin;
            // the publisher thread grows it if the tissue outgrows it.
            let side = TopologyPublisherSide {
                initial_words: topology::words(topology.topology_size()) * 5 / 4,
                free: topo_tx,
                retry: t.retry.clone(),
            };
            (Some(t), Some(side))
        } else {
            (None, None)
        };
        // The publisher thread makes its own node and ports; it says when
        // they are ready, so that nothing the loop sends is lost to them.
        let (ready, ready_rx) = crossbeam_channel::bounded(1);
        let nudge_inputs = Arc::new(AtomicBool::new(false));
        let side = PublisherSide {
            opts: opts.clone(),
            max_vertices,
            topology: topology_side,
            rx: out_rx,
            free: free_tx,
            ready,
            nudge_inputs: nudge_inputs.clone(),
        };
        let publisher = std::thread::Builder::new()
            .name("grm-ipc-out".into())
            .spawn(move || publish_thread(side))
            .map_err(PortsError::Spawn)?;
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(e),
            Err(_) => return Err(PortsError::PublisherGone),
        }
        let wake = publisher.thread().clone();
        Ok(Ports {
            _node: node,
            wake,
            services: (s_pose, s_control),
            pose,
            control,
            out,
            free,
            publisher: Some(publisher),
            snapshot_every: opts.snapshot_every,
            last_mode: [msg::MODE_KEEP; crate::rt::TOOL_CAPACITY],
            answers: [(0, 0); crate::rt::TOOL_CAPACITY],
            frames: [super::DeviceFrame::default(); crate::rt::TOOL_CAPACITY],
            spare: None,
            topology,
            pose_nudge: Nudge::default(),
            nudge_inputs,
            counts: OutletCounts::default(),
        })
    }

    /// Hands `o` to the publisher thread; what it could not take is given
    /// back (and counted as dropped).
    pub(super) fn hand(&mut self, o: Out) -> Option<Out> {
        use crossbeam_channel::TrySendError::{Disconnected, Full};
        match self.out.try_send(o) {
            Ok(()) => None,
            Err(Full(o) | Disconnected(o)) => {
                self.counts.dropped += 1;
                Some(o)
            }
        }
    }

    /// Sends the last record (it had no next tick to carry it), waits for
    /// the publisher thread, and adds up what both sides did.
    pub fn finish(&mut self, last: Option<&TickRecord>) -> Result<OutletCounts, FinishError> {
        if let Some(r) = last {
            let _ = self.hand(Out::Stats(*r));
        }
        // Closing the channel ends the publisher thread once it is empty.
        let (dead, _) = crossbeam_channel::bounded(1);
        drop(std::mem::replace(&mut self.out, dead));
        self.wake.unpark();
        let out = match self.publisher.take() {
            Some(h) => h.join().map_err(|_| FinishError::PublisherPanicked)?,
            None => OutletCounts::default(),
        };
        let mut c = self.counts;
        c.published += out.published;
        c.dropped += out.dropped;
        c.snapshots = out.snapshots;
        c.topologies = out.topologies;
        self.counts = c;
        Ok(c)
    }
}
