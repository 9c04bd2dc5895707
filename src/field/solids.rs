//! Which faces bound a solid: the closed (or nearly closed) part each face belongs to, for
//! the tie rule of label semantics 3 (a closed part wins an exact tie it says inside).
//!
//! Orientation knows the parts of a mesh (faces joined across manifold edges and across
//! matching soup edges, `orient::parts`) and whether each is closed or nearly closed; it
//! hands that to the labeller as one part number per face, [`OPEN`] for a face of an open
//! sheet. The labeller reads it only where two closest candidates tie exactly and disagree
//! in sign ([`crate::field::label::Surface`]), so it costs nothing elsewhere.

/// The part number of a face that is not on a closed or nearly closed part.
pub const OPEN: u32 = u32::MAX;

/// Per face of a mesh (face-parallel to its triangles), the closed or nearly closed part it
/// belongs to, or [`OPEN`]. Empty: no face is known to bound a solid (every tie goes by
/// the lowest index, as in label semantics 2).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Solids {
    part: Vec<u32>,
}

impl Solids {
    /// From one part number per face, [`OPEN`] for faces of open parts.
    pub fn new(part: Vec<u32>) -> Self {
        Self { part }
    }

    /// The closed part of face `f`, or None for a face of an open part (or when nothing is
    /// known).
    #[inline]
    pub fn part(&self, f: u32) -> Option<u32> {
        self.part.get(f as usize).copied().filter(|&k| k != OPEN)
    }

    /// True when no face is known to bound a solid.
    pub fn is_empty(&self) -> bool {
        self.part.iter().all(|&k| k == OPEN)
    }

    /// Faces that bound a solid.
    pub fn closed_faces(&self) -> usize {
        self.part.iter().filter(|&&k| k != OPEN).count()
    }

    /// Bytes held.
    pub fn bytes(&self) -> u64 {
        4 * self.part.len() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_faces_and_faces_past_the_end_have_no_part() {
        let s = Solids::new(vec![0, OPEN, 3]);
        assert_eq!(
            [s.part(0), s.part(1), s.part(2), s.part(3)],
            [Some(0), None, Some(3), None]
        );
        assert_eq!(s.closed_faces(), 2);
        assert!(!s.is_empty());
        assert!(Solids::default().is_empty());
        assert!(Solids::new(vec![OPEN; 4]).is_empty());
    }
}
