//! The faces around each vertex (compressed rows), for finding a face's neighbours without
//! sorting every edge.

use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering};

/// For each vertex, the faces that use it, ascending.
pub struct Incidence {
    /// Faces of vertex `v`: `faces[start[v]..start[v + 1]]`.
    start: Vec<u32>,
    faces: Vec<u32>,
}

impl Incidence {
    /// The incidence of `tris` over `vertices` vertices: a counting sort of the faces by
    /// vertex, in parallel over a few contiguous runs of faces (each run counts its own
    /// faces per vertex and fills its own slots), so every vertex's faces come out ascending
    /// whatever the number of threads.
    pub fn build(tris: &[[u32; 3]], vertices: usize) -> Self {
        let runs = rayon::current_num_threads().clamp(1, 4);
        let len = tris.len().div_ceil(runs).max(1);
        let counts: Vec<Vec<u32>> = tris
            .par_chunks(len)
            .map(|run| {
                let mut c = vec![0u32; vertices];
                for &v in run.iter().flatten() {
                    c[v as usize] += 1;
                }
                c
            })
            .collect();
        // Offsets: vertex by vertex, run by run.
        let mut start = Vec::with_capacity(vertices + 1);
        let mut next: Vec<Vec<u32>> = vec![vec![0; vertices]; counts.len()];
        let mut sum = 0u32;
        for v in 0..vertices {
            start.push(sum);
            for (r, c) in counts.iter().enumerate() {
                next[r][v] = sum;
                sum += c[v];
            }
        }
        start.push(sum);
        drop(counts);
        let faces: Vec<AtomicU32> = (0..sum).map(|_| AtomicU32::new(0)).collect();
        tris.par_chunks(len)
            .zip(next.par_iter_mut())
            .enumerate()
            .for_each(|(r, (run, next))| {
                for (i, t) in run.iter().enumerate() {
                    for &v in t {
                        let slot = &mut next[v as usize];
                        faces[*slot as usize].store((r * len + i) as u32, Ordering::Relaxed);
                        *slot += 1;
                    }
                }
            });
        Incidence {
            start,
            faces: faces.into_iter().map(AtomicU32::into_inner).collect(),
        }
    }

    /// The faces that use vertex `v`, ascending.
    pub fn of(&self, v: u32) -> &[u32] {
        let v = v as usize;
        &self.faces[self.start[v] as usize..self.start[v + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faces_around_each_vertex() {
        let inc = Incidence::build(&[[0, 1, 2], [2, 1, 3], [3, 4, 0]], 5);
        assert_eq!(inc.of(0), &[0, 2]);
        assert_eq!(inc.of(1), &[0, 1]);
        assert_eq!(inc.of(2), &[0, 1]);
        assert_eq!(inc.of(3), &[1, 2]);
        assert_eq!(inc.of(4), &[2]);
    }
}
