//! The gradational element layout (paper §2.3, DESIGN.md "Gradational
//! layout") and its multi-layer look-up table (§3.1).
//!
//! - Level-0 elements are single voxels: those on the surface (exposed
//!   through a face) and on material interfaces.
//! - A level-l element lives in one 2^l-aligned block and is the union of
//!   the octants (child blocks) its block keeps: an octant is handed down
//!   to finer elements when it is not whole or when an element two or more
//!   levels lower touches it through a face. So elements may be partial
//!   blocks, named by an 8-bit octant mask.
//! - An element's vertices are the lattice points on its closed boundary
//!   that are a corner of any element — its own or a neighbour's (hanging
//!   vertices) — so neighbours share every vertex they touch.
//! - A lattice point holds one vertex per group of the voxels around it:
//!   voxels joined through faces or by being in one element
//!   (`groups.rs`; the cutter follows the same rule). Bodies
//!   that touch only along an edge or at a corner get a vertex each there.
//!
//! [`build`] makes a [`Layout`] from a voxel grid; [`validate`] checks its
//! invariants; [`Summary`] is what `grm inspect` prints. The full voxel
//! model of the same volume is the layout built with `max_level = 0`
//! ([`build_voxel_model`]).

mod build;
mod corners;
pub(crate) mod groups;
mod levels;
pub mod lut;
mod options;
mod summary;
mod validate;

pub use build::{build, build_voxel_model};
pub(crate) use corners::corner_bits as corner_bits_of;
pub use lut::Lut;
pub use options::{Anchor, BuildOptions, Capacity, deepest_level};
pub use summary::{Summary, VerticesPerElement};
pub use validate::{Invariants, mass_error, mass_tolerance, validate};

/// Index of an element in a [`Layout`].
pub type ElementId = u32;
/// Index of a vertex in a [`Layout`].
pub type VertexId = u32;

/// Octant mask of a whole block (and of every level-0 element).
pub const WHOLE: u8 = 0xFF;

/// The element layout of a volume: elements (structure of arrays), their
/// vertex lists, the vertices, and the look-up table. Plain data.
#[derive(Debug, Clone)]
pub struct Layout {
    pub(crate) dims: [u32; 3],
    pub(crate) voxel_size: f64,
    pub(crate) max_level: u8,
    pub(crate) level: Vec<u8>,
    pub(crate) mask: Vec<u8>,
    pub(crate) block: Vec<[u32; 3]>,
    pub(crate) material: Vec<u8>,
    pub(crate) element_mass: Vec<f64>,
    /// CSR: element `e`'s vertices are `vert_list[vert_start[e]..vert_start[e+1]]`,
    /// ascending.
    pub(crate) vert_start: Vec<u32>,
    pub(crate) vert_list: Vec<VertexId>,
    pub(crate) position: Vec<[u32; 3]>,
    pub(crate) vertex_mass: Vec<f64>,
    pub(crate) fixed: Vec<bool>,
    pub(crate) lut: Lut,
    pub(crate) rounds: u32,
}

impl Layout {
    /// Grid size in voxels.
    pub fn dims(&self) -> [u32; 3] {
        self.dims
    }
    /// Voxel edge in metres.
    pub fn voxel_size(&self) -> f64 {
        self.voxel_size
    }
    /// Deepest level allowed when it was built.
    pub fn max_level(&self) -> u8 {
        self.max_level
    }
    /// Number of elements.
    pub fn element_count(&self) -> usize {
        self.level.len()
    }
    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.position.len()
    }
    /// Level of element `e`.
    pub fn level(&self, e: ElementId) -> u8 {
        self.level[e as usize]
    }
    /// Octant mask of element `e` ([`WHOLE`] for level 0).
    pub fn mask(&self, e: ElementId) -> u8 {
        self.mask[e as usize]
    }
    /// Block of element `e`, in blocks of its level.
    pub fn block(&self, e: ElementId) -> [u32; 3] {
        self.block[e as usize]
    }
    /// Material index of element `e`.
    pub fn material(&self, e: ElementId) -> u8 {
        self.material[e as usize]
    }
    /// Mass of element `e`, kg.
    pub fn element_mass(&self, e: ElementId) -> f64 {
        self.element_mass[e as usize]
    }
    /// Vertices of element `e`, ascending.
    pub fn vertices(&self, e: ElementId) -> &[VertexId] {
        let (a, b) = (self.vert_start[e as usize], self.vert_start[e as usize + 1]);
        &self.vert_list[a as usize..b as usize]
    }
    /// Lattice point of vertex `v` (voxel-corner coordinates).
    pub fn position(&self, v: VertexId) -> [u32; 3] {
        self.position[v as usize]
    }
    /// Lumped mass of vertex `v`, kg.
    pub fn vertex_mass(&self, v: VertexId) -> f64 {
        self.vertex_mass[v as usize]
    }
    /// True when vertex `v` is held by an anchor.
    pub fn is_fixed(&self, v: VertexId) -> bool {
        self.fixed[v as usize]
    }
    /// Number of fixed vertices.
    pub fn fixed_count(&self) -> usize {
        self.fixed.iter().filter(|&&f| f).count()
    }
    /// The look-up table.
    pub fn lut(&self) -> &Lut {
        &self.lut
    }
    /// Elements the layout has room for without allocating.
    pub fn element_capacity(&self) -> usize {
        self.level.capacity()
    }

    /// Vertices the layout has room for without allocating.
    pub fn vertex_capacity(&self) -> usize {
        self.position.capacity()
    }

    /// Heap bytes held by the layout (capacity, not just length).
    pub fn bytes(&self) -> usize {
        fn cap<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        cap(&self.level)
            + cap(&self.mask)
            + cap(&self.block)
            + cap(&self.material)
            + cap(&self.element_mass)
            + cap(&self.vert_start)
            + cap(&self.vert_list)
            + cap(&self.position)
            + cap(&self.vertex_mass)
            + cap(&self.fixed)
            + self.lut.bytes()
    }

    /// Alignment/gradation rounds the build took.
    pub fn build_rounds(&self) -> u32 {
        self.rounds
    }

    /// Number of voxels element `e` holds.
    pub fn element_voxels(&self, e: ElementId) -> u64 {
        let l = self.level(e);
        if l == 0 {
            1
        } else {
            self.mask(e).count_ones() as u64 * (1u64 << (3 * (l as u32 - 1)))
        }
    }

    /// True when element `e` holds voxel `p`.
    #[inline]
    pub fn contains(&self, e: ElementId, p: [u32; 3]) -> bool {
        let l = self.level(e) as u32;
        if p.map(|x| x >> l) != self.block(e) {
            return false;
        }
        l == 0 || self.mask(e) & (1 << octant(p, l)) != 0
    }

    /// The element that holds voxel `p`, through the LUT: the first layer
    /// whose block at `p` has an element that holds `p`.
    pub fn element_at(&self, p: [u32; 3]) -> Option<ElementId> {
        (0..self.lut.levels() as u8).find_map(|l| {
            let e = self.lut.layer(l).get(p.map(|x| x >> l))?;
            self.contains(e, p).then_some(e)
        })
    }

    /// The vertices at lattice point `p`: one per group of the voxels
    /// around it (numbered consecutively, the first is
    /// `lut().vertex_at(p)`); empty when `p` is no vertex point.
    pub fn vertices_at(&self, p: [u32; 3]) -> std::ops::Range<VertexId> {
        let Some(first) = self.lut.vertex_at(p) else {
            return 0..0;
        };
        let n = self.position[first as usize..]
            .iter()
            .take_while(|&&q| q == p)
            .count();
        first..first + n as VertexId
    }

    /// Every element whose vertex list holds a vertex at lattice point
    /// `p`: the elements of the (up to eight) voxels around it, without
    /// repeats.
    pub fn elements_at_vertex(&self, p: [u32; 3]) -> ElementsAt {
        let mut out = ElementsAt::default();
        for d in 0..8u32 {
            let off = [d & 1, (d >> 1) & 1, d >> 2];
            if (0..3).any(|a| p[a] < off[a] || p[a] - off[a] >= self.dims[a]) {
                continue;
            }
            if let Some(e) = self.element_at([p[0] - off[0], p[1] - off[1], p[2] - off[2]]) {
                out.push(e);
            }
        }
        out
    }
}

/// Octant index (`x + 2y + 4z`) of voxel `p` inside its level-`l` block.
#[inline]
pub(crate) fn octant(p: [u32; 3], l: u32) -> u32 {
    let s = l - 1;
    ((p[0] >> s) & 1) | (((p[1] >> s) & 1) << 1) | (((p[2] >> s) & 1) << 2)
}

/// Up to eight distinct elements, without allocating.
#[derive(Debug, Clone, Copy, Default)]
pub struct ElementsAt {
    ids: [ElementId; 8],
    len: u8,
}

impl ElementsAt {
    /// Adds `e` unless it is already there.
    #[inline]
    pub fn push(&mut self, e: ElementId) {
        if !self.as_slice().contains(&e) {
            self.ids[self.len as usize] = e;
            self.len += 1;
        }
    }
    /// The elements, in the order first seen.
    pub fn as_slice(&self) -> &[ElementId] {
        &self.ids[..self.len as usize]
    }
}
