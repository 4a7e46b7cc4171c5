//! Mesh topology: the edge graph (which the tensor-mass model and the
//! block-sparse matrices live on), boundary faces of tetrahedral meshes,
//! boundary edges and loops of triangle meshes, and manifoldness counts.

use crate::Vec3;
use std::collections::HashMap;

/// Unique undirected edges of a simplicial mesh, `[i, j]` with `i < j`, sorted.
pub fn element_edges<const N: usize>(elements: &[[usize; N]]) -> Vec<[usize; 2]> {
    let mut edges = Vec::with_capacity(elements.len() * N * (N - 1) / 2);
    for el in elements {
        for a in 0..N {
            for b in a + 1..N {
                let (i, j) = (el[a].min(el[b]), el[a].max(el[b]));
                edges.push([i, j]);
            }
        }
    }
    edges.sort_unstable();
    edges.dedup();
    edges
}

/// The four faces of a positively oriented tetrahedron, each wound with an
/// outward normal.
pub fn tet_faces(t: [usize; 4]) -> [[usize; 3]; 4] {
    let [a, b, c, d] = t;
    [[b, c, d], [a, d, c], [a, b, d], [a, c, b]]
}

fn sorted3(f: [usize; 3]) -> [usize; 3] {
    let mut k = f;
    k.sort_unstable();
    k
}

/// Faces used by exactly one tetrahedron, wound outward (inverted tets are
/// accounted for by their signed volume).
pub fn tet_boundary_faces(nodes: &[Vec3], tets: &[[usize; 4]]) -> Vec<[usize; 3]> {
    let mut count: HashMap<[usize; 3], (u32, [usize; 3])> = HashMap::with_capacity(tets.len() * 2);
    for &t in tets {
        let mut t = t;
        if super::tet_mesh::signed_volume(nodes, t) < 0.0 {
            t.swap(2, 3);
        }
        for f in tet_faces(t) {
            let e = count.entry(sorted3(f)).or_insert((0, f));
            e.0 += 1;
        }
    }
    let mut faces: Vec<([usize; 3], [usize; 3])> = count
        .into_iter()
        .filter(|(_, (n, _))| *n == 1)
        .map(|(k, (_, f))| (k, f))
        .collect();
    // Deterministic order, independent of the hash seed.
    faces.sort_unstable_by_key(|(k, _)| *k);
    faces.into_iter().map(|(_, f)| f).collect()
}

/// How many triangles use each undirected edge.
pub fn edge_use_counts(tris: &[[usize; 3]]) -> HashMap<[usize; 2], u32> {
    let mut count = HashMap::with_capacity(tris.len() * 2);
    for t in tris {
        for k in 0..3 {
            let (i, j) = (t[k], t[(k + 1) % 3]);
            *count.entry([i.min(j), i.max(j)]).or_insert(0) += 1;
        }
    }
    count
}

/// Edges used by exactly one triangle, oriented as in that triangle, sorted.
pub fn tri_boundary_edges(tris: &[[usize; 3]]) -> Vec<[usize; 2]> {
    let count = edge_use_counts(tris);
    let mut out = Vec::new();
    for t in tris {
        for k in 0..3 {
            let (i, j) = (t[k], t[(k + 1) % 3]);
            if count[&[i.min(j), i.max(j)]] == 1 {
                out.push([i, j]);
            }
        }
    }
    out.sort_unstable();
    out
}

/// Chains directed boundary edges into loops of node indices. Edges that do
/// not close a loop (non-manifold boundaries) end their chain where they stop.
pub fn loops(edges: &[[usize; 2]]) -> Vec<Vec<usize>> {
    let mut next: HashMap<usize, Vec<usize>> = HashMap::new();
    for &[i, j] in edges {
        next.entry(i).or_default().push(j);
    }
    let mut used: HashMap<[usize; 2], bool> = edges.iter().map(|&e| (e, false)).collect();
    let mut out = Vec::new();
    for &[s, t] in edges {
        if used[&[s, t]] {
            continue;
        }
        used.insert([s, t], true);
        let mut chain = vec![s];
        let mut cur = t;
        while cur != s {
            chain.push(cur);
            let Some(n) = next
                .get(&cur)
                .and_then(|v| v.iter().copied().find(|&n| !used[&[cur, n]]))
            else {
                break;
            };
            used.insert([cur, n], true);
            cur = n;
        }
        out.push(chain);
    }
    out
}

/// Compressed adjacency of the edge graph: for each node, its neighbours
/// (sorted, without itself). Built once; the block-sparse pattern uses it.
pub fn adjacency(n_nodes: usize, edges: &[[usize; 2]]) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); n_nodes];
    for &[i, j] in edges {
        adj[i].push(j);
        adj[j].push(i);
    }
    for a in adj.iter_mut() {
        a.sort_unstable();
        a.dedup();
    }
    adj
}

/// Disjoint sets over `0..n` (union by root, path halving): the parts of a
/// mesh's faces, the fans around a vertex.
pub struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    pub fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    pub fn root(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    pub fn union(&mut self, a: usize, b: usize) {
        let (x, y) = (self.root(a), self.root(b));
        self.parent[x] = y;
    }
}

/// Each triangle's part: triangles sharing an edge are in one part when
/// `join(f, g)` says so. Returns a root index per triangle.
pub fn edge_connected_parts(
    tris: &[[usize; 3]],
    mut join: impl FnMut(usize, usize) -> bool,
) -> Vec<usize> {
    let mut sets = UnionFind::new(tris.len());
    let mut by_edge: HashMap<[usize; 2], usize> = HashMap::with_capacity(tris.len() * 2);
    for (f, t) in tris.iter().enumerate() {
        for k in 0..3 {
            let (i, j) = (t[k], t[(k + 1) % 3]);
            let key = [i.min(j), i.max(j)];
            match by_edge.get(&key) {
                Some(&g) => {
                    if join(f, g) {
                        sets.union(f, g);
                    }
                }
                None => {
                    by_edge.insert(key, f);
                }
            }
        }
    }
    (0..tris.len()).map(|f| sets.root(f)).collect()
}
