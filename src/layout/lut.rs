//! The multi-layer look-up table (paper §3.1): one layer per level, each
//! indexed by aligned block, holding the element that lives in that block
//! (or none). A voxel's element is found by probing its block on each
//! layer; a point's elements are the elements of the voxels around it
//! (each group of them with its own vertex there, see `groups.rs`).
//! Splitting an element later touches two layers at one block each.

use super::{ElementId, VertexId};

/// "No element" / "no vertex", as [`Layer::set`] and [`Lut::set_vertex`]
/// take it.
pub const NONE: u32 = u32::MAX;

// Cells store `id + 1`, so that "none" is 0 and a new table is zeroed
// memory, which the OS hands out lazily instead of being written twice.
#[inline]
fn encode(id: u32) -> u32 {
    id.wrapping_add(1)
}

#[inline]
fn decode(cell: u32) -> Option<u32> {
    cell.checked_sub(1)
}

/// One layer: the blocks of side 2^level.
#[derive(Debug, Clone)]
pub struct Layer {
    /// Blocks per axis: `ceil(dims / 2^level)`.
    pub dims: [u32; 3],
    cells: Vec<u32>,
}

impl Layer {
    fn new(dims: [u32; 3]) -> Self {
        let n = dims.iter().map(|&d| d as usize).product();
        Self {
            dims,
            cells: vec![0; n],
        }
    }

    #[inline]
    fn index(&self, b: [u32; 3]) -> Option<usize> {
        let [x, y, z] = self.dims;
        (b[0] < x && b[1] < y && b[2] < z)
            .then(|| b[0] as usize + x as usize * (b[1] as usize + y as usize * b[2] as usize))
    }

    /// The element of block `b`, if any.
    #[inline]
    pub fn get(&self, b: [u32; 3]) -> Option<ElementId> {
        self.index(b).and_then(|i| decode(self.cells[i]))
    }

    /// Sets (or with [`NONE`] clears) the element of block `b`.
    pub fn set(&mut self, b: [u32; 3], e: u32) {
        if let Some(i) = self.index(b) {
            self.cells[i] = encode(e);
        }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.cells.len() * 4
    }
}

/// The layers and the vertex grid.
#[derive(Debug, Clone)]
pub struct Lut {
    layers: Vec<Layer>,
    /// Lattice points per axis: voxel dims + 1.
    lattice: [u32; 3],
    vertex: Vec<u32>,
}

impl Lut {
    /// Empty layers 0..=max_level and an empty vertex grid for a grid of
    /// `dims` voxels.
    pub fn new(dims: [u32; 3], max_level: u8) -> Self {
        let layers = (0..=max_level as u32)
            .map(|l| Layer::new(dims.map(|d| d.div_ceil(1 << l))))
            .collect();
        let lattice = dims.map(|d| d + 1);
        let n = lattice.iter().map(|&d| d as usize).product();
        Self {
            layers,
            lattice,
            vertex: vec![0; n],
        }
    }

    /// Layer `level`.
    pub fn layer(&self, level: u8) -> &Layer {
        &self.layers[level as usize]
    }

    /// Layer `level`, for updates.
    pub fn layer_mut(&mut self, level: u8) -> &mut Layer {
        &mut self.layers[level as usize]
    }

    /// Number of layers (max level + 1).
    pub fn levels(&self) -> usize {
        self.layers.len()
    }

    #[inline]
    fn lattice_index(&self, p: [u32; 3]) -> Option<usize> {
        let [x, y, z] = self.lattice;
        (p[0] < x && p[1] < y && p[2] < z)
            .then(|| p[0] as usize + x as usize * (p[1] as usize + y as usize * p[2] as usize))
    }

    /// The (first) vertex at lattice point `p`, if there is one; a point
    /// with several groups has its other vertices right after it
    /// ([`crate::layout::Layout::vertices_at`]).
    #[inline]
    pub fn vertex_at(&self, p: [u32; 3]) -> Option<VertexId> {
        self.lattice_index(p).and_then(|i| decode(self.vertex[i]))
    }

    /// Sets (or with [`NONE`] clears) the vertex at lattice point `p`.
    pub fn set_vertex(&mut self, p: [u32; 3], v: u32) {
        if let Some(i) = self.lattice_index(p) {
            self.vertex[i] = encode(v);
        }
    }

    /// Lattice points per axis.
    pub fn lattice_dims(&self) -> [u32; 3] {
        self.lattice
    }

    /// Lattice points (x-fastest index) that hold a vertex, ascending.
    pub(super) fn marked_points(&self) -> impl Iterator<Item = usize> + '_ {
        self.vertex
            .iter()
            .enumerate()
            .filter_map(|(i, &c)| (c != 0).then_some(i))
    }

    /// Bytes held by all layers and the vertex grid.
    pub fn bytes(&self) -> usize {
        self.layers.iter().map(Layer::bytes).sum::<usize>() + self.vertex.len() * 4
    }
}
