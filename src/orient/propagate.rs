//! Orients undecided faces from their decided neighbours across manifold edges.

use std::collections::VecDeque;

/// `decision[f]`: +1 keep, -1 flip, 0 undecided. Breadth first from every decided face
/// (in face order), an undecided face sharing a manifold edge (exactly two faces) with a
/// decided one gets the winding that agrees with it across that edge. Returns the number
/// of faces decided this way; faces not reached stay 0 (their winding is kept).
/// On a non-orientable surface the search still ends: each face is decided once.
pub fn propagate(tris: &[[u32; 3]], decision: &mut [i8]) -> usize {
    let uses = edge_uses(tris);
    // Neighbour across each slot of each face (u32::MAX when not manifold).
    let mut across = vec![[u32::MAX; 3]; tris.len()];
    let mut i = 0;
    while i < uses.len() {
        let mut j = i;
        while j < uses.len() && (uses[j].0, uses[j].1) == (uses[i].0, uses[i].1) {
            j += 1;
        }
        if j - i == 2 {
            let (f, g) = (uses[i].2, uses[i + 1].2);
            if f != g {
                let slot = |face: u32, a: u32, b: u32| {
                    let t = tris[face as usize];
                    (0..3)
                        .find(|&e| {
                            let (x, y) = (t[e], t[(e + 1) % 3]);
                            (x.min(y), x.max(y)) == (a, b)
                        })
                        .expect("edge of face")
                };
                across[f as usize][slot(f, uses[i].0, uses[i].1)] = g;
                across[g as usize][slot(g, uses[i].0, uses[i].1)] = f;
            }
        }
        i = j;
    }
    let mut queue: VecDeque<u32> = (0..tris.len() as u32)
        .filter(|&f| decision[f as usize] != 0)
        .collect();
    let mut count = 0;
    while let Some(f) = queue.pop_front() {
        let tf = tris[f as usize];
        let df = decision[f as usize];
        for e in 0..3 {
            let g = across[f as usize][e];
            if g == u32::MAX || decision[g as usize] != 0 {
                continue;
            }
            // f's directed edge after its decision.
            let (a, b) = if df > 0 {
                (tf[e], tf[(e + 1) % 3])
            } else {
                (tf[(e + 1) % 3], tf[e])
            };
            let tg = tris[g as usize];
            let same_direction = (0..3).any(|k| tg[k] == a && tg[(k + 1) % 3] == b);
            decision[g as usize] = if same_direction { -1 } else { 1 };
            count += 1;
            queue.push_back(g);
        }
    }
    count
}

/// Every use of an undirected edge by a face, `(low vertex, high vertex, face)`, sorted, so
/// the faces sharing an edge are adjacent.
pub fn edge_uses(tris: &[[u32; 3]]) -> Vec<(u32, u32, u32)> {
    let mut uses: Vec<(u32, u32, u32)> = Vec::with_capacity(tris.len() * 3);
    for (f, t) in tris.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            uses.push((a.min(b), a.max(b), f as u32));
        }
    }
    uses.sort_unstable();
    uses
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strip_follows_its_first_face() {
        // Four faces of a strip, the middle two reversed; only the first is decided.
        let tris = [[0, 1, 2], [1, 2, 3], [2, 3, 4], [4, 3, 5]];
        let mut d = vec![1, 0, 0, 0];
        assert_eq!(propagate(&tris, &mut d), 3);
        // Consistent: shared edges run in opposite directions after flipping.
        assert_eq!(d, vec![1, -1, 1, 1]);
    }
}
