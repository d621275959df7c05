//! What the tissue is made of: the constants each element and face
//! connection is built with.

/// Checked material constants (the scene's `material`, `regions` and
/// `materials` keys give them; `docs/config.md`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Restoring stiffness per vertex, N/m (> 0).
    pub stiffness: f64,
    /// Velocity damping rate, 1/s (>= 0).
    pub damping: f64,
    /// Mass density, kg/m³ (> 0).
    pub density: f64,
    /// Tearing force threshold of a face connection, N (> 0).
    pub separation_threshold: f64,
}
