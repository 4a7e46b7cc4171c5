//! A traction on boundary faces — a force per unit rest area, fixed in
//! direction (a dead load) — as the nodal forces consistent with the
//! element's shape functions, `f_k = ∫ N_k t(x) dA` over the rest faces.
//!
//! Why not "a total force spread evenly over the selected nodes": on
//! quadratic faces that puts equal point forces on corner and mid-edge
//! nodes, which is no traction at all (a uniform traction gives a flat
//! 6-node face's corners nothing), so the answer moves with the mesh
//! instead of converging; and on any mesh a region's node count jumps as
//! it is refined. Integrated over the faces, the same physical load is
//! put on every mesh, and a bell profile (the contact patch's
//! `(1 − r²/R²)²`) has no edge for the mesh to resolve.
//!
//! The integral is taken on the reference triangle split into
//! [`SUBDIVISIONS`]² sub-triangles, each with the degree-4 rule, so that a
//! bell whose edge crosses a face is integrated to well below the
//! discretisation error of any mesh that resolves the bell at all.

use super::load::{quadratic_face_shape, FACE_RULE};
use crate::{Real, Vec3};

/// Sub-triangles along each edge of the reference triangle (64 in all).
pub const SUBDIVISIONS: usize = 8;

/// How the traction varies over the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// The same traction everywhere on the selected faces.
    Uniform,
    /// `(1 − r²/R²)²` of the distance `r` to `center` (rest positions),
    /// zero past `radius`: one at the centre, smooth (C¹) at its edge. On a
    /// flat surface it carries `π R² / 3` times the peak traction.
    Bell { center: Vec3, radius: Real },
}

impl Profile {
    /// The profile's value at `x`, in [0, 1].
    pub fn at(&self, x: Vec3) -> Real {
        match *self {
            Profile::Uniform => 1.0,
            Profile::Bell { center, radius } => {
                let s = (x - center).norm_squared() / (radius * radius);
                if s >= 1.0 {
                    0.0
                } else {
                    (1.0 - s) * (1.0 - s)
                }
            }
        }
    }

    /// Whether a face whose nodes lie within `spread` of `centroid` can
    /// meet the profile's support (a curved face bulges a little past its
    /// nodes: half their spread again covers it).
    fn may_touch(&self, centroid: Vec3, spread: Real) -> bool {
        match *self {
            Profile::Uniform => true,
            Profile::Bell { center, radius } => (centroid - center).norm() <= radius + 1.5 * spread,
        }
    }
}

/// The traction `value` (Pa) times `profile` on `faces` (3-node
/// triangles, or 6-node quadratic faces: corners, then the mid-edge nodes
/// of `ab, bc, ca`) at rest positions `x`: the nodes it loads and their
/// forces (N), each node once, in increasing order.
pub fn nodal_forces<const N: usize>(
    faces: &[[usize; N]],
    x: &[Vec3],
    value: Vec3,
    profile: Profile,
) -> (Vec<usize>, Vec<Vec3>) {
    let mut force = vec![Vec3::zeros(); x.len()];
    let mut loaded = vec![false; x.len()];
    for face in faces {
        let p = face.map(|i| x[i]);
        let centroid = p.iter().sum::<Vec3>() / N as Real;
        let spread = p.iter().map(|q| (q - centroid).norm()).fold(0.0, Real::max);
        if !profile.may_touch(centroid, spread) {
            continue;
        }
        let w = face_weights(&p, profile);
        for (&i, wk) in face.iter().zip(w) {
            if wk != 0.0 {
                force[i] += value * wk;
                loaded[i] = true;
            }
        }
    }
    let nodes: Vec<usize> = (0..x.len()).filter(|&i| loaded[i]).collect();
    let forces = nodes.iter().map(|&i| force[i]).collect();
    (nodes, forces)
}

/// `∫ N_k · profile dA` over one face at positions `p` (3 or 6 nodes).
fn face_weights<const N: usize>(p: &[Vec3; N], profile: Profile) -> [Real; N] {
    let mut out = [0.0; N];
    let m = SUBDIVISIONS;
    // Each sub-triangle's share of the reference triangle's area ½.
    let sub_area = 0.5 / (m * m) as Real;
    let h = 1.0 / m as Real;
    let mut sub = |a: [Real; 2], b: [Real; 2], c: [Real; 2]| {
        for (l, w) in FACE_RULE {
            // The rule's barycentric point in the sub-triangle, mapped to
            // the reference triangle's (ξ, η).
            let xi = l[0] * a[0] + l[1] * b[0] + l[2] * c[0];
            let eta = l[0] * a[1] + l[1] * b[1] + l[2] * c[1];
            let (n, pos, da) = shape_at(p, xi, eta);
            let g = profile.at(pos);
            if g == 0.0 {
                continue;
            }
            for k in 0..N {
                out[k] += n[k] * g * da * w * sub_area;
            }
        }
    };
    for i in 0..m {
        for j in 0..m - i {
            let (u, v) = (i as Real * h, j as Real * h);
            sub([u, v], [u + h, v], [u, v + h]);
            if i + j + 1 < m {
                sub([u + h, v], [u + h, v + h], [u, v + h]);
            }
        }
    }
    out
}

/// The shape functions at reference point `(ξ, η)` of a 3- or 6-node face,
/// the point's position and the area scale `|x_ξ × x_η|`.
fn shape_at<const N: usize>(p: &[Vec3; N], xi: Real, eta: Real) -> ([Real; N], Vec3, Real) {
    let mut n = [0.0; N];
    let (mut pos, mut dxi, mut deta) = (Vec3::zeros(), Vec3::zeros(), Vec3::zeros());
    if N == 6 {
        let (s, sx, se) = quadratic_face_shape([1.0 - xi - eta, xi, eta]);
        for k in 0..6 {
            n[k] = s[k];
            pos += p[k] * s[k];
            dxi += p[k] * sx[k];
            deta += p[k] * se[k];
        }
    } else {
        let s = [1.0 - xi - eta, xi, eta];
        for k in 0..3 {
            n[k] = s[k];
            pos += p[k] * s[k];
        }
        dxi = p[1] - p[0];
        deta = p[2] - p[0];
    }
    (n, pos, dxi.cross(&deta).norm())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat_triangle() -> [Vec3; 3] {
        [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(0.5, 1.5, 0.0),
        ]
    }

    #[test]
    fn a_uniform_traction_gives_each_corner_of_a_flat_triangle_a_third() {
        let p = flat_triangle();
        let area = 1.5;
        let w = face_weights(&p, Profile::Uniform);
        for wk in w {
            // Sums of 64 × 6 products: a few ulps of the area.
            assert!((wk - area / 3.0).abs() < 1e-13, "{w:?}");
        }
    }

    #[test]
    fn a_uniform_traction_on_a_flat_six_node_face_loads_only_its_mid_edge_nodes() {
        let [a, b, c] = flat_triangle();
        let p = [a, b, c, (a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5];
        let w = face_weights(&p, Profile::Uniform);
        for k in 0..3 {
            assert!(w[k].abs() < 1e-13, "corner {k}: {w:?}");
            assert!((w[3 + k] - 0.5).abs() < 1e-13, "mid {k}: {w:?}");
        }
    }

    #[test]
    fn a_bell_on_a_fine_flat_grid_carries_its_analytic_total() {
        // A 4 mm square in 40 × 40 × 2 triangles under a bell of radius
        // 1 mm: the total is π R² / 3 of the peak, up to the faces'
        // resolution of the bell (h = 0.1 mm: its second derivative times
        // h² over the support, ~1e-4 relative; 1e-3 allowed).
        let (m, side) = (40, 0.004);
        let h = side / m as Real;
        let x: Vec<Vec3> = (0..=m)
            .flat_map(|j| (0..=m).map(move |i| Vec3::new(i as Real * h, j as Real * h, 0.0)))
            .collect();
        let id = |i: usize, j: usize| j * (m + 1) + i;
        let mut faces = Vec::new();
        for j in 0..m {
            for i in 0..m {
                faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        let radius = 0.001;
        let bell = Profile::Bell {
            center: Vec3::new(0.0021, 0.0018, 0.0),
            radius,
        };
        let value = Vec3::new(0.0, 0.0, -1000.0);
        let (nodes, forces) = nodal_forces(&faces, &x, value, bell);
        let total: Vec3 = forces.iter().sum();
        let expect = -1000.0 * std::f64::consts::PI * radius * radius / 3.0;
        assert!(
            ((total.z - expect) / expect).abs() < 1e-3,
            "{} vs {expect}",
            total.z
        );
        assert!(total.x.abs() + total.y.abs() < 1e-15);
        // Only nodes within the bell's reach (its radius plus a face).
        for &i in &nodes {
            assert!((x[i] - Vec3::new(0.0021, 0.0018, 0.0)).norm() < radius + 2.0 * h);
        }
    }
}
