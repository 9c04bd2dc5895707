//! Merges double-sided geometry: a face and a later face with the same vertices in opposite order.

use rayon::prelude::*;

/// Removes every face that has the same three vertices as an earlier kept face in the
/// opposite cyclic order. Returns the kept faces (order kept) and their indices in `tris`.
///
/// Faces are grouped by their sorted vertices (a parallel sort); within a group, in face
/// order, a face is dropped when a kept face of the group runs the other way round.
pub fn merge(tris: &[[u32; 3]]) -> (Vec<[u32; 3]>, Vec<u32>) {
    let mut keys: Vec<([u32; 3], u32)> = tris
        .par_iter()
        .enumerate()
        .map(|(f, t)| {
            let mut s = *t;
            s.sort_unstable();
            (s, f as u32)
        })
        .collect();
    keys.par_sort_unstable();
    let mut drop = vec![false; tris.len()];
    let mut i = 0;
    while i < keys.len() {
        let mut j = i + 1;
        while j < keys.len() && keys[j].0 == keys[i].0 {
            j += 1;
        }
        for a in i + 1..j {
            let f = keys[a].1 as usize;
            let opposite = keys[i..a].iter().any(|&(_, g)| {
                !drop[g as usize] && canonical(tris[g as usize]) == canonical(reversed(tris[f]))
            });
            drop[f] = opposite;
        }
        i = j;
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
    #[test]
    fn opposite_pairs_become_one() {
        let (kept, index) = super::merge(&[[0, 1, 2], [2, 1, 0], [1, 0, 2], [0, 2, 3]]);
        assert_eq!(kept, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(index, vec![0, 3]);
    }

    #[test]
    fn a_face_repeated_both_ways_keeps_one_of_each_run() {
        // [0,1,2] kept; [0,2,1] dropped (opposite of a kept face); [1,2,0] is the same
        // cyclic order as the first, so it is kept (cleaning drops such repeats earlier).
        let (kept, index) = super::merge(&[[0, 1, 2], [0, 2, 1], [1, 2, 0]]);
        assert_eq!(kept, vec![[0, 1, 2], [1, 2, 0]]);
        assert_eq!(index, vec![0, 2]);
    }
}
