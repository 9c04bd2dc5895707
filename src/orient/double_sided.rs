//! Merges double-sided geometry: a face and a later face with the same vertices in opposite order.

use std::collections::HashMap;

/// Removes every face that has the same three vertices as an earlier kept face in the
/// opposite cyclic order. Returns the kept faces (order kept) and the number removed.
pub fn merge(tris: &[[u32; 3]]) -> (Vec<[u32; 3]>, usize) {
    let mut seen: HashMap<[u32; 3], ()> = HashMap::with_capacity(tris.len());
    let mut out = Vec::with_capacity(tris.len());
    let mut removed = 0;
    for &t in tris {
        let reversed = canonical([t[0], t[2], t[1]]);
        if seen.contains_key(&reversed) {
            removed += 1;
            continue;
        }
        seen.insert(canonical(t), ());
        out.push(t);
    }
    (out, removed)
}

fn canonical(t: [u32; 3]) -> [u32; 3] {
    let m = (0..3).min_by_key(|&i| t[i]).expect("three");
    [t[m], t[(m + 1) % 3], t[(m + 2) % 3]]
}

#[cfg(test)]
mod tests {
    #[test]
    fn opposite_pairs_become_one() {
        let (kept, removed) = super::merge(&[[0, 1, 2], [2, 1, 0], [1, 0, 2], [0, 2, 3]]);
        assert_eq!(kept, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(removed, 2);
    }
}
