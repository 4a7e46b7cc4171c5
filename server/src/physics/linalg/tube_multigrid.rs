//! `TubeMultigrid`: geometric multigrid on a generated tube wall (the
//! generator's `around × (along + 1) × (through + 1)` grid of nodes), as
//! CG's preconditioner: one symmetric V-cycle per application.
//!
//! Why: the direct factor of a tube's system fills faster than the mesh
//! grows (its separators are rings of `around × through` nodes), so its
//! time grows as n^1.1–1.5 and its memory as n^1.1–1.4. A V-cycle streams
//! each level's matrix twice and the levels shrink geometrically, so with
//! an iteration count that stays flat under refinement the step costs
//! O(n) in time and memory.
//!
//! Why geometric, where smoothed aggregation failed on this problem
//! (BENCHMARKS.md, *Scaling*): a thin wall is strongly coupled through its
//! thickness, so a point smoother leaves errors smooth through the wall
//! and rough along it, and aggregates grown by strength of connection
//! came out shapeless, with nearly dense coarse operators. Here every
//! level is again a tube grid. Coarsening halves the directions in the
//! wall's plane (one of them alone when it is more than twice as fine as
//! the other, so cells stay within 2:1) and the wall's layers only when
//! they are the finest direction by 2× (keeping them keeps bending in the
//! coarse spaces). The prolongator is trilinear in grid index (at most 8
//! coarse nodes per fine node, so `Pᵀ A P` keeps a hexahedral stencil),
//! the smoother is block Gauss–Seidel over whole columns through the wall
//! (the strong direction solved exactly), and the coarsest level (at most
//! [`COARSEST_NODES`]) is factored by sparse Cholesky.
//!
//! Fixed (projected-out) components: their unit diagonal is left out of
//! the Galerkin product and they are masked out of restriction and
//! prolongation, so the coarse spaces never move them; the smoother
//! solves them exactly. The V-cycle (forward sweep, coarse correction,
//! backward sweep, from zero) is symmetric positive definite, so CG
//! applies.
//!
//! Measured (BENCHMARKS.md, *Multigrid on the tube grid*): 11–12 CG
//! iterations a step at 1e-6 from 4.7k to 296k nodes, time ∝ n^0.96 and
//! memory ∝ n^0.99 from 74k up. Each iteration reads the fine matrix about
//! five times, so on linear models the step is 2.2–5.7× the one with the
//! Cholesky factor at every size measured (in half the memory); on
//! non-linear models, whose frozen factor needs ~4 iterations, 0.63–1.35×.
//! `auto` picks it above the factor's size limit.

use super::{dense, BlockCsr, SparseCholesky};
use crate::{Mat3, Real, Vec3};

/// Levels stop coarsening at or below this many nodes (factored there).
const COARSEST_NODES: usize = 1500;
const MAX_LEVELS: usize = 16;

/// The index grid of a generated tube wall: node `(i, j, k)` (around,
/// along, through) is `(j (through + 1) + k) around + i`, periodic in `i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TubeGrid {
    pub around: usize,
    /// Cells along (nodes: `along + 1`).
    pub along: usize,
    /// Cells through the wall (nodes: `through + 1`).
    pub through: usize,
}

impl TubeGrid {
    pub fn nodes(&self) -> usize {
        self.around * (self.along + 1) * (self.through + 1)
    }

    #[inline]
    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (j * (self.through + 1) + k) * self.around + i % self.around
    }

    /// The column through the wall node `q` lies on, `j around + i` (the
    /// sweeps' order).
    #[inline]
    fn column(&self, q: usize) -> usize {
        (q / (self.around * (self.through + 1))) * self.around + q % self.around
    }

    /// The grid's spacings around, along and through the wall, measured
    /// at mid-length and mid-wall on `points` (the nodes' positions; what
    /// coarsening compares). Fails when `points` are not this grid's.
    pub fn spacings(&self, points: &[Vec3]) -> Result<[Real; 3], String> {
        if points.len() != self.nodes() {
            return Err(format!(
                "multigrid: a tube grid of {} nodes for a mesh of {}",
                self.nodes(),
                points.len()
            ));
        }
        let (jm, km) = (self.along / 2, self.through / 2);
        let dist = |p: usize, q: usize| (points[p] - points[q]).norm();
        let o = self.index(0, jm, km);
        Ok([
            dist(o, self.index(1, jm, km)),
            dist(o, self.index(0, jm + 1, km)),
            dist(o, self.index(0, jm, km + 1)),
        ])
    }
}

/// Prolongation from a coarser level: per fine node, the coarse nodes and
/// weights it interpolates (rows), and the transpose (restriction).
#[derive(Debug)]
struct Transfer {
    start: Vec<usize>,
    coarse: Vec<usize>,
    weight: Vec<Real>,
    t_start: Vec<usize>,
    t_fine: Vec<usize>,
    t_weight: Vec<Real>,
}

/// A level's matrix for the sweeps: each row's blocks split by where
/// their node lies in the sweep order — earlier columns, the row's own
/// column, later columns — so the sweeps below take a segment without a
/// test per block. `src` maps each entry back to its block in the level's
/// [`BlockCsr`], so a refresh only gathers values.
#[derive(Debug)]
struct SweepMatrix {
    start: Vec<usize>,
    own: Vec<usize>,
    later: Vec<usize>,
    cols: Vec<u32>,
    src: Vec<usize>,
    vals: Vec<Mat3>,
}

impl SweepMatrix {
    fn new(a: &BlockCsr, column_of: &[u32]) -> Self {
        let n = a.n();
        let mut m = SweepMatrix {
            start: Vec::with_capacity(n + 1),
            own: Vec::with_capacity(n),
            later: Vec::with_capacity(n),
            cols: Vec::with_capacity(a.nnz_blocks()),
            src: Vec::with_capacity(a.nnz_blocks()),
            vals: vec![Mat3::zeros(); a.nnz_blocks()],
        };
        let mut row = Vec::new();
        for node in 0..n {
            let c = column_of[node];
            m.start.push(m.cols.len());
            row.clear();
            row.extend(a.row(node));
            // Stable: earlier columns, own column, later columns.
            row.sort_by_key(|&s| column_of[a.col(s)].cmp(&c));
            let first = |pred: &dyn Fn(u32) -> bool| {
                row.iter()
                    .position(|&s| pred(column_of[a.col(s)]))
                    .unwrap_or(row.len())
            };
            m.own.push(m.start[node] + first(&|q| q >= c));
            m.later.push(m.start[node] + first(&|q| q > c));
            for &s in &row {
                m.cols.push(a.col(s) as u32);
                m.src.push(s);
            }
        }
        m.start.push(m.cols.len());
        m
    }

    /// Takes the values of `a` (the pattern it was made from).
    fn refill(&mut self, a: &BlockCsr) {
        for (v, &s) in self.vals.iter_mut().zip(&self.src) {
            *v = a.values[s];
        }
    }

    /// `Σ A_ij x_j` over the blocks `range` of one row.
    #[inline]
    fn partial(&self, range: std::ops::Range<usize>, x: &[Vec3]) -> Vec3 {
        let mut acc = Vec3::zeros();
        for s in range {
            acc += self.vals[s] * x[self.cols[s] as usize];
        }
        acc
    }
}

#[derive(Debug)]
struct Level {
    grid: TubeGrid,
    /// This level's matrix (the fine one copied in; coarse ones Galerkin
    /// products), fixed components projected out.
    a: BlockCsr,
    /// 1 for a free component, 0 for a fixed one.
    free: Vec<Vec3>,
    /// The sweeps' matrix (none on the coarsest level).
    sweep: Option<SweepMatrix>,
    /// The inverse of each `(i, j)` column's `3 (through + 1)` square
    /// diagonal block, row-major, one after the other.
    column_inverse: Vec<Real>,
    /// To the next coarser level (none on the coarsest).
    down: Option<Transfer>,
    /// The coarsest level's factor.
    direct: Option<SparseCholesky>,
    b: Vec<Vec3>,
    x: Vec<Vec3>,
    r: Vec<Vec3>,
    local: Vec<Real>,
}

/// Scratch for a refresh, sized at build so that a refresh allocates
/// nothing.
#[derive(Debug)]
struct RefreshScratch {
    /// Per coarse node: the slot of block `(row, node)` in the row being
    /// accumulated.
    slot_of: Vec<usize>,
    constrained: Vec<usize>,
    dense: Vec<Real>,
    inverse: Vec<Real>,
}

/// The hierarchy and its scratch space; applying or refreshing it
/// allocates nothing.
#[derive(Debug)]
pub struct TubeMultigrid {
    levels: Vec<Level>,
    scratch: RefreshScratch,
    /// Wall time of the last build or refresh (s).
    pub setup_seconds: Real,
}

/// Linear interpolation weights from `nc` to `nf` cells in one direction:
/// for each fine node, up to two `(coarse node, weight)`.
fn weights_1d(nf: usize, nc: usize, periodic: bool) -> Vec<Vec<(usize, Real)>> {
    let nodes = if periodic { nf } else { nf + 1 };
    (0..nodes)
        .map(|f| {
            let t = f as Real * nc as Real / nf as Real;
            let i0 = (t.floor() as usize).min(if periodic { nc - 1 } else { nc });
            let w1 = t - i0 as Real;
            let i1 = if periodic { (i0 + 1) % nc } else { i0 + 1 };
            let mut w = vec![(i0, 1.0 - w1)];
            if w1 > 1e-12 {
                w.push((i1, w1));
            }
            w
        })
        .collect()
}

impl Transfer {
    fn new(fine: TubeGrid, coarse: TubeGrid) -> Self {
        let wa = weights_1d(fine.around, coarse.around, true);
        let wl = weights_1d(fine.along, coarse.along, false);
        let wt = weights_1d(fine.through, coarse.through, false);
        let n = fine.nodes();
        let mut rows: Vec<Vec<(usize, Real)>> = vec![Vec::new(); n];
        for j in 0..=fine.along {
            for k in 0..=fine.through {
                for i in 0..fine.around {
                    let row = &mut rows[fine.index(i, j, k)];
                    for &(a, x) in &wa[i] {
                        for &(l, y) in &wl[j] {
                            for &(t, z) in &wt[k] {
                                row.push((coarse.index(a, l, t), x * y * z));
                            }
                        }
                    }
                }
            }
        }
        let mut t_rows: Vec<Vec<(usize, Real)>> = vec![Vec::new(); coarse.nodes()];
        for (f, row) in rows.iter().enumerate() {
            for &(c, w) in row {
                t_rows[c].push((f, w));
            }
        }
        // Compressed rows: start offsets, indices, weights.
        let compress = |rows: &[Vec<(usize, Real)>]| {
            let mut start = vec![0];
            let (mut idx, mut weight) = (Vec::new(), Vec::new());
            for row in rows {
                for &(c, w) in row {
                    idx.push(c);
                    weight.push(w);
                }
                start.push(idx.len());
            }
            (start, idx, weight)
        };
        let (start, coarse, weight) = compress(&rows);
        let (t_start, t_fine, t_weight) = compress(&t_rows);
        Transfer {
            start,
            coarse,
            weight,
            t_start,
            t_fine,
            t_weight,
        }
    }
}

/// The next coarser grid and its spacings, or none when no direction can
/// be halved. In the wall's plane, a direction is halved unless it is
/// already more than twice as coarse as the other (so cells drift no
/// further than 2:1 from square); through the wall only when it is the
/// finest direction by 2× or nothing else can be halved — the columns'
/// exact solve makes a fine through-wall spacing harmless to the
/// smoother, and keeping the layers keeps the wall's bending in the
/// coarse spaces.
fn coarsen(g: TubeGrid, h: [Real; 3]) -> Option<(TubeGrid, [Real; 3])> {
    // Along, at least 2 coarse cells: from fewer, a tube with fixed ends
    // has more coarse rings than free fine ones (a singular product).
    let can = [g.around >= 8, g.along >= 4, g.through >= 2];
    let around = can[0] && (!can[1] || h[0] <= 2.0 * h[1]);
    let along = can[1] && (!can[0] || h[1] <= 2.0 * h[0]);
    let in_plane = match (around, along) {
        (true, true) => h[0].min(h[1]),
        (true, false) => h[0],
        (false, true) => h[1],
        (false, false) => Real::INFINITY,
    };
    let through = can[2] && 2.0 * h[2] <= in_plane;
    if !(around || along || through) {
        return None;
    }
    let half = |n: usize, yes: bool| if yes { n.div_ceil(2) } else { n };
    let c = TubeGrid {
        around: half(g.around, around),
        along: half(g.along, along),
        through: half(g.through, through),
    };
    let hc = [
        h[0] * g.around as Real / c.around as Real,
        h[1] * g.along as Real / c.along as Real,
        h[2] * g.through as Real / c.through as Real,
    ];
    Some((c, hc))
}

/// `free[i][c] ← 1` for a free component of `a`, 0 for a projected-out
/// one (unit diagonal, nothing else in its row).
fn read_fixed_components(a: &BlockCsr, free: &mut [Vec3]) {
    for (i, fi) in free.iter_mut().enumerate() {
        *fi = Vec3::from_fn(|c, _| {
            let lone = a.row(i).all(|k| {
                let v = a.values[k];
                (0..3).all(|d| (a.col(k) == i && d == c) || v[(c, d)] == 0.0)
            });
            let d = a.values[a.diag_slot(i)][(c, c)];
            if lone && d == 1.0 {
                0.0
            } else {
                1.0
            }
        });
    }
}

/// `a` with the unit diagonal of fixed components removed.
fn without_fixed(a: &BlockCsr, free: &[Vec3], k: usize, i: usize) -> Mat3 {
    let v = a.values[k];
    if a.col(k) == i {
        v - Mat3::from_diagonal(&free[i].map(|f| 1.0 - f))
    } else {
        v
    }
}

/// The block pattern of `Pᵀ A P` (`nc` coarse nodes).
fn galerkin_pattern(a: &BlockCsr, p: &Transfer, nc: usize) -> BlockCsr {
    let mut seen = vec![usize::MAX; nc];
    let mut edges = Vec::new();
    for ci in 0..nc {
        for t in p.t_start[ci]..p.t_start[ci + 1] {
            for k in a.row(p.t_fine[t]) {
                let g = a.col(k);
                for s in p.start[g]..p.start[g + 1] {
                    let cj = p.coarse[s];
                    if cj > ci && seen[cj] != ci {
                        seen[cj] = ci;
                        edges.push([ci, cj]);
                    }
                }
            }
        }
    }
    BlockCsr::from_edges(nc, &edges)
}

/// `ac ← Pᵀ A P` on `ac`'s pattern, with the fixed components' unit
/// diagonal of `a` left out; coarse components with no stiffness of their
/// own (every fine node they reach is fixed) become fixed in `free_c`.
fn galerkin_into(
    a: &BlockCsr,
    free: &[Vec3],
    p: &Transfer,
    ac: &mut BlockCsr,
    free_c: &mut [Vec3],
    scratch: &mut RefreshScratch,
) {
    ac.set_zero();
    let slot_of = &mut scratch.slot_of;
    for ci in 0..ac.n() {
        for k in ac.row(ci) {
            slot_of[ac.col(k)] = k;
        }
        for t in p.t_start[ci]..p.t_start[ci + 1] {
            let (f, wf) = (p.t_fine[t], p.t_weight[t]);
            for k in a.row(f) {
                let g = a.col(k);
                let blk = without_fixed(a, free, k, f) * wf;
                for s in p.start[g]..p.start[g + 1] {
                    ac.values[slot_of[p.coarse[s]]] += blk * p.weight[s];
                }
            }
        }
    }
    scratch.constrained.clear();
    for (i, fc) in free_c.iter_mut().enumerate() {
        let d = ac.values[ac.diag_slot(i)];
        let scale = d.diagonal().amax();
        *fc = Vec3::from_fn(|c, _| {
            if scale == 0.0 || d[(c, c)] <= 1e-14 * scale {
                0.0
            } else {
                1.0
            }
        });
        if *fc != Vec3::repeat(1.0) {
            scratch.constrained.push(i);
        }
    }
    ac.project(free_c, &scratch.constrained);
}

/// `out ← m⁻¹` for the symmetric positive definite `w × w` row-major `m`
/// (overwritten by its Cholesky factor); false if not positive definite.
fn spd_inverse(m: &mut [Real], w: usize, out: &mut [Real]) -> bool {
    if !dense::cholesky(m, w, w) {
        return false;
    }
    out.fill(0.0);
    for c in 0..w {
        out[c * w + c] = 1.0;
        dense::solve(m, w, w, &mut out[c..], w);
    }
    true
}

/// Relative diagonal shifts tried in turn when a block that is positive
/// definite in exact arithmetic is only semi-definite in floating point
/// (a Galerkin product over a direction with a few cells and fixed ends).
const SHIFTS: [Real; 3] = [0.0, 1e-12, 1e-9];

/// The inverses of the columns' diagonal blocks, into `out` (dense: a
/// column is a few nodes through the wall).
fn column_inverses_into(
    a: &BlockCsr,
    g: TubeGrid,
    out: &mut [Real],
    scratch: &mut RefreshScratch,
) -> Result<(), String> {
    let m = g.through + 1;
    let w = 3 * m;
    let (dense, inverse) = (&mut scratch.dense[..w * w], &mut scratch.inverse[..w * w]);
    for (c, target) in out.chunks_exact_mut(w * w).enumerate() {
        let (i, j) = (c % g.around, c / g.around);
        let mut scale: Real = 0.0;
        let fill = |dense: &mut [Real], shift: Real| {
            dense.fill(0.0);
            for k1 in 0..m {
                for k2 in 0..m {
                    if let Some(s) = a.slot(g.index(i, j, k1), g.index(i, j, k2)) {
                        let v = a.values[s];
                        for r in 0..3 {
                            for q in 0..3 {
                                dense[(3 * k1 + r) * w + 3 * k2 + q] += 0.5 * v[(r, q)];
                                dense[(3 * k2 + q) * w + 3 * k1 + r] += 0.5 * v[(r, q)];
                            }
                        }
                    }
                }
            }
            for d in 0..w {
                dense[d * w + d] += shift;
            }
        };
        fill(dense, 0.0);
        for d in 0..w {
            scale = scale.max(dense[d * w + d]);
        }
        let ok = SHIFTS.iter().any(|&s| {
            fill(dense, s * scale);
            spd_inverse(dense, w, inverse)
        });
        if !ok {
            return Err(format!(
                "multigrid: column ({i}, {j}) of a {g:?} level is not positive definite"
            ));
        }
        target.copy_from_slice(inverse);
    }
    Ok(())
}

/// `x_col ← (x_col or 0) + D_col⁻¹ acc` for the column's nodes.
#[inline]
fn column_update(
    inv: &[Real],
    acc: &[Real],
    g: TubeGrid,
    i: usize,
    j: usize,
    x: &mut [Vec3],
    add: bool,
) {
    let w = acc.len();
    for k in 0..=g.through {
        let node = g.index(i, j, k);
        let mut v = Vec3::zeros();
        for c in 0..3 {
            let row = &inv[(3 * k + c) * w..(3 * k + c + 1) * w];
            v[c] = row.iter().zip(acc).map(|(p, q)| p * q).sum();
        }
        if add {
            x[node] += v;
        } else {
            x[node] = v;
        }
    }
}

impl Level {
    /// The storage of a level on `grid` with matrix `a` (values filled by
    /// [`TubeMultigrid::refresh`]).
    fn new(grid: TubeGrid, a: BlockCsr, coarsest: bool) -> Result<Self, String> {
        let n = a.n();
        let column_of: Vec<u32> = (0..n).map(|q| grid.column(q) as u32).collect();
        let w = 3 * (grid.through + 1);
        let (sweep, column_inverse, direct) = if coarsest {
            (None, Vec::new(), Some(SparseCholesky::analyse(&a)?))
        } else {
            let columns = grid.around * (grid.along + 1);
            (
                Some(SweepMatrix::new(&a, &column_of)),
                vec![0.0; columns * w * w],
                None,
            )
        };
        Ok(Level {
            grid,
            a,
            free: vec![Vec3::repeat(1.0); n],
            sweep,
            column_inverse,
            down: None,
            direct,
            b: vec![Vec3::zeros(); n],
            x: vec![Vec3::zeros(); n],
            r: vec![Vec3::zeros(); n],
            local: vec![0.0; w],
        })
    }

    /// The forward block Gauss–Seidel sweep from `x = 0`, then the
    /// residual `r = b − A x`. From zero, a column's update needs only the
    /// blocks towards earlier columns (later ones are still zero), and
    /// afterwards each column's equations hold up to the blocks towards
    /// later columns, so `r = −(those blocks) x`: together one matrix
    /// product's traffic instead of two.
    fn forward_from_zero(&mut self) {
        self.sweep_columns(true);
        let a = self.sweep.as_ref().expect("a level above the coarsest");
        for (node, rn) in self.r.iter_mut().enumerate() {
            *rn = -a.partial(a.later[node]..a.start[node + 1], &self.x);
        }
    }

    /// One block Gauss–Seidel sweep over the columns: forward from zero
    /// (blocks towards earlier columns only, `x_col` set), or backward
    /// over whole rows (`x_col` corrected).
    fn sweep_columns(&mut self, from_zero: bool) {
        let Level {
            grid,
            sweep,
            column_inverse,
            b,
            x,
            local,
            ..
        } = self;
        let g = *grid;
        let a = sweep.as_ref().expect("a level above the coarsest");
        let w = local.len();
        let columns = column_inverse.chunks_exact(w * w).enumerate();
        let mut one = |(c, inv): (usize, &[Real])| {
            let (i, j) = (c % g.around, c / g.around);
            for k in 0..=g.through {
                let node = g.index(i, j, k);
                let end = if from_zero {
                    a.own[node]
                } else {
                    a.start[node + 1]
                };
                let acc = b[node] - a.partial(a.start[node]..end, x);
                local[3 * k..3 * k + 3].copy_from_slice(acc.as_slice());
            }
            column_update(inv, local, g, i, j, x, !from_zero);
        };
        if from_zero {
            columns.for_each(&mut one);
        } else {
            columns.rev().for_each(&mut one);
        }
    }
}

impl TubeMultigrid {
    /// Builds the hierarchy for `a` on the tube grid `grid` with spacings
    /// `h` ([`TubeGrid::spacings`]). Fixed components are read off `a`: a
    /// unit diagonal and nothing else in row and column.
    pub fn build(a: &BlockCsr, grid: TubeGrid, mut h: [Real; 3]) -> Result<Self, String> {
        if grid.nodes() != a.n() {
            return Err(format!(
                "multigrid: a tube grid of {} nodes for a system of {}",
                grid.nodes(),
                a.n()
            ));
        }
        // Symbolic: the grids, transfers and patterns of every level.
        let mut cur_grid = grid;
        let mut cur_a = a.clone();
        let mut levels: Vec<Level> = Vec::new();
        loop {
            let next = if cur_grid.nodes() <= COARSEST_NODES || levels.len() + 1 >= MAX_LEVELS {
                None
            } else {
                coarsen(cur_grid, h)
            };
            let Some((cg, hc)) = next else {
                levels.push(Level::new(cur_grid, cur_a, true)?);
                break;
            };
            h = hc;
            let p = Transfer::new(cur_grid, cg);
            let coarse_a = galerkin_pattern(&cur_a, &p, cg.nodes());
            let mut level = Level::new(cur_grid, cur_a, false)?;
            level.down = Some(p);
            levels.push(level);
            cur_grid = cg;
            cur_a = coarse_a;
        }
        let widest = levels
            .iter()
            .map(|l| 3 * (l.grid.through + 1))
            .max()
            .unwrap_or(3);
        let most = levels.iter().map(|l| l.a.n()).max().unwrap_or(0);
        let mut mg = TubeMultigrid {
            levels,
            scratch: RefreshScratch {
                slot_of: vec![0; most],
                constrained: Vec::with_capacity(most),
                dense: vec![0.0; widest * widest],
                inverse: vec![0.0; widest * widest],
            },
            setup_seconds: 0.0,
        };
        let t0 = std::time::Instant::now();
        mg.refresh(a)?;
        mg.setup_seconds += t0.elapsed().as_secs_f64();
        Ok(mg)
    }

    /// Recomputes every level's numbers for `a` (the pattern it was built
    /// for; a non-linear model's new tangent), allocating nothing: the
    /// fixed components, the Galerkin products, the column inverses and
    /// the coarsest factor.
    pub fn refresh(&mut self, a: &BlockCsr) -> Result<(), String> {
        let t0 = std::time::Instant::now();
        let fine = &mut self.levels[0];
        if a.n() != fine.a.n() || a.nnz_blocks() != fine.a.nnz_blocks() {
            return Err(format!(
                "multigrid: refreshed with a matrix of {} nodes and {} blocks, built for {} and {}",
                a.n(),
                a.nnz_blocks(),
                fine.a.n(),
                fine.a.nnz_blocks()
            ));
        }
        fine.a.values.copy_from_slice(&a.values);
        read_fixed_components(&fine.a, &mut fine.free);
        for l in 0..self.levels.len() {
            let (done, rest) = self.levels.split_at_mut(l + 1);
            let cur = &mut done[l];
            if let Some(ch) = cur.direct.as_mut() {
                let scale = (0..cur.a.n())
                    .map(|i| cur.a.values[cur.a.diag_slot(i)].diagonal().amax())
                    .fold(0.0, Real::max);
                let mut added = 0.0;
                let mut ok = false;
                for &s in &SHIFTS {
                    for i in 0..cur.a.n() {
                        let d = cur.a.diag_slot(i);
                        cur.a.values[d] += Mat3::identity() * (s * scale - added);
                    }
                    added = s * scale;
                    if ch.factor(&cur.a).is_ok() {
                        ok = true;
                        break;
                    }
                }
                if !ok {
                    return Err(format!(
                        "multigrid: the coarsest level ({:?}) is not positive definite",
                        cur.grid
                    ));
                }
                continue;
            }
            cur.sweep
                .as_mut()
                .expect("a level above the coarsest")
                .refill(&cur.a);
            column_inverses_into(&cur.a, cur.grid, &mut cur.column_inverse, &mut self.scratch)?;
            let next = &mut rest[0];
            galerkin_into(
                &cur.a,
                &cur.free,
                cur.down.as_ref().expect("a level above the coarsest"),
                &mut next.a,
                &mut next.free,
                &mut self.scratch,
            );
        }
        self.setup_seconds = t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Grids, fine first.
    pub fn grids(&self) -> Vec<TubeGrid> {
        self.levels.iter().map(|l| l.grid).collect()
    }

    /// Stored 3×3 blocks of every level's matrix over the fine one's
    /// (what a cycle streams, against one matrix product).
    pub fn operator_complexity(&self) -> Real {
        let blocks: usize = self.levels.iter().map(|l| l.a.nnz_blocks()).sum();
        blocks as Real / self.levels[0].a.nnz_blocks() as Real
    }

    /// `z ← M⁻¹ r`: one V-cycle from zero.
    pub fn apply(&mut self, r: &[Vec3], z: &mut [Vec3]) {
        let first = &mut self.levels[0];
        first.b.copy_from_slice(r);
        cycle(&mut self.levels);
        z.copy_from_slice(&self.levels[0].x);
    }
}

fn cycle(levels: &mut [Level]) {
    let (cur, rest) = levels.split_first_mut().expect("a level");
    if let Some(ch) = cur.direct.as_mut() {
        ch.solve(&cur.b, &mut cur.x);
        return;
    }
    cur.forward_from_zero();
    let next = &mut rest[0];
    let p = cur.down.as_ref().expect("a level above the coarsest");
    for (ri, fi) in cur.r.iter_mut().zip(&cur.free) {
        *ri = ri.component_mul(fi);
    }
    for (c, bc) in next.b.iter_mut().enumerate() {
        let mut acc = Vec3::zeros();
        for t in p.t_start[c]..p.t_start[c + 1] {
            acc += cur.r[p.t_fine[t]] * p.t_weight[t];
        }
        *bc = acc;
    }
    cycle(rest);
    let next = &rest[0];
    for (f, xf) in cur.x.iter_mut().enumerate() {
        let mut acc = Vec3::zeros();
        for s in p.start[f]..p.start[f + 1] {
            acc += next.x[p.coarse[s]] * p.weight[s];
        }
        *xf += acc.component_mul(&cur.free[f]);
    }
    cur.sweep_columns(false);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::linalg::{dot, Cg, CgSettings, Preconditioner};

    /// The implicit-Euler matrix `M + h² K` (fixed nodes projected out) of
    /// a thin-walled tensor-mass tube, its free mask and rest positions.
    fn tube_system(
        around: usize,
        along: usize,
        through: usize,
        fixed: &str,
    ) -> (BlockCsr, Vec<Vec3>, Vec<Vec3>) {
        let text = format!(
            "[mesh]\ngenerate = {{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = {around}, along = {along}, through = {through} }}\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"tensor-mass\"\n[solver]\ndt = 1e-3\n{fixed}"
        );
        let sim = crate::scene::build("mg", &text, &crate::scene::NoFiles).unwrap();
        let sys = &sim.system;
        let x = sim.state.x.clone();
        let mut a = sys.pattern.clone();
        sys.stiffness(&x, &mut a);
        let h = 1e-3;
        for v in &mut a.values {
            *v *= h * h;
        }
        for i in 0..sys.n() {
            let d = a.diag_slot(i);
            a.values[d] += Mat3::identity() * sys.mass[i];
        }
        a.project(sys.fixed.free(), sys.fixed.constrained());
        (a, sys.fixed.free().to_vec(), x)
    }

    const ENDS: &str = "[[fixed]]\nselect = { open_ends = true }\n";

    fn grid(around: usize, along: usize, through: usize) -> TubeGrid {
        TubeGrid {
            around,
            along,
            through,
        }
    }

    fn pseudo_random(free: &[Vec3], seed: u64) -> Vec<Vec3> {
        let mut s = seed;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as Real / (1u64 << 53) as Real - 0.5
        };
        free.iter()
            .map(|f| Vec3::new(next(), next(), next()).component_mul(f))
            .collect()
    }

    #[test]
    fn interpolation_weights_sum_to_one_and_reproduce_linear_fields() {
        for &(nf, nc) in &[(8, 4), (9, 5), (5, 3), (64, 32), (7, 7), (3, 2)] {
            let w = weights_1d(nf, nc, false);
            assert_eq!(w.len(), nf + 1);
            for (f, ws) in w.iter().enumerate() {
                let sum: Real = ws.iter().map(|p| p.1).sum();
                // Products and sums of a few ratios of small integers.
                assert!((sum - 1.0).abs() < 1e-14, "{nf}->{nc}, node {f}: {sum}");
                // A field linear along the tube is interpolated exactly
                // (coarse node c sits at fine coordinate c · nf / nc).
                let at: Real = ws
                    .iter()
                    .map(|&(c, x)| x * c as Real * nf as Real / nc as Real)
                    .sum();
                assert!((at - f as Real).abs() < 1e-12, "{nf}->{nc}, node {f}: {at}");
                assert!(ws.iter().all(|&(c, x)| c <= nc && x > 0.0));
            }
            // Around the tube the grid closes: node indices wrap, weights
            // still sum to one.
            let w = weights_1d(nf, nc, true);
            assert_eq!(w.len(), nf);
            for ws in &w {
                assert!((ws.iter().map(|p| p.1).sum::<Real>() - 1.0).abs() < 1e-14);
                assert!(ws.iter().all(|&(c, _)| c < nc));
            }
        }
    }

    #[test]
    fn coarsening_halves_the_finest_directions_keeps_the_wall_and_ends() {
        // The 74k-node tube: 192 × 128 × 2 cells of 0.11 × 0.23 × 0.3 mm.
        let mut g = grid(192, 128, 2);
        let mut h = [0.108, 0.234, 0.3];
        let (c, hc) = coarsen(g, h).unwrap();
        // Around is more than twice as fine as along: only it is halved.
        assert_eq!(c, grid(96, 128, 2));
        assert!((hc[0] - 0.216).abs() < 1e-12);
        let (c2, _) = coarsen(c, hc).unwrap();
        // Now within 2:1 of each other: both halved; the wall kept.
        assert_eq!(c2, grid(48, 64, 2));
        // Down to the end: nodes fall at every level, the grid stays a
        // tube (at least 4 around, 2 along, 1 through) and the walk stops
        // where nothing can be halved.
        let mut levels = 0;
        while let Some((c, hc)) = coarsen(g, h) {
            assert!(c.nodes() < g.nodes(), "{g:?} -> {c:?}");
            assert!(c.around >= 4 && c.along >= 2 && c.through >= 1, "{c:?}");
            (g, h) = (c, hc);
            levels += 1;
            assert!(levels < 40);
        }
        assert!(
            g.around < 8 && g.along < 4 && g.through < 2,
            "stopped at {g:?}"
        );
        // A thick wall of fine layers: through is coarsened first.
        let (c, _) = coarsen(grid(36, 24, 8), [0.6, 1.25, 0.075]).unwrap();
        assert_eq!(c.through, 4);
    }

    #[test]
    fn fixed_components_are_read_off_the_projected_matrix() {
        // One end fixed in x and y only, the other fully: the mask the
        // hierarchy reads back must be the scene's.
        let fixed = "[[fixed]]\nselect = { box = { min = [-1, -1, -1e-6], max = [1, 1, 1e-6] } }\naxes = [\"x\", \"y\"]\n[[fixed]]\nselect = { box = { min = [-1, -1, 0.029999], max = [1, 1, 1] } }\n";
        let (a, free, x) = tube_system(36, 24, 2, fixed);
        assert!(free.iter().any(|f| *f == Vec3::new(0.0, 0.0, 1.0)));
        assert!(free.iter().any(|f| *f == Vec3::zeros()));
        let mg = TubeMultigrid::build(&a, grid(36, 24, 2), grid(36, 24, 2).spacings(&x).unwrap())
            .unwrap();
        assert_eq!(mg.levels[0].free, free);
    }

    #[test]
    fn the_v_cycle_is_symmetric_positive_definite_and_linear() {
        let (a, free, x) = tube_system(36, 24, 2, ENDS);
        let mut mg =
            TubeMultigrid::build(&a, grid(36, 24, 2), grid(36, 24, 2).spacings(&x).unwrap())
                .unwrap();
        assert!(mg.grids().len() >= 2, "{:?}", mg.grids());
        let n = a.n();
        let (u, v) = (pseudo_random(&free, 1), pseudo_random(&free, 2));
        let (mut mu, mut mv) = (vec![Vec3::zeros(); n], vec![Vec3::zeros(); n]);
        mg.apply(&u, &mut mu);
        mg.apply(&v, &mut mv);
        // vᵀ M⁻¹ u = uᵀ M⁻¹ v: forward sweep before the coarse correction,
        // backward after, an exact coarsest solve. Round-off of sums of
        // ~10⁴ terms: 1e-11 relative.
        let (vmu, umv) = (dot(&v, &mu), dot(&u, &mv));
        let scale = dot(&u, &mu).abs().max(dot(&v, &mv).abs());
        assert!((vmu - umv).abs() < 1e-11 * scale, "{vmu:e} vs {umv:e}");
        assert!(dot(&u, &mu) > 0.0 && dot(&v, &mv) > 0.0);
        // Linear: M⁻¹(u + 2v) = M⁻¹u + 2 M⁻¹v (each cycle starts from zero).
        let w: Vec<Vec3> = u.iter().zip(&v).map(|(p, q)| p + q * 2.0).collect();
        let mut mw = vec![Vec3::zeros(); n];
        mg.apply(&w, &mut mw);
        let big = mw.iter().map(|p| p.norm()).fold(0.0, Real::max);
        for (p, (q, r)) in mw.iter().zip(mu.iter().zip(&mv)) {
            assert!((p - q - r * 2.0).norm() < 1e-11 * big);
        }
        // Fixed components pass through untouched (their rows are the
        // identity).
        for ((z, r), f) in mu.iter().zip(&u).zip(&free) {
            for c in 0..3 {
                if f[c] == 0.0 {
                    assert!((z[c] - r[c]).abs() <= 1e-12 * big);
                }
            }
        }
    }

    /// CG with the given preconditioner on `a x = b` to `tol`.
    fn solve(
        a: &BlockCsr,
        x0: &[Vec3],
        g: TubeGrid,
        kind: Preconditioner,
        b: &[Vec3],
        tol: Real,
        cap: usize,
    ) -> (Vec<Vec3>, usize, Real) {
        let mut cg = Cg::new(a.n());
        cg.set_tube_grid(g, x0);
        cg.set_preconditioner(a, kind);
        assert_eq!(cg.preconditioner(), kind);
        let mut x = vec![Vec3::zeros(); a.n()];
        let r = cg.solve(
            a,
            b,
            &mut x,
            CgSettings {
                max_iterations: cap,
                tolerance: tol,
            },
        );
        (x, r.iterations, r.relative_residual)
    }

    #[test]
    fn cg_iterations_stay_flat_under_refinement_and_reach_the_cholesky_answer() {
        // The same wall, 2× finer around and along (10.5k → 42k nodes), and
        // 2× finer through it instead (→ 20k). The condition number of
        // M + h²K grows ~4× per halving of h; block-Jacobi CG's iterations
        // double. (The 2.7k-node tube is only compared with the direct
        // answer: its hierarchy is two levels with a large exact coarse
        // solve, and converges faster than any deeper one.)
        let mut counts = Vec::new();
        for &(na, nl, nt) in &[(36, 24, 2), (72, 48, 2), (144, 96, 2), (72, 48, 4)] {
            let (a, free, x0) = tube_system(na, nl, nt, ENDS);
            let g = grid(na, nl, nt);
            let b = pseudo_random(&free, 3);
            let (x, it, res) = solve(&a, &x0, g, Preconditioner::Multigrid, &b, 1e-10, 200);
            assert!(res <= 1e-10, "{g:?}: {it} iterations, residual {res:e}");
            if na == 36 {
                // Against the direct answer: a relative residual of 1e-10
                // in a system of condition ~10⁵ bounds the error by 1e-5.
                let (exact, _, _) = solve(&a, &x0, g, Preconditioner::Cholesky, &b, 1e-14, 5);
                let scale = exact.iter().map(|v| v.norm()).fold(0.0, Real::max);
                for (p, q) in x.iter().zip(&exact) {
                    assert!((p - q).norm() < 1e-5 * scale);
                }
                continue;
            }
            counts.push(it);
            if na == 72 && nt == 2 {
                // Block-Jacobi is not within 5× of it.
                let (_, _, bj) = solve(&a, &x0, g, Preconditioner::BlockJacobi, &b, 1e-10, 5 * it);
                assert!(
                    bj > 1e-10,
                    "block-Jacobi converged within {} iterations",
                    5 * it
                );
            }
        }
        eprintln!("CG to 1e-10 with the V-cycle: {counts:?} iterations");
        // Flat: each refinement adds at most a few iterations, whatever
        // the direction (measured 2.7k → 20k nodes: see the message).
        assert!(
            counts[1] <= counts[0] + 4 && counts[2] <= counts[0] + 4,
            "{counts:?}"
        );
        assert!(counts.iter().all(|&c| c <= 30), "{counts:?}");
    }

    #[test]
    fn a_grid_that_is_not_the_mesh_is_refused() {
        let (a, _, x) = tube_system(36, 24, 2, ENDS);
        let err = grid(36, 23, 2).spacings(&x).unwrap_err();
        assert!(err.contains("nodes"), "{err}");
        let h = grid(36, 24, 2).spacings(&x).unwrap();
        let err = TubeMultigrid::build(&a, grid(36, 23, 2), h).unwrap_err();
        assert!(err.contains("nodes"), "{err}");
        // And CG falls back to block-Jacobi rather than fail.
        let mut cg = Cg::new(a.n());
        cg.set_tube_grid(grid(36, 23, 2), &x);
        cg.set_preconditioner(&a, Preconditioner::Multigrid);
        assert_eq!(cg.preconditioner(), Preconditioner::BlockJacobi);
    }

    #[test]
    fn a_refresh_in_place_equals_a_fresh_build() {
        // A non-linear model's new tangent on the same pattern: here the
        // same tube stiffened 3×. Refilling the hierarchy must give the
        // cycle a fresh build gives (same operations, same order: equal
        // to round-off), and must not allocate (no_alloc tests a
        // non-linear model stepping with multigrid).
        let (a, free, x) = tube_system(36, 24, 2, ENDS);
        let g = grid(36, 24, 2);
        let mut stiffer = a.clone();
        for v in &mut stiffer.values {
            *v *= 3.0;
        }
        // Keep the fixed components' unit diagonal.
        stiffer.project(
            &free,
            &(0..a.n())
                .filter(|&i| free[i] != Vec3::repeat(1.0))
                .collect::<Vec<_>>(),
        );
        let mut refreshed = TubeMultigrid::build(&a, g, g.spacings(&x).unwrap()).unwrap();
        refreshed.refresh(&stiffer).unwrap();
        let mut fresh = TubeMultigrid::build(&stiffer, g, g.spacings(&x).unwrap()).unwrap();
        let r = pseudo_random(&free, 5);
        let (mut z1, mut z2) = (vec![Vec3::zeros(); a.n()], vec![Vec3::zeros(); a.n()]);
        refreshed.apply(&r, &mut z1);
        fresh.apply(&r, &mut z2);
        let big = z2.iter().map(|v| v.norm()).fold(0.0, Real::max);
        for (p, q) in z1.iter().zip(&z2) {
            assert!((p - q).norm() <= 1e-13 * big, "{p} vs {q}");
        }
        // A matrix of another pattern is refused, not misread.
        let (other, _, _) = tube_system(36, 24, 1, ENDS);
        assert!(refreshed.refresh(&other).is_err());
    }

    #[test]
    fn few_cells_along_with_fixed_ends_still_give_a_working_hierarchy() {
        // 384 around and 3 cells along (the review's degenerate case):
        // along is not halved below 2 coarse cells, and CG converges.
        let (a, free, x) = tube_system(384, 3, 1, ENDS);
        let g = grid(384, 3, 1);
        let b = pseudo_random(&free, 7);
        let (_, it, res) = solve(&a, &x, g, Preconditioner::Multigrid, &b, 1e-10, 200);
        assert!(res <= 1e-10, "{it} iterations, residual {res:e}");
        let mg = TubeMultigrid::build(&a, g, g.spacings(&x).unwrap()).unwrap();
        assert!(mg.grids().iter().all(|l| l.along == 3), "{:?}", mg.grids());
    }
}
