//! A triangle's three vertex positions, loaded straight into values.

use glam::DVec3;

/// The positions of triangle `t`'s three vertices.
///
/// Three indexed loads into an array literal, which the optimiser keeps in registers.
/// `t.map(|v| positions[v as usize])` builds the array through the stack in pieces of other
/// widths than it is read back in: the loads wait on the stores (a failed store-to-load
/// forward). Replacing it in the labelling's closest points took that stage to 0.85 of its
/// time (docs/PERFORMANCE.md, issue 16 sixth sitting).
#[inline(always)]
pub fn vertices(positions: &[DVec3], t: [u32; 3]) -> [DVec3; 3] {
    [
        positions[t[0] as usize],
        positions[t[1] as usize],
        positions[t[2] as usize],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vertices_are_the_indexed_positions_in_order() {
        let p = [DVec3::X, DVec3::Y, DVec3::Z, DVec3::ONE];
        assert_eq!(vertices(&p, [3, 0, 2]), [DVec3::ONE, DVec3::X, DVec3::Z]);
    }
}
