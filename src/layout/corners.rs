//! Corners of partial blocks.
//!
//! A level-l element (l >= 1) is the union of the octants of its 2^l block
//! named by an 8-bit mask (bit `x + 2y + 4z` for the octant at `(x, y, z)`
//! in `{0,1}³`). Its own corners are points of the 3×3×3 lattice of octant
//! corners. A point is a corner when the occupancy of the eight cells
//! around it is not invariant along any axis: in the middle of a flat face
//! or along a straight edge it is, at a vertex of the solid it is not.

use std::sync::OnceLock;

/// Bit `a + 3b + 9c` is set when lattice point `(a, b, c)` in `{0,1,2}³`
/// (units of half the block) is a corner of the mask's solid.
pub(crate) fn corner_bits(mask: u8) -> u32 {
    static TABLE: OnceLock<[u32; 256]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (m, bits) in t.iter_mut().enumerate() {
            *bits = compute(m as u8);
        }
        t
    })[mask as usize]
}

/// The point `(a, b, c)` of bit `i` of [`corner_bits`].
pub(super) fn point_of_bit(i: u32) -> [u32; 3] {
    [i % 3, (i / 3) % 3, i / 9]
}

fn compute(mask: u8) -> u32 {
    let inside = |o: [i32; 3]| -> bool {
        o.iter().all(|&x| (0..2).contains(&x)) && mask & (1 << (o[0] + 2 * o[1] + 4 * o[2])) != 0
    };
    let mut bits = 0u32;
    for c in 0..3i32 {
        for b in 0..3i32 {
            for a in 0..3i32 {
                // cell[dx][dy][dz] is the octant at (a-1+dx, b-1+dy, c-1+dz).
                let cell = |d: [i32; 3]| inside([a - 1 + d[0], b - 1 + d[1], c - 1 + d[2]]);
                let invariant_along = |axis: usize| {
                    (0..4).all(|q| {
                        let mut lo = [0, 0, 0];
                        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                        lo[u] = q & 1;
                        lo[v] = q >> 1;
                        let mut hi = lo;
                        hi[axis] = 1;
                        cell(lo) == cell(hi)
                    })
                };
                if !(0..3).any(invariant_along) {
                    bits |= 1 << (a + 3 * b + 9 * c);
                }
            }
        }
    }
    bits
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corners(mask: u8) -> Vec<[u32; 3]> {
        let b = corner_bits(mask);
        (0..27)
            .filter(|i| b & (1 << i) != 0)
            .map(point_of_bit)
            .collect()
    }

    #[test]
    fn a_full_block_has_its_eight_corners() {
        let c = corners(0xFF);
        assert_eq!(c.len(), 8);
        assert!(c.iter().all(|p| p.iter().all(|&x| x == 0 || x == 2)));
    }

    #[test]
    fn one_octant_is_a_cube() {
        assert_eq!(corners(0b0000_0001).len(), 8);
        assert!(corners(1).contains(&[1, 1, 1]));
    }

    #[test]
    fn a_slab_of_four_octants_is_a_box() {
        // z = 0 layer: a 2×2×1 box with 8 corners, none in mid-face.
        let c = corners(0b0000_1111);
        assert_eq!(c.len(), 8);
        assert!(!c.contains(&[1, 1, 0]));
    }

    #[test]
    fn an_l_shape_has_twelve_corners() {
        // Three octants of the z = 0 layer, as a prism: 6 + 6.
        assert_eq!(corners(0b0000_0111).len(), 12);
    }

    #[test]
    fn seven_octants_have_the_notch_corners() {
        // A block missing one octant: 7 outer corners + 7 around the notch.
        let c = corners(0x7F);
        assert_eq!(c.len(), 14);
        assert!(c.contains(&[1, 1, 1]));
    }

    #[test]
    fn diagonal_octants_meeting_at_an_edge() {
        // Octants (0,0,0) and (1,1,0): the shared edge's ends are corners,
        // its middle is not.
        let c = corners(0b0000_1001);
        assert!(c.contains(&[1, 1, 0]) && c.contains(&[1, 1, 1]));
        assert_eq!(c.len(), 14);
    }
}
