//! Exact narrow phase: closest points between a triangle and a point or a
//! segment (the core of a sphere or capsule tool), with the Voronoi
//! feature of the triangle the closest point lies on (after Ericson,
//! *Real-Time Collision Detection*, §5.1).

use crate::{Real, Vec3};

/// Which part of a triangle a closest point lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Feature {
    /// Strictly inside the face.
    Face,
    /// On the edge between corners `k` and `(k + 1) % 3`.
    Edge(u8),
    /// At corner `k`.
    Vertex(u8),
}

/// The closest point of a triangle: barycentric weights of its corners and
/// the feature it lies on.
#[derive(Debug, Clone, Copy)]
pub struct TrianglePoint {
    pub point: Vec3,
    pub bary: [Real; 3],
    pub feature: Feature,
}

/// Closest point of triangle `(a, b, c)` to `p`.
pub fn point_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> TrianglePoint {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(&ap);
    let d2 = ac.dot(&ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return corner(a, 0);
    }
    let bp = p - b;
    let d3 = ab.dot(&bp);
    let d4 = ac.dot(&bp);
    if d3 >= 0.0 && d4 <= d3 {
        return corner(b, 1);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return TrianglePoint {
            point: a + ab * v,
            bary: [1.0 - v, v, 0.0],
            feature: Feature::Edge(0),
        };
    }
    let cp = p - c;
    let d5 = ab.dot(&cp);
    let d6 = ac.dot(&cp);
    if d6 >= 0.0 && d5 <= d6 {
        return corner(c, 2);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return TrianglePoint {
            point: a + ac * w,
            bary: [1.0 - w, 0.0, w],
            feature: Feature::Edge(2),
        };
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return TrianglePoint {
            point: b + (c - b) * w,
            bary: [0.0, 1.0 - w, w],
            feature: Feature::Edge(1),
        };
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    TrianglePoint {
        point: a + ab * v + ac * w,
        bary: [1.0 - v - w, v, w],
        feature: Feature::Face,
    }
}

fn corner(p: Vec3, k: u8) -> TrianglePoint {
    let mut bary = [0.0; 3];
    bary[k as usize] = 1.0;
    TrianglePoint {
        point: p,
        bary,
        feature: Feature::Vertex(k),
    }
}

/// Closest points of segments `p0 p1` and `q0 q1`: parameters `(s, t)`.
pub fn segment_segment(p0: Vec3, p1: Vec3, q0: Vec3, q1: Vec3) -> (Real, Real) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.norm_squared();
    let e = d2.norm_squared();
    let f = d2.dot(&r);
    let eps = 1e-30;
    if a <= eps && e <= eps {
        return (0.0, 0.0);
    }
    if a <= eps {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= eps {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let mut s = if denom > eps * a * e {
        ((b * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

/// The closest pair between segment `p0 p1` (a capsule's core; a sphere's
/// when `p0 = p1`) and triangle `(a, b, c)`: the segment's point and the
/// triangle's.
pub fn segment_triangle(p0: Vec3, p1: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, TrianglePoint) {
    let corners = [a, b, c];
    // The segment crossing the face: distance zero at the crossing.
    let d = p1 - p0;
    if d.norm_squared() > 0.0 {
        let n = (b - a).cross(&(c - a));
        let denom = n.dot(&d);
        if denom != 0.0 {
            let s = n.dot(&(a - p0)) / denom;
            if (0.0..=1.0).contains(&s) {
                let x = p0 + d * s;
                let tp = point_triangle(x, a, b, c);
                if (tp.point - x).norm_squared() <= 1e-24 * n.norm() {
                    return (x, tp);
                }
            }
        }
    }
    let mut best_p = p0;
    let mut best = point_triangle(p0, a, b, c);
    let mut best_d = (best.point - p0).norm_squared();
    if d.norm_squared() > 0.0 {
        let t1 = point_triangle(p1, a, b, c);
        let d1 = (t1.point - p1).norm_squared();
        if d1 < best_d {
            best_p = p1;
            best = t1;
            best_d = d1;
        }
        for k in 0..3 {
            let (e0, e1) = (corners[k], corners[(k + 1) % 3]);
            let (s, t) = segment_segment(p0, p1, e0, e1);
            let x = p0 + d * s;
            let y = e0 + (e1 - e0) * t;
            let dd = (x - y).norm_squared();
            if dd < best_d {
                // Re-derive the triangle point so its feature is exact.
                let tp = point_triangle(x, a, b, c);
                best_p = x;
                best_d = (tp.point - x).norm_squared().min(dd);
                best = tp;
            }
        }
    }
    (best_p, best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> (Vec3, Vec3, Vec3) {
        (
            Vec3::zeros(),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        )
    }

    #[test]
    fn point_triangle_features_and_barycentric_coordinates() {
        let (a, b, c) = tri();
        let inside = point_triangle(Vec3::new(0.2, 0.3, 0.7), a, b, c);
        assert_eq!(inside.feature, Feature::Face);
        assert!((inside.point - Vec3::new(0.2, 0.3, 0.0)).norm() < 1e-15);
        let rec = a * inside.bary[0] + b * inside.bary[1] + c * inside.bary[2];
        assert!((rec - inside.point).norm() < 1e-15);
        let e0 = point_triangle(Vec3::new(0.5, -1.0, 0.2), a, b, c);
        assert_eq!(e0.feature, Feature::Edge(0));
        let e1 = point_triangle(Vec3::new(1.0, 1.0, 0.0), a, b, c);
        assert_eq!(e1.feature, Feature::Edge(1));
        assert!((e1.point - Vec3::new(0.5, 0.5, 0.0)).norm() < 1e-15);
        let v2 = point_triangle(Vec3::new(-0.1, 2.0, 0.0), a, b, c);
        assert_eq!(v2.feature, Feature::Vertex(2));
        // Brute force over a fine grid of the triangle: nothing is closer.
        let p = Vec3::new(0.9, 0.8, -0.3);
        let best = point_triangle(p, a, b, c);
        let d = (best.point - p).norm();
        for i in 0..=50 {
            for j in 0..=(50 - i) {
                let q = Vec3::new(i as Real / 50.0, j as Real / 50.0, 0.0);
                assert!((q - p).norm() >= d - 1e-12);
            }
        }
    }

    #[test]
    fn segment_triangle_finds_crossings_edges_and_ends() {
        let (a, b, c) = tri();
        // Crossing the face.
        let (p, t) = segment_triangle(Vec3::new(0.2, 0.2, 1.0), Vec3::new(0.2, 0.2, -1.0), a, b, c);
        assert!((p - t.point).norm() < 1e-12 && t.feature == Feature::Face);
        // Parallel above the hypotenuse, beyond it: closest to edge 1.
        let (p, t) = segment_triangle(Vec3::new(1.0, 1.0, 0.5), Vec3::new(2.0, 2.0, 0.5), a, b, c);
        assert_eq!(t.feature, Feature::Edge(1));
        assert!((p - Vec3::new(1.0, 1.0, 0.5)).norm() < 1e-12);
        // Brute force along the segment.
        let (p0, p1) = (Vec3::new(-0.5, 0.3, 0.4), Vec3::new(0.6, -0.7, 0.1));
        let (p, t) = segment_triangle(p0, p1, a, b, c);
        let d = (p - t.point).norm();
        for i in 0..=200 {
            let x = p0 + (p1 - p0) * (i as Real / 200.0);
            let q = point_triangle(x, a, b, c);
            assert!((q.point - x).norm() >= d - 1e-12);
        }
    }
}
