//! A scene's content hash: what a recording names its scene by, so that a
//! scene moved elsewhere is still found to be the same, and an edited one
//! is said to have changed.

use super::Scene;

/// FNV-1a, 64-bit: stable across runs, builds and machines.
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

impl Scene {
    /// The hash of everything that decides how the scene steps: the
    /// voxels (dimensions, size, every voxel's material code) and every
    /// checked parameter (materials, anchors, levels, capacity, model,
    /// tool, cutting, real-time keys and costs), as loaded — not its name
    /// or the file it came from. Floats enter by their shortest
    /// round-trip form, so equal values hash alike.
    pub fn content_hash(&self) -> u64 {
        let mut h = Fnv::new();
        let g = &self.grid;
        for d in g.dims() {
            h.bytes(&d.to_le_bytes());
        }
        h.bytes(&g.voxel_size().to_bits().to_le_bytes());
        h.bytes(g.cells());
        let params = format!(
            "{:?}|{:?}|{}|{:?}|{:?}|{:?}|{:?}|{:?}",
            self.materials,
            self.anchors,
            self.max_level,
            self.capacity,
            self.params,
            self.tool,
            self.cut,
            // The thread count changes no result (and its default is the
            // machine's): left out.
            crate::rt::RtParams {
                threads: 1,
                ..self.realtime
            }
        );
        h.bytes(params.as_bytes());
        // Tools beyond the one pushing tool: only then, so that a
        // single-tool scene keeps the hash it had before there were more.
        if self.tool_mode != crate::cut::ToolMode::Push || !self.more_tools.is_empty() {
            h.bytes(format!("|{:?}|{:?}", self.tool_mode, self.more_tools).as_bytes());
        }
        h.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_1a_gives_its_published_values() {
        let mut h = Fnv::new();
        h.bytes(b"");
        assert_eq!(h.0, 0xcbf2_9ce4_8422_2325);
        h.bytes(b"a");
        assert_eq!(h.0, 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn the_hash_follows_content_not_name_or_file() {
        let a = crate::config::demo().0;
        let mut b = a.clone();
        b.name = "elsewhere".into();
        b.file = "/moved/block.ron".into();
        assert_eq!(a.content_hash(), b.content_hash());
        b.materials[0].youngs_modulus *= 1.0 + 1e-12;
        assert_ne!(a.content_hash(), b.content_hash());
        let mut c = a.clone();
        let was = c.grid.cells()[0];
        c.grid.set([0, 0, 0], if was == 0 { 1 } else { 0 });
        assert_ne!(a.content_hash(), c.content_hash());
    }
}
