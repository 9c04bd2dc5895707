//! A binary BVH built block by block, so that building it never needs more than a block's
//! scratch: the triangles are ordered along a Morton curve of their box centres, cut into
//! blocks of [`BLOCK`] triangles, a tree is built over each block (obvhs PLOC, leaves
//! collapsed), a tree over the blocks' roots joins them, and the whole is stitched into one
//! ordinary obvhs [`Bvh2`] that obvhs traverses as any other.
//!
//! obvhs's builder over the whole mesh holds about 260 bytes per triangle while it builds
//! (nodes for every triangle twice, Morton codes, the boxes) and leaves 96 bytes per triangle
//! of nodes; here the scratch is that of the blocks in flight and the nodes of the collapsed
//! leaves take about a third of that. The tree is a pure function of the triangles, so rays
//! meet the same faces whatever the thread count.

use obvhs::{
    BvhBuildParams, aabb::Aabb, bvh2::Bvh2, bvh2::builder::build_bvh2, bvh2::node::Bvh2Node,
    ploc::PlocBuilder,
};
use rayon::prelude::*;
use std::time::Duration;

/// Triangles per block.
pub const BLOCK: usize = 1 << 16;

/// The most primitives in a leaf of a block's tree (fewer, larger nodes: about a third of
/// the nodes of one primitive per leaf).
const LEAF: u32 = 4;

/// The BVH over `count` primitives whose boxes `aabb(i)` gives, built block by block. The
/// primitive indices of its leaves are the `i` of `aabb`.
pub fn build(count: usize, aabb: impl Fn(usize) -> Aabb + Sync) -> Bvh2 {
    if count == 0 {
        return Bvh2::default();
    }
    let order = morton_order(count, &aabb);
    let blocks: Vec<Bvh2> = order
        .par_chunks(BLOCK)
        .map_init(Scratch::default, |scratch, ids| {
            block_tree(ids, &aabb, scratch)
        })
        .collect();
    drop(order);
    let roots: Vec<Aabb> = blocks.iter().map(|b| *b.nodes[0].aabb()).collect();
    let mut time = Duration::ZERO;
    let top = build_bvh2(&roots, BvhBuildParams::fastest_build(), &mut time);
    stitch(&top, blocks)
}

/// The primitives in the order of the Morton code of their box centres (10 bits per axis
/// over the boxes' bounds), ties by index.
fn morton_order(count: usize, aabb: &(impl Fn(usize) -> Aabb + Sync)) -> Vec<u32> {
    let bounds = (0..count)
        .into_par_iter()
        .map(aabb)
        .reduce(Aabb::empty, |a, b| a.union(&b));
    let lo = bounds.min;
    let scale = 1023.0 / (bounds.max - bounds.min).max(glam::Vec3A::splat(f32::MIN_POSITIVE));
    let mut keys: Vec<u64> = (0..count)
        .into_par_iter()
        .map(|i| {
            let b = aabb(i);
            let q =
                ((b.center() - lo) * scale).clamp(glam::Vec3A::ZERO, glam::Vec3A::splat(1023.0));
            let code = spread(q.x as u32) | spread(q.y as u32) << 1 | spread(q.z as u32) << 2;
            (u64::from(code) << 32) | i as u64
        })
        .collect();
    keys.par_sort_unstable();
    keys.into_par_iter().map(|k| k as u32).collect()
}

/// The ten low bits of `v`, two zero bits between each.
fn spread(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | x << 16) & 0x0300_00ff;
    x = (x | x << 8) & 0x0300_f00f;
    x = (x | x << 4) & 0x030c_30c3;
    (x | x << 2) & 0x0924_9249
}

/// What a thread reuses from block to block: obvhs's builder and the boxes (measured on
/// 12 M faces, reusing them neither gained nor lost time; kept so a block allocates only
/// its result).
#[derive(Default)]
struct Scratch {
    builder: PlocBuilder,
    boxes: Vec<Aabb>,
}

/// The tree over one block's primitives `ids`, its primitive indices those of `ids`:
/// obvhs's fastest PLOC (one primitive per leaf, the builder reused), then every subtree
/// of at most [`LEAF`] primitives made one leaf.
fn block_tree(ids: &[u32], aabb: &impl Fn(usize) -> Aabb, scratch: &mut Scratch) -> Bvh2 {
    scratch.boxes.clear();
    scratch.boxes.extend(ids.iter().map(|&i| aabb(i as usize)));
    let p = BvhBuildParams::fastest_build();
    let built = scratch.builder.build(
        p.ploc_search_distance,
        &scratch.boxes,
        (0..ids.len() as u32).collect(),
        p.sort_precision,
        p.search_depth_threshold,
    );
    let mut counts = vec![0u32; built.nodes.len()];
    count_prims(&built.nodes, 0, &mut counts);
    let mut out = Collapsed {
        nodes: Vec::with_capacity(built.nodes.len() / 2 + 1),
        prims: Vec::with_capacity(ids.len()),
    };
    out.nodes.push(Bvh2Node::default());
    out.emit(&built, &counts, 0, 0, ids);
    Bvh2 {
        nodes: out.nodes,
        primitive_indices: out.prims,
        ..Bvh2::default()
    }
}

/// The primitives under each node of a tree with one primitive per leaf; returns node
/// `n`'s.
fn count_prims(nodes: &[Bvh2Node], n: usize, counts: &mut [u32]) -> u32 {
    let node = &nodes[n];
    let c = if node.is_leaf() {
        node.prim_count
    } else {
        let l = node.first_index as usize;
        count_prims(nodes, l, counts) + count_prims(nodes, l + 1, counts)
    };
    counts[n] = c;
    c
}

/// A tree being rewritten with small subtrees as leaves.
struct Collapsed {
    nodes: Vec<Bvh2Node>,
    prims: Vec<u32>,
}

impl Collapsed {
    /// Writes node `n` of `tree` (subtree counts `counts`) into slot `slot`, its children
    /// after, primitives mapped through `ids`.
    fn emit(&mut self, tree: &Bvh2, counts: &[u32], n: usize, slot: usize, ids: &[u32]) {
        let node = &tree.nodes[n];
        let mut out = *node;
        if counts[n] <= LEAF {
            out.first_index = self.prims.len() as u32;
            out.prim_count = counts[n];
            self.gather(tree, n, ids);
        } else {
            let c = self.nodes.len();
            self.nodes.push(Bvh2Node::default());
            self.nodes.push(Bvh2Node::default());
            out.first_index = c as u32;
            let l = node.first_index as usize;
            self.emit(tree, counts, l, c, ids);
            self.emit(tree, counts, l + 1, c + 1, ids);
        }
        self.nodes[slot] = out;
    }

    /// Appends the primitives under node `n`, left to right.
    fn gather(&mut self, tree: &Bvh2, n: usize, ids: &[u32]) {
        let node = &tree.nodes[n];
        if node.is_leaf() {
            let first = node.first_index as usize;
            let slots = first..first + node.prim_count as usize;
            let prims = slots.map(|s| ids[tree.primitive_indices[s] as usize]);
            self.prims.extend(prims);
        } else {
            self.gather(tree, node.first_index as usize, ids);
            self.gather(tree, node.first_index as usize + 1, ids);
        }
    }
}

/// One tree of the top tree `top` over the blocks' roots and the `blocks`: each leaf of
/// `top` becomes the root of its block, whose other nodes follow the top's, block after
/// block (sibling pairs stay adjacent, as obvhs needs), and so do their primitives.
fn stitch(top: &Bvh2, blocks: Vec<Bvh2>) -> Bvh2 {
    let total_nodes: usize =
        top.nodes.len() + blocks.iter().map(|b| b.nodes.len() - 1).sum::<usize>();
    let total_prims: usize = blocks.iter().map(|b| b.primitive_indices.len()).sum();
    let mut nodes = Vec::with_capacity(total_nodes);
    nodes.extend_from_slice(&top.nodes);
    let mut prims = Vec::with_capacity(total_prims);
    // Where each block's nodes 1.. and primitives go.
    let mut node_base = vec![0u32; blocks.len()];
    let mut prim_base = vec![0u32; blocks.len()];
    let (mut n, mut p) = (top.nodes.len() as u32, 0u32);
    for (b, block) in blocks.iter().enumerate() {
        node_base[b] = n;
        prim_base[b] = p;
        n += block.nodes.len() as u32 - 1;
        p += block.primitive_indices.len() as u32;
    }
    let moved = |node: &Bvh2Node, b: usize| {
        let mut node = *node;
        node.first_index += if node.is_leaf() {
            prim_base[b]
        } else {
            node_base[b] - 1
        };
        node
    };
    for node in nodes.iter_mut() {
        if node.is_leaf() {
            assert_eq!(node.prim_count, 1, "one block per leaf of the top tree");
            let b = top.primitive_indices[node.first_index as usize] as usize;
            *node = moved(&blocks[b].nodes[0], b);
        }
    }
    for (b, block) in blocks.into_iter().enumerate() {
        nodes.extend(block.nodes[1..].iter().map(|node| moved(node, b)));
        prims.extend_from_slice(&block.primitive_indices);
    }
    let mut bvh = Bvh2 {
        nodes,
        primitive_indices: prims,
        ..Bvh2::default()
    };
    bvh.max_depth = (bvh.depth(0) + 1).max(obvhs::bvh2::DEFAULT_MAX_STACK_DEPTH);
    bvh
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3A;
    use obvhs::{ray::Ray, ray::RayHit, triangle::Triangle};

    /// Small triangles scattered in a unit cube, deterministically.
    fn scattered(n: usize) -> Vec<Triangle> {
        let mut seed = 7u64;
        let mut r = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        (0..n)
            .map(|_| {
                let c = Vec3A::new(r(), r(), r());
                let d = |r: &mut dyn FnMut() -> f32| Vec3A::new(r(), r(), r()) * 0.02;
                Triangle {
                    v0: c,
                    v1: c + d(&mut r),
                    v2: c + d(&mut r),
                }
            })
            .collect()
    }

    /// The nearest hit by testing every triangle.
    fn brute(tris: &[Triangle], ray: &Ray) -> Option<(u32, f32)> {
        let mut best: Option<(u32, f32)> = None;
        for (i, t) in tris.iter().enumerate() {
            let d = t.intersect(ray);
            if d < ray.tmax && best.is_none_or(|(_, b)| d < b) {
                best = Some((i as u32, d));
            }
        }
        best
    }

    #[test]
    fn blocked_tree_is_valid_and_meets_what_brute_force_meets() {
        // Three full blocks and a part block, so the top tree and the stitching are used.
        let tris = scattered(3 * BLOCK + 1234);
        let bvh = build(tris.len(), |i| tris[i].aabb());
        bvh.validate(&tris, false, false);
        let mut seen = vec![false; tris.len()];
        for &p in &bvh.primitive_indices {
            assert!(!seen[p as usize], "primitive {p} twice");
            seen[p as usize] = true;
        }
        assert!(seen.iter().all(|&s| s), "every primitive in a leaf");
        // Collapsed leaves: fewer nodes than obvhs's one triangle per leaf (2n - 1).
        assert!(bvh.nodes.len() < tris.len(), "{} nodes", bvh.nodes.len());
        let mut met = 0;
        for i in 0..400 {
            let o = Vec3A::new(
                -0.5,
                (i % 20) as f32 / 20.0 + 0.013,
                (i / 20) as f32 / 20.0 + 0.021,
            );
            let dir = Vec3A::new(
                1.0,
                0.05 * ((i % 7) as f32 - 3.0),
                0.03 * ((i % 5) as f32 - 2.0),
            )
            .normalize();
            let ray = Ray::new(o, dir, 0.0, 10.0);
            let mut hit = RayHit::none();
            let found = bvh.ray_traverse(ray, &mut hit, |r, id| {
                tris[bvh.primitive_indices[id] as usize].intersect(r)
            });
            let got = found.then(|| (bvh.primitive_indices[hit.primitive_id as usize], hit.t));
            let want = brute(&tris, &ray);
            assert_eq!(got.map(|g| g.1), want.map(|w| w.1), "ray {i}");
            met += usize::from(want.is_some());
        }
        assert!(met > 300, "the rays meet the cloud ({met} of 400)");
    }

    #[test]
    fn the_tree_does_not_depend_on_the_thread_count() {
        let tris = scattered(2 * BLOCK + 77);
        let in_pool = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| build(tris.len(), |i| tris[i].aabb()))
        };
        let key = |b: &Bvh2| {
            let nodes: Vec<_> = b
                .nodes
                .iter()
                .map(|n| {
                    (
                        n.aabb().min.to_array(),
                        n.aabb().max.to_array(),
                        n.prim_count,
                        n.first_index,
                    )
                })
                .collect();
            (nodes, b.primitive_indices.clone(), b.max_depth)
        };
        let one = key(&in_pool(1));
        assert_eq!(one, key(&in_pool(2)));
        assert_eq!(one, key(&in_pool(3)));
    }

    #[test]
    fn a_single_small_block_is_a_tree_too() {
        let tris = scattered(10);
        let bvh = build(tris.len(), |i| tris[i].aabb());
        bvh.validate(&tris, false, false);
        assert_eq!(bvh.primitive_indices.len(), 10);
        assert!(build(0, |i| tris[i].aabb()).nodes.is_empty());
    }
}
