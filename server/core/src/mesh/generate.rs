//! Vessel-segment generator: straight or bent tubes as a tetrahedral wall
//! ([`tube_tet`]) or a triangular mid-surface ([`tube_tri`]).
//!
//! A straight tube lies on the z axis from z = 0 to z = `length`. With
//! `bend_radius = R` the centreline is an arc of radius R in the x–z plane,
//! starting at the origin along +z and curving towards +x (centre of
//! curvature at (R, 0, 0)); `length` is then the arc length.
//!
//! Tetrahedral wall: a structured grid of `around × (along + 1) ×
//! (through + 1)` nodes, each hexahedral cell split into 6 tetrahedra by the Kuhn
//! (Freudenthal) subdivision, which is conforming across cells, including
//! across the seam where the angle wraps.
//!
//! Triangular surface: the wall's mid-surface (radius `inner_radius +
//! wall / 2`), each quad split in two, wound so the normal points into the
//! lumen (the side the blood pressure acts from, like the inner face of a
//! solid wall).

use super::{TetMesh, TriMesh};
use crate::{Real, Vec3};
use serde::Deserialize;
use std::f64::consts::PI;

/// The parameters of a generated vessel segment (scene: `[mesh] generate`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TubeSpec {
    /// Lumen radius (mesh units).
    pub inner_radius: Real,
    /// Wall thickness (mesh units).
    pub wall: Real,
    /// Length along the centreline (mesh units).
    pub length: Real,
    /// Nodes around the circumference.
    pub around: usize,
    /// Cells along the centreline.
    pub along: usize,
    /// Cells through the wall (tetrahedral tubes only).
    #[serde(default = "one")]
    pub through: usize,
    /// Radius of the centreline's bend in the x–z plane; straight when absent.
    #[serde(default)]
    pub bend_radius: Option<Real>,
    /// Element order of a tetrahedral tube: 1 (4-node) or 2 (10-node, the
    /// mid-edge nodes on the true curved wall).
    #[serde(default = "one_u8")]
    pub order: u8,
}

fn one_u8() -> u8 {
    1
}

fn one() -> usize {
    1
}

impl TubeSpec {
    /// Checks the parameters, naming the offending field.
    pub fn check(&self) -> Result<(), String> {
        let pos = |name: &str, v: Real| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v}: expected a finite number > 0"))
            }
        };
        pos("inner_radius", self.inner_radius)?;
        pos("wall", self.wall)?;
        pos("length", self.length)?;
        if self.around < 3 {
            return Err(format!("around = {}: expected at least 3", self.around));
        }
        if self.along < 1 {
            return Err(format!("along = {}: expected at least 1", self.along));
        }
        if !(1..=2).contains(&self.order) {
            return Err(format!(
                "order = {}: expected 1 (linear) or 2 (quadratic tetrahedra)",
                self.order
            ));
        }
        if self.through < 1 {
            return Err(format!("through = {}: expected at least 1", self.through));
        }
        let cells = self.around * (self.along + 1) * (self.through + 1);
        if cells > 20_000_000 {
            return Err(format!(
                "around × (along+1) × (through+1) = {cells} nodes: expected at most 20 million"
            ));
        }
        if let Some(r) = self.bend_radius {
            pos("bend_radius", r)?;
            let outer = self.inner_radius + self.wall;
            if r <= outer {
                return Err(format!(
                    "bend_radius = {r}: expected more than the outer radius {outer} (the wall would fold)"
                ));
            }
            if self.length / r >= 2.0 * PI {
                return Err(format!(
                    "bend_radius = {r} with length = {}: the arc would exceed a full turn; expected length < 2π·bend_radius",
                    self.length
                ));
            }
        }
        Ok(())
    }

    /// Position of the point at angle `theta`, radius `r`, arc length `s`.
    fn point(&self, theta: Real, r: Real, s: Real) -> Vec3 {
        let (c, sn) = (theta.cos(), theta.sin());
        match self.bend_radius {
            None => Vec3::new(r * c, r * sn, s),
            Some(rb) => {
                let phi = s / rb;
                let centre = Vec3::new(rb * (1.0 - phi.cos()), 0.0, rb * phi.sin());
                let ex = Vec3::new(phi.cos(), 0.0, -phi.sin());
                let ey = Vec3::new(0.0, 1.0, 0.0);
                centre + ex * (r * c) + ey * (r * sn)
            }
        }
    }
}

/// A tetrahedral tube wall. Panics never; call [`TubeSpec::check`] first
/// (the scene builder does) to get a clear error for bad parameters.
pub fn tube_tet(spec: &TubeSpec) -> TetMesh {
    let (na, nl, nt) = (spec.around, spec.along, spec.through);
    let idx = |i: usize, j: usize, k: usize| (j * (nt + 1) + k) * na + (i % na);
    let mut nodes = Vec::with_capacity(na * (nl + 1) * (nt + 1));
    for j in 0..=nl {
        let s = spec.length * j as Real / nl as Real;
        for k in 0..=nt {
            let r = spec.inner_radius + spec.wall * k as Real / nt as Real;
            for i in 0..na {
                let theta = 2.0 * PI * i as Real / na as Real;
                nodes.push(spec.point(theta, r, s));
            }
        }
    }
    let mut tets = Vec::with_capacity(6 * na * nl * nt);
    for j in 0..nl {
        for k in 0..nt {
            for i in 0..na {
                tets.extend(kuhn_cell(&nodes, |d| idx(i + d[0], j + d[1], k + d[2])));
            }
        }
    }
    if spec.order == 2 {
        // Each mid-edge node at the middle of its edge in the grid's
        // (angle, radius, arc length) coordinates: on the true circle and
        // the true bend, not on the chord.
        let grid = |n: usize| (n % na, n / na / (nt + 1), (n / na) % (nt + 1));
        let mut nodes = nodes;
        let mids = super::quadratic::elevate(&mut nodes, &tets, |a, b| {
            let ((ia, ja, ka), (ib, jb, kb)) = (grid(a), grid(b));
            // Across the seam (i = na − 1 to 0) the angle goes on to na.
            let (ia, ib) = match (ia, ib) {
                (0, i) if i == na - 1 => (na, i),
                (i, 0) if i == na - 1 => (i, na),
                p => p,
            };
            let half = |p: usize, q: usize| (p + q) as Real * 0.5;
            let theta = 2.0 * PI * half(ia, ib) / na as Real;
            let r = spec.inner_radius + spec.wall * half(ka, kb) / nt as Real;
            let s = spec.length * half(ja, jb) / nl as Real;
            spec.point(theta, r, s)
        });
        let elements = super::quadratic::elements10(&tets, &mids);
        return TetMesh::quadratic(nodes, &elements);
    }
    TetMesh::new(nodes, tets)
}

/// The 6 tetrahedra of one hexahedral cell by the Kuhn (Freudenthal)
/// subdivision: one per permutation of the three axes, along the path
/// 000 → e_p0 → e_p0 + e_p1 → 111. `corner(d)` gives the node at local
/// offset `d ∈ {0,1}³`; each tetrahedron is oriented positively against
/// `nodes`. Conforming across cells that share this local axis order.
pub fn kuhn_cell(nodes: &[Vec3], corner: impl Fn([usize; 3]) -> usize) -> [[usize; 4]; 6] {
    const PERMS: [[usize; 3]; 6] = [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ];
    PERMS.map(|p| {
        let mut d = [0usize; 3];
        let mut t = [corner(d); 4];
        for (step, &axis) in p.iter().enumerate() {
            d[axis] = 1;
            t[step + 1] = corner(d);
        }
        if super::tet_mesh::signed_volume(nodes, t) < 0.0 {
            t.swap(2, 3);
        }
        t
    })
}

/// A triangular tube at the wall's mid-surface.
pub fn tube_tri(spec: &TubeSpec) -> TriMesh {
    let (na, nl) = (spec.around, spec.along);
    let r = spec.inner_radius + 0.5 * spec.wall;
    let idx = |i: usize, j: usize| j * na + (i % na);
    let mut nodes = Vec::with_capacity(na * (nl + 1));
    for j in 0..=nl {
        let s = spec.length * j as Real / nl as Real;
        for i in 0..na {
            nodes.push(spec.point(2.0 * PI * i as Real / na as Real, r, s));
        }
    }
    let mut tris = Vec::with_capacity(2 * na * nl);
    for j in 0..nl {
        for i in 0..na {
            // Wound (i,j) → (i,j+1) → (i+1,j): normal = dz × dθ points to the axis.
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            tris.push([a, d, b]);
            tris.push([b, d, c]);
        }
    }
    TriMesh::new(nodes, tris)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::validate;

    fn spec(around: usize, along: usize, through: usize) -> TubeSpec {
        TubeSpec {
            inner_radius: 0.003,
            wall: 0.0006,
            length: 0.03,
            around,
            along,
            through,
            bend_radius: None,
            order: 1,
        }
    }

    #[test]
    fn tet_tube_counts_and_volume() {
        let s = spec(16, 12, 2);
        let m = tube_tet(&s);
        assert_eq!(m.nodes.len(), 16 * 13 * 3);
        assert_eq!(m.tets.len(), 6 * 16 * 12 * 2);
        let (m, warnings) = validate::validate_tet("test", m).expect("valid");
        assert!(warnings.is_empty(), "{warnings:?}");
        // Polygonal annulus area × length, exactly (flat faces between nodes).
        let poly = |r: Real| 0.5 * 16.0 * r * r * (2.0 * PI / 16.0).sin();
        let exact = (poly(0.0036) - poly(0.003)) * 0.03;
        let v: Real = (0..m.tets.len()).map(|e| m.signed_volume(e)).sum();
        assert!((v - exact).abs() < 1e-12 * exact.max(1.0), "{v} vs {exact}");
        // Boundary: inner + outer quads (2 tris each) + two annular ends.
        let faces = m.boundary_faces();
        assert_eq!(faces.len(), 2 * 2 * 16 * 12 + 2 * 2 * 16 * 2);
    }

    #[test]
    fn tri_tube_counts_normals_and_rims() {
        let m = tube_tri(&spec(12, 20, 1));
        assert_eq!(m.nodes.len(), 252);
        assert_eq!(m.tris.len(), 480);
        for t in &m.tris {
            let [a, b, c] = t.map(|i| m.nodes[i]);
            let n = (b - a).cross(&(c - a));
            let mid = (a + b + c) / 3.0;
            let radial = Vec3::new(mid.x, mid.y, 0.0);
            assert!(n.dot(&radial) < 0.0, "normal must face the lumen");
        }
        let loops = m.boundary_loops();
        assert_eq!(loops.len(), 2);
        assert!(loops.iter().all(|l| l.len() == 12));
    }

    #[test]
    fn bent_tube_keeps_wall_thickness_and_arc_length() {
        let mut s = spec(12, 24, 1);
        s.bend_radius = Some(0.02);
        s.check().expect("valid spec");
        let m = tube_tet(&s);
        validate::validate_tet("bent", m.clone()).expect("valid bent mesh");
        // Last ring centre lies on the arc at angle length / R.
        let phi: Real = 0.03 / 0.02;
        let expected = Vec3::new(0.02 * (1.0 - phi.cos()), 0.0, 0.02 * phi.sin());
        let last: Vec<Vec3> = m.nodes[m.nodes.len() - 12..].to_vec();
        let centre = last.iter().sum::<Vec3>() / 12.0;
        assert!((centre - expected).norm() < 1e-12);
        for p in &last {
            assert!(((p - centre).norm() - 0.0036).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_specs_name_the_field() {
        let mut s = spec(2, 12, 1);
        assert!(s.check().unwrap_err().contains("around"));
        s.around = 8;
        s.wall = -1.0;
        assert!(s.check().unwrap_err().contains("wall"));
        s.wall = 0.0006;
        s.bend_radius = Some(0.001);
        assert!(s.check().unwrap_err().contains("bend_radius"));
    }
}
