//! The one rule for which elements share a vertex, used by the layout's
//! build and its invariants and by the cutter's vertex release alike.
//!
//! Around a lattice point lie (up to) eight voxels. Two of them are in one
//! *group* when they are joined through a face (every face between two of
//! the eight passes through the point) that is not released, or when they
//! belong to one element, or through a chain of such joins. Each group
//! gets its own vertex at the point; the elements of one group share it.
//! So voxels that touch only along an edge or at the point itself, with no
//! face-joined voxel between them, are apart there: two boxes meeting
//! along an edge are two bodies, as "elements are joined through face
//! connections" (DESIGN.md) says. Two octants of one element that meet
//! only along an edge are joined by the element and share the vertex.

use std::sync::OnceLock;

/// Offset of voxel `d` (0..8) around a lattice point `p`: the voxel is
/// at `p − around(d)`.
#[inline]
pub(crate) fn around(d: u32) -> [u32; 3] {
    [d & 1, (d >> 1) & 1, d >> 2]
}

/// No element (an empty voxel, or one outside the grid) in the `el`
/// argument of [`voxel_groups`].
pub(crate) const NO_ELEMENT: u32 = u32::MAX;

/// Groups of the eight voxels around a lattice point. `el[d]` is the
/// element of voxel `d` (see [`around`]) or [`NO_ELEMENT`]; `joined(d,
/// axis)` says whether the face between voxel `d` (whose offset has bit
/// `axis` set) and voxel `d & !(1 << axis)` still joins them. Returns for
/// each voxel the lowest voxel index of its group (meaningless for empty
/// voxels): groups are numbered by their first voxel.
pub(crate) fn voxel_groups(el: &[u32; 8], mut joined: impl FnMut(u32, usize) -> bool) -> [u8; 8] {
    let mut parent = [0u8, 1, 2, 3, 4, 5, 6, 7];
    fn find(parent: &mut [u8; 8], mut x: u8) -> u8 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    let union = |parent: &mut [u8; 8], a: u8, b: u8| {
        let (ra, rb) = (find(parent, a), find(parent, b));
        if ra != rb {
            parent[ra.max(rb) as usize] = ra.min(rb);
        }
    };
    for d in 0..8u32 {
        if el[d as usize] == NO_ELEMENT {
            continue;
        }
        for axis in 0..3 {
            let n = d & !(1 << axis);
            if n != d && el[n as usize] != NO_ELEMENT && joined(d, axis) {
                union(&mut parent, d as u8, n as u8);
            }
        }
        for n in 0..d {
            if el[n as usize] == el[d as usize] {
                union(&mut parent, d as u8, n as u8);
            }
        }
    }
    let mut root = [0u8; 8];
    for d in 0..8u8 {
        root[d as usize] = find(&mut parent, d);
    }
    root
}

/// True when the voxels named by `occupied` (bit `d` for voxel `d`, at
/// least one) are one group through faces alone: then they are one group
/// whatever their elements, and the layout's build needs no grouping.
pub(crate) fn face_connected(occupied: u8) -> bool {
    static TABLE: OnceLock<[bool; 256]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut t = [false; 256];
        for (m, connected) in t.iter_mut().enumerate() {
            // Distinct elements: only faces join.
            let el = [0, 1, 2, 3, 4, 5, 6, 7].map(|d| {
                if m & (1 << d) != 0 {
                    d as u32
                } else {
                    NO_ELEMENT
                }
            });
            let root = voxel_groups(&el, |_, _| true);
            let first = m.trailing_zeros() as usize;
            *connected = (0..8).all(|d| m & (1 << d) == 0 || root[d] == root[first.min(7)]);
        }
        t
    })[occupied as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: u32 = NO_ELEMENT;

    fn groups(el: [u32; 8]) -> Vec<u8> {
        let r = voxel_groups(&el, |_, _| true);
        let mut g: Vec<u8> = (0..8).filter(|&d| el[d] != N).map(|d| r[d]).collect();
        g.sort_unstable();
        g.dedup();
        g
    }

    #[test]
    fn face_neighbours_are_one_group() {
        // Voxels 0 and 1 share the face normal to x.
        assert_eq!(groups([0, 1, N, N, N, N, N, N]).len(), 1);
    }

    #[test]
    fn an_edge_contact_is_two_groups() {
        // Voxels 0 and 3 (offsets (0,0,0) and (1,1,0)) share an edge only.
        assert_eq!(groups([0, N, N, 1, N, N, N, N]).len(), 2);
        // Bridged by voxel 1, they are one.
        assert_eq!(groups([0, 2, N, 1, N, N, N, N]).len(), 1);
    }

    #[test]
    fn a_corner_contact_is_two_groups_and_a_checkerboard_four() {
        assert_eq!(groups([0, N, N, N, N, N, N, 1]).len(), 2);
        assert_eq!(groups([0, N, N, 1, N, 2, 3, N]).len(), 4);
    }

    #[test]
    fn one_element_joins_its_voxels_across_an_edge() {
        // Two octants of element 5 meeting along an edge.
        assert_eq!(groups([5, N, N, 5, N, N, N, N]).len(), 1);
    }

    #[test]
    fn the_face_connected_table_agrees_with_the_groups() {
        for m in 1..=255u8 {
            let el = [0, 1, 2, 3, 4, 5, 6, 7].map(|d| if m & (1 << d) != 0 { d } else { N });
            assert_eq!(face_connected(m), groups(el).len() == 1, "mask {m:#010b}");
        }
        assert!(face_connected(0xFF) && face_connected(0b0000_0011));
        assert!(!face_connected(0b1000_0001) && !face_connected(0b0000_1001));
    }

    #[test]
    fn a_released_face_parts_face_neighbours() {
        let el = [0, 1, N, N, N, N, N, N];
        let r = voxel_groups(&el, |d, axis| !(d == 1 && axis == 0));
        assert_ne!(r[0], r[1]);
    }
}
