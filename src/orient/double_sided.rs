//! Merges double-sided geometry: a face and a later face with the same vertices in opposite order.

use std::collections::HashMap;

/// Removes every face that has the same three vertices as an earlier kept face in the
/// opposite cyclic order. Returns the kept faces (order kept) and their indices in `tris`.
pub fn merge(tris: &[[u32; 3]]) -> (Vec<[u32; 3]>, Vec<u32>) {
    let mut seen: HashMap<[u32; 3], ()> = HashMap::with_capacity(tris.len());
    let mut out = Vec::with_capacity(tris.len());
    let mut kept = Vec::with_capacity(tris.len());
    for (f, &t) in tris.iter().enumerate() {
        let reversed = canonical([t[0], t[2], t[1]]);
        if seen.contains_key(&reversed) {
            continue;
        }
        seen.insert(canonical(t), ());
        out.push(t);
        kept.push(f as u32);
    }
    (out, kept)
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
}
