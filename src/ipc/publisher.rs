//! The publisher thread: its own node and output ports (iceoryx2 0.10
//! allocates a small shared state for every sample it loans, so sending
//! is done here, off the loop's thread). It sends what the loop hands it
//! over a bounded channel, gives snapshot and topology buffers back, and
//! nudges publishers that reach fewer subscribers than are registered.
//!
//! It parks when the channel is empty; the loop unparks it once a tick,
//! after its hand-over (`std::thread::Thread::unpark`: no allocation, no
//! lock, and a system call (one futex wake) only when this thread is
//! parked, which between ticks it usually is). After each feedback sample
//! and each snapshot it notifies `<prefix>/events`
//! ([`super::FEEDBACK_EVENT`], [`super::SNAPSHOT_EVENT`]); the notifier's
//! system calls are this thread's, never the loop's.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, TryRecvError};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use super::error::{PortError, PortsError};
use super::nudge::{Nudge, nudge_publishers, nudge_subscribers};
use super::topology::TopologyBuffer;
use super::{IpcOptions, msg, node, services};
use crate::rt::OutletCounts;
use crate::rt::stats::TickRecord;

/// How often the publisher thread looks for new topology subscribers,
/// and the longest it stays parked without a hand-over.
const TOPOLOGY_CONNECT: Duration = Duration::from_millis(10);

/// A sample on its way from the loop to the publisher thread.
pub(super) enum Out {
    Stats(TickRecord),
    Feedback(msg::Feedback),
    /// A buffer of six planes of `stride` floats: rest x, y, z, then
    /// displacement x, y, z, of the first `header.vertices` vertices (the
    /// loop copies planes, the publisher thread interleaves).
    Snapshot(msg::SnapshotHeader, Box<[f32]>),
    /// A topology's records.
    Topology(msg::TopologyHeader, TopologyBuffer),
}

/// What the publisher thread needs to know of the topology buffers.
pub(super) struct TopologyPublisherSide {
    /// Room in shared memory for a topology at first.
    pub initial_words: usize,
    pub free: Sender<TopologyBuffer>,
    /// Set when a topology could not be published: the loop gathers again.
    pub retry: Arc<AtomicBool>,
}

/// What the loop's side gives the publisher thread.
pub(super) struct PublisherSide {
    pub opts: IpcOptions,
    pub max_vertices: usize,
    pub topology: Option<TopologyPublisherSide>,
    pub rx: Receiver<Out>,
    pub free: Sender<Box<[f32]>>,
    /// Told once the ports are made, or why they could not be.
    pub ready: Sender<Result<(), PortsError>>,
    /// Set by the loop: nudge the input services' subscribers.
    pub nudge_inputs: Arc<AtomicBool>,
}

/// The publisher thread's body: sends until the loop's side of the
/// channel is closed, and says what it did.
pub(super) fn publish_thread(side: PublisherSide) -> OutletCounts {
    // Started from the loop's thread, this one inherited its pinning and
    // SCHED_FIFO: give both up, so that it never holds the loop's CPU.
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: a valid sched_param; pid 0 is this thread.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    let _ = crate::rt::pin_to_cpus(0..crate::rt::cpu_count());
    let PublisherSide {
        opts,
        max_vertices,
        topology,
        rx,
        free,
        ready,
        nudge_inputs,
    } = side;
    let made = (|| -> Result<_, PortsError> {
        let node = node(&opts, "grm-run-out")?;
        let p = opts.prefix.as_str();
        let s_stats = services::stats(&node, p)?;
        let s_feedback = services::feedback(&node, p)?;
        let s_snapshot = services::snapshot(&node, p)?;
        let inputs = (services::pose(&node, p)?, services::control(&node, p)?);
        let port = |service| move |source| PortError::Publisher { service, source };
        let stats = s_stats
            .publisher_builder()
            .create()
            .map_err(port("stats"))?;
        let feedback = (s_feedback.publisher_builder().create()).map_err(port("feedback"))?;
        let s_events = services::events(&node, p)?;
        let events = (s_events.notifier_builder().create()).map_err(PortError::Notifier)?;
        let snapshot = s_snapshot
            .publisher_builder()
            .initial_max_slice_len(3 * max_vertices.max(1))
            .create()
            .map_err(port("snapshot"))?;
        let topo = match &topology {
            Some(t) => {
                let s = services::topology(&node, p)?;
                let port = s
                    .publisher_builder()
                    .initial_max_slice_len(t.initial_words.max(1))
                    .allocation_strategy(AllocationStrategy::PowerOfTwo)
                    .max_loaned_samples(1)
                    .create()
                    .map_err(port("topology"))?;
                Some((s, port))
            }
            None => None,
        };
        Ok((
            node,
            (s_stats, s_feedback, s_snapshot, inputs, s_events),
            stats,
            feedback,
            snapshot,
            topo,
            events,
        ))
    })();
    let (_node, services, stats, feedback, snapshot, topo, events) = match made {
        Ok(m) => {
            let _ = ready.send(Ok(()));
            m
        }
        Err(e) => {
            // The loop's side returns it from `Ports::new`.
            let _ = ready.send(Err(e));
            return OutletCounts::default();
        }
    };
    let mut c = OutletCounts::default();
    let mut connected = Instant::now();
    // Per output publisher: does it reach fewer subscribers than are
    // registered? Then a connection failed, and it is nudged.
    let mut nudges = [Nudge::default(); 3];
    let short = |n: usize, subscribers: usize| n < subscribers;
    loop {
        if nudge_inputs.swap(false, Relaxed) {
            nudge_subscribers(&services.3.0);
            nudge_subscribers(&services.3.1);
        }
        // A subscriber that joined since the last topology gets the latest
        // (the history) once the publisher updates its connections, which
        // sending does; between topologies it is done here, every 10 ms.
        if let Some((_, port)) = &topo
            && connected.elapsed() >= TOPOLOGY_CONNECT
        {
            let _ = port.update_connections();
            connected = Instant::now();
        }
        let o = match rx.try_recv() {
            Ok(o) => o,
            Err(TryRecvError::Empty) => {
                // An unpark that came since the look is kept: this returns
                // at once.
                std::thread::park_timeout(TOPOLOGY_CONNECT);
                continue;
            }
            Err(TryRecvError::Disconnected) => {
                // The loop has ended: a subscriber that joined since the
                // last update still gets the latest topology.
                if let Some((_, port)) = &topo {
                    let _ = port.update_connections();
                }
                break;
            }
        };
        let sent = match o {
            Out::Stats(r) => {
                let n = stats.send_copy(r);
                let subs = services.0.dynamic_config().number_of_subscribers();
                if nudges[0].check(n.is_ok_and(|n| short(n, subs)), Instant::now()) {
                    nudge_publishers(&services.0);
                }
                n.is_ok()
            }
            Out::Feedback(f) => {
                let n = feedback.send_copy(f);
                let subs = services.1.dynamic_config().number_of_subscribers();
                if nudges[1].check(n.is_ok_and(|n| short(n, subs)), Instant::now()) {
                    nudge_publishers(&services.1);
                }
                let _ = events.notify_with_custom_event_id(EventId::new(services::FEEDBACK_EVENT));
                n.is_ok()
            }
            Out::Snapshot(h, buf) => {
                let nv = h.vertices as usize;
                let stride = buf.len() / 6;
                let plane = |k: usize| &buf[k * stride..k * stride + nv];
                let (rest, u) = (
                    [plane(0), plane(1), plane(2)],
                    [plane(3), plane(4), plane(5)],
                );
                let ok = match snapshot.loan_slice_uninit(3 * nv) {
                    Ok(mut s) => {
                        *s.user_header_mut() = h;
                        let s = s.write_from_fn(|i| {
                            let (v, c) = (i / 3, i % 3);
                            rest[c][v] + u[c][v]
                        });
                        let n = s.send();
                        let subs = services.2.dynamic_config().number_of_subscribers();
                        if nudges[2].check(n.is_ok_and(|n| short(n, subs)), Instant::now()) {
                            nudge_publishers(&services.2);
                        }
                        n.is_ok()
                    }
                    Err(_) => false,
                };
                let _ = free.try_send(buf);
                if ok {
                    c.snapshots += 1;
                    let _ =
                        events.notify_with_custom_event_id(EventId::new(services::SNAPSHOT_EVENT));
                }
                ok
            }
            Out::Topology(mut h, buf) => {
                let (Some((_, port)), Some(t)) = (&topo, &topology) else {
                    continue;
                };
                let (elements, faces) = (buf.elements(), buf.faces());
                let ew = elements.len();
                h.version = c.topologies + 1;
                let ok = match port.loan_slice_uninit(ew + faces.len()) {
                    Ok(mut s) => {
                        *s.user_header_mut() = h;
                        let s =
                            s.write_from_fn(|i| if i < ew { elements[i] } else { faces[i - ew] });
                        s.send().is_ok()
                    }
                    Err(_) => false,
                };
                let _ = t.free.try_send(buf);
                if ok {
                    c.topologies += 1;
                } else {
                    // Not published: the loop gathers it again.
                    t.retry.store(true, Relaxed);
                }
                ok
            }
        };
        if sent {
            c.published += 1;
        } else {
            c.dropped += 1;
        }
    }
    c
}
