//! Merges double-sided geometry: a face and a later face with the same vertices in opposite order.

use super::incidence::Incidence;
use rayon::prelude::*;

/// Removes every face that has the same three vertices as an earlier kept face in the
/// opposite cyclic order. Returns the kept faces (order kept) and their indices in `tris`.
///
/// Each face looks for earlier opposite faces among the faces around its first vertex (`inc`,
/// the incidence of `tris`; in parallel); the few faces that have one are then settled in
/// face order.
pub fn merge(tris: &[[u32; 3]], inc: &Incidence) -> (Vec<[u32; 3]>, Vec<u32>) {
    let candidates: Vec<(u32, Vec<u32>)> = tris
        .par_iter()
        .enumerate()
        .filter_map(|(f, t)| {
            let back = canonical(reversed(*t));
            let earlier: Vec<u32> = inc
                .of(t[0])
                .iter()
                .copied()
                .take_while(|&g| (g as usize) < f)
                .filter(|&g| canonical(tris[g as usize]) == back)
                .collect();
            (!earlier.is_empty()).then_some((f as u32, earlier))
        })
        .collect();
    let mut drop = vec![false; tris.len()];
    for (f, earlier) in &candidates {
        drop[*f as usize] = earlier.iter().any(|&g| !drop[g as usize]);
    }
    let kept: Vec<u32> = (0..tris.len() as u32)
        .filter(|&f| !drop[f as usize])
        .collect();
    (kept.iter().map(|&f| tris[f as usize]).collect(), kept)
}

fn reversed(t: [u32; 3]) -> [u32; 3] {
    [t[0], t[2], t[1]]
}

fn canonical(t: [u32; 3]) -> [u32; 3] {
    let m = (0..3).min_by_key(|&i| t[i]).expect("three");
    [t[m], t[(m + 1) % 3], t[(m + 2) % 3]]
}

#[cfg(test)]
mod tests {
    use super::Incidence;

    fn merge(tris: &[[u32; 3]]) -> (Vec<[u32; 3]>, Vec<u32>) {
        super::merge(tris, &Incidence::build(tris, 4))
    }

    #[test]
    fn opposite_pairs_become_one() {
        let (kept, index) = merge(&[[0, 1, 2], [2, 1, 0], [1, 0, 2], [0, 2, 3]]);
        assert_eq!(kept, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(index, vec![0, 3]);
    }

    #[test]
    fn a_face_repeated_both_ways_keeps_one_of_each_run() {
        // [0,1,2] kept; [0,2,1] dropped (opposite of a kept face); [1,2,0] is the same
        // cyclic order as the first, so it is kept (cleaning drops such repeats earlier);
        // [2,1,0] is opposite to kept faces: dropped.
        let (kept, index) = merge(&[[0, 1, 2], [0, 2, 1], [1, 2, 0], [2, 1, 0]]);
        assert_eq!(kept, vec![[0, 1, 2], [1, 2, 0]]);
        assert_eq!(index, vec![0, 2]);
    }
}
