//! A loop and its shared-memory options as the IPC tests make them (one
//! place, so the tests differ only in what they check).

use grm::config::Scene;
use grm::ipc::IpcOptions;
use grm::rt::{ClockKind, Controls, Sim, SimOptions};

/// A loop of `scene` on `clock`, with no scripted tool.
pub fn sim_on(scene: &Scene, clock: ClockKind) -> (Sim, Controls) {
    Sim::new(
        scene,
        SimOptions {
            clock,
            ..SimOptions::default()
        },
    )
    .unwrap()
}

/// The services of test `test`: their own prefix and file prefix, so
/// parallel tests never meet.
pub fn ipc_options(test: &str, snapshot_every: u32, topology_chunk: u32) -> IpcOptions {
    IpcOptions {
        prefix: format!("grm-test/{test}"),
        file_prefix: Some(format!("grmt_{test}_")),
        snapshot_every,
        topology_chunk,
    }
}
