//! Element quality of a tetrahedral wall: what decides whether a solver
//! can use it (no inverted or flat element) and how stiff and accurate it
//! will be (the smallest dihedral angle, the aspect ratio).

use crate::{Real, Vec3};

/// Quality figures of a tetrahedral mesh's corners-only elements.
#[derive(Debug, Clone, PartialEq)]
pub struct TetQuality {
    pub elements: usize,
    /// Elements with volume ≤ 0.
    pub inverted: usize,
    /// The smallest dihedral angle of any element, degrees (70.5 for a
    /// regular tetrahedron).
    pub min_dihedral_deg: Real,
    /// The largest and the median aspect ratio: longest edge over 2√6 ×
    /// the inscribed radius (1 for a regular tetrahedron).
    pub max_aspect: Real,
    pub median_aspect: Real,
    /// The elements' total volume.
    pub volume: Real,
}

/// The quality of `tets` over `nodes` (only the four corners are read).
pub fn tet_quality(nodes: &[Vec3], tets: impl Iterator<Item = [usize; 4]>) -> TetQuality {
    let mut q = TetQuality {
        elements: 0,
        inverted: 0,
        min_dihedral_deg: 180.0,
        max_aspect: 0.0,
        median_aspect: 0.0,
        volume: 0.0,
    };
    let mut aspects = Vec::new();
    for t in tets {
        let p = t.map(|i| nodes[i]);
        let v = volume(p);
        q.elements += 1;
        q.volume += v;
        if !(v > 0.0) {
            q.inverted += 1;
            q.min_dihedral_deg = 0.0;
            aspects.push(Real::INFINITY);
            continue;
        }
        q.min_dihedral_deg = q.min_dihedral_deg.min(min_dihedral(p).to_degrees());
        aspects.push(aspect(p, v));
    }
    if !aspects.is_empty() {
        aspects.sort_by(Real::total_cmp);
        q.max_aspect = aspects[aspects.len() - 1];
        q.median_aspect = aspects[aspects.len() / 2];
    }
    q
}

pub fn volume([a, b, c, d]: [Vec3; 4]) -> Real {
    (b - a).cross(&(c - a)).dot(&(d - a)) / 6.0
}

/// Outward area vectors of the faces opposite each corner.
fn face_normals([a, b, c, d]: [Vec3; 4]) -> [Vec3; 4] {
    let n = |x: Vec3, y: Vec3, z: Vec3, opposite: Vec3| {
        let m = 0.5 * (y - x).cross(&(z - x));
        if m.dot(&(opposite - x)) > 0.0 {
            -m
        } else {
            m
        }
    };
    [n(b, c, d, a), n(a, c, d, b), n(a, b, d, c), n(a, b, c, d)]
}

/// The smallest of the six dihedral angles, radians: at the edge shared by
/// the faces opposite corners k and l the angle is π minus the angle
/// between their outward normals.
pub fn min_dihedral(p: [Vec3; 4]) -> Real {
    let n = face_normals(p);
    let mut min = Real::INFINITY;
    for k in 0..4 {
        for l in k + 1..4 {
            min = min.min(std::f64::consts::PI - n[k].angle(&n[l]));
        }
    }
    min
}

/// Longest edge over 2√6 r, with r = 3V / (surface area) the inscribed radius.
fn aspect(p: [Vec3; 4], v: Real) -> Real {
    let area: Real = face_normals(p).iter().map(|n| n.norm()).sum();
    let inradius = 3.0 * v / area;
    let mut longest: Real = 0.0;
    for i in 0..4 {
        for j in i + 1..4 {
            longest = longest.max((p[i] - p[j]).norm());
        }
    }
    longest / (2.0 * (6.0 as Real).sqrt() * inradius)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regular_tetrahedron() {
        let p = [
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(1.0, -1.0, -1.0),
            Vec3::new(-1.0, 1.0, -1.0),
            Vec3::new(-1.0, -1.0, 1.0),
        ];
        let v = volume(p).abs();
        // Its dihedral angle is acos(1/3) and its aspect ratio 1, by definition.
        assert!((min_dihedral(p) - (1.0f64 / 3.0).acos()).abs() < 1e-12);
        assert!((aspect(p, v) - 1.0).abs() < 1e-12);
    }
}
