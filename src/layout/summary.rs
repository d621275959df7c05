//! The figures `grm inspect` reports about a layout.

use serde::Serialize;

use super::{Invariants, Layout};

/// Vertices per element.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VerticesPerElement {
    pub min: usize,
    pub mean: f64,
    pub max: usize,
}

/// What `grm inspect --json` prints; the keys are documented in
/// `docs/layout.md` and are exactly these.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Tissue voxels held by the elements (the tissue voxels whenever
    /// `coverage` holds).
    pub voxels: u64,
    /// Elements.
    pub elements: usize,
    /// Elements of each level, level 0 first, up to the deepest level
    /// allowed.
    pub elements_per_level: Vec<usize>,
    /// Vertices.
    pub vertices: usize,
    /// Vertices per element.
    pub vertices_per_element: VerticesPerElement,
    /// Elements / voxels.
    pub compression: f64,
    /// Wall-clock time to build the layout from the grid, ms.
    pub build_ms: f64,
    /// Each invariant's result.
    pub invariants: Invariants,
    /// The names of the invariants that fail, in the order of
    /// `invariants` (empty when all hold).
    pub failed_invariants: Vec<&'static str>,
    /// Relative error of the total vertex mass, and the tolerance the
    /// mass invariant allows it ([`super::mass_tolerance`]).
    pub mass_error: f64,
    pub mass_tolerance: f64,
}

impl Summary {
    /// Summarises `layout`, built in `build_ms`, with its checked
    /// `invariants`.
    pub fn new(layout: &Layout, build_ms: f64, invariants: Invariants) -> Self {
        let ne = layout.element_count();
        let mut per_level = vec![0usize; layout.max_level() as usize + 1];
        let (mut min, mut max, mut total, mut voxels) = (usize::MAX, 0usize, 0usize, 0u64);
        for e in 0..ne as u32 {
            per_level[layout.level(e) as usize] += 1;
            let n = layout.vertices(e).len();
            min = min.min(n);
            max = max.max(n);
            total += n;
            voxels += layout.element_voxels(e);
        }
        Summary {
            voxels,
            elements: ne,
            elements_per_level: per_level,
            vertices: layout.vertex_count(),
            vertices_per_element: VerticesPerElement {
                min: if ne == 0 { 0 } else { min },
                mean: if ne == 0 {
                    0.0
                } else {
                    total as f64 / ne as f64
                },
                max,
            },
            compression: if voxels == 0 {
                0.0
            } else {
                ne as f64 / voxels as f64
            },
            build_ms,
            invariants,
            failed_invariants: invariants.failed().collect(),
            mass_error: 0.0,
            mass_tolerance: super::mass_tolerance(layout),
        }
    }

    /// The same, with the mass error measured against the grid.
    pub fn with_mass_error(mut self, error: f64) -> Self {
        self.mass_error = error;
        self
    }
}
