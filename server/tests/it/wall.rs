//! `mesh::wall`: a wall from a lumen surface, checked against the geometry
//! it must have (a polygonal annulus's exact volume, rims where the tube
//! was cut), against our own reader of the Gmsh file it writes, and on
//! every real lumen surface the project ships.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use vesselsim::mesh::generate::{tube_tri, TubeSpec};
use vesselsim::mesh::orient::capped_volume;
use vesselsim::mesh::wall::intersect::self_intersections;
use vesselsim::mesh::wall::{self, Faces, Thickness, WallSpec};
use vesselsim::mesh::{Mesh, TriMesh};
use vesselsim::{Real, Vec3};
use vesselsim_io::mesh::{gmsh, read_mesh};

fn tube(around: usize, along: usize, bend: Option<Real>) -> (TriMesh, Real, Real) {
    let spec = TubeSpec {
        inner_radius: 3.0,
        wall: 0.0,
        length: 10.0,
        around,
        along,
        through: 1,
        bend_radius: bend,
        order: 1,
    };
    (tube_tri(&spec), 3.0, 10.0)
}

fn spec(t: Real, layers: usize, order: u8) -> WallSpec {
    WallSpec {
        thickness: Thickness::Uniform(t),
        layers,
        order,
        target_edge: None,
        point_arrays: Vec::new(),
    }
}

fn group<'a>(w: &'a wall::Wall, name: &str) -> &'a wall::FaceGroup {
    w.groups
        .iter()
        .find(|g| g.name == name)
        .unwrap_or_else(|| panic!("no group {name}"))
}

fn radius(p: &Vec3) -> Real {
    (p.x * p.x + p.y * p.y).sqrt()
}

/// A straight tube's wall is the prism between two regular N-gons of
/// circumradius r and r + t: its volume is exact, its rims are at the
/// cut ends with outward normals along the axis, and its groups hold the
/// nodes at those radii.
#[test]
fn straight_tube_wall_is_the_polygonal_annulus() {
    let (surface, r, len) = tube(24, 10, None);
    let t = 0.6;
    let w = wall::build(&surface, &spec(t, 2, 1)).unwrap();
    let n = 24.0;
    let exact = 0.5 * n * (2.0 * PI / n).sin() * ((r + t).powi(2) - r * r) * len;
    // Only round-off separates the two: 1e-9 relative.
    assert!(
        (w.quality.volume - exact).abs() < 1e-9 * exact,
        "volume {} vs {exact}",
        w.quality.volume
    );
    assert_eq!(w.quality.inverted, 0);
    assert_eq!(w.mesh.tets.len(), 3 * 2 * surface.tris.len());
    assert_eq!(w.rims.len(), 2);
    for rim in &w.rims {
        let at_end = rim.centre.z.abs() < 1e-9 || (rim.centre.z - len).abs() < 1e-9;
        assert!(at_end, "rim centre {:?}", rim.centre);
        // Out of the vessel: −z at z = 0, +z at z = L.
        let expected = if rim.centre.z < 0.5 * len { -1.0 } else { 1.0 };
        assert!((rim.normal.z - expected).abs() < 1e-12, "{:?}", rim.normal);
        let polygon = 0.5 * n * (2.0 * PI / n).sin() * r * r;
        assert!((rim.area - polygon).abs() < 1e-9 * polygon);
    }
    let nodes = &w.mesh.nodes;
    let inner = group(&w, "inner").faces.nodes();
    let outer = group(&w, "outer").faces.nodes();
    assert_eq!(inner.len(), surface.nodes.len());
    assert!(inner.iter().all(|&i| (radius(&nodes[i]) - r).abs() < 1e-9));
    assert!(outer
        .iter()
        .all(|&i| (radius(&nodes[i]) - r - t).abs() < 1e-9));
    for name in ["rim_0", "rim_1"] {
        let g = group(&w, name).faces.nodes();
        // Three rings (two layers) of 24 nodes, all on one end plane.
        assert_eq!(g.len(), 3 * 24, "{name}");
        let z0 = nodes[g[0]].z;
        assert!(g.iter().all(|&i| (nodes[i].z - z0).abs() < 1e-9), "{name}");
    }
    // Closed and not self-intersecting: the boundary faces of the groups
    // enclose the wall's volume.
    let mut boundary: Vec<[usize; 3]> = Vec::new();
    for g in &w.groups {
        if let Faces::Linear(f) = &g.faces {
            boundary.extend(f);
        }
    }
    let (enclosed, _) = capped_volume(nodes, &boundary);
    assert!(
        (enclosed - exact).abs() < 1e-9 * exact,
        "enclosed {enclosed}"
    );
    assert!(self_intersections(nodes, &boundary).is_empty());
}

/// An STL-like soup (every triangle with its own vertices, half of them
/// wound the other way, one repeated, one without area) is welded,
/// cleaned and wound away from the lumen.
#[test]
fn a_triangle_soup_is_welded_and_wound_outward() {
    let (surface, _, _) = tube(12, 4, None);
    let mut nodes = Vec::new();
    let mut tris = Vec::new();
    for (k, t) in surface.tris.iter().enumerate() {
        let base = nodes.len();
        nodes.extend(t.iter().map(|&i| surface.nodes[i]));
        tris.push(if k % 2 == 0 {
            [base, base + 1, base + 2]
        } else {
            [base, base + 2, base + 1]
        });
    }
    tris.push(tris[3]);
    nodes.push(nodes[0]);
    tris.push([0, 1, nodes.len() - 1]);
    let soup = TriMesh::new(nodes, tris);
    let (clean, report) = wall::clean::clean(&soup).unwrap();
    assert_eq!(clean.nodes.len(), surface.nodes.len());
    assert_eq!(clean.tris.len(), surface.tris.len());
    assert_eq!(report.duplicates, 1);
    assert_eq!(report.degenerate, 1);
    assert_eq!(report.parts, 1);
    // Wound away from the lumen: the capped surface encloses a positive volume.
    let (v, _) = capped_volume(&clean.nodes, &clean.tris);
    assert!(v > 0.0, "capped volume {v}");
}

#[test]
fn a_non_manifold_edge_is_refused_with_where() {
    let p = |x: Real, y: Real, z: Real| Vec3::new(x, y, z);
    let nodes = vec![
        p(0.0, 0.0, 0.0),
        p(1.0, 0.0, 0.0),
        p(0.5, 1.0, 0.0),
        p(0.5, -1.0, 0.0),
        p(0.5, 0.0, 1.0),
    ];
    let fin = TriMesh::new(nodes, vec![[0, 1, 2], [1, 0, 3], [0, 1, 4]]);
    let e = wall::build(&fin, &spec(0.1, 1, 1)).unwrap_err().to_string();
    assert!(
        e.contains("three or more triangles") && e.contains("(0, 0, 0)"),
        "{e}"
    );
}

/// Remeshing a fine tube to a coarser edge: the edges come near the
/// target, the triangles stay good, the vertices stay on the input
/// surface and the rims where they were.
#[test]
fn remeshing_reaches_the_target_and_keeps_the_surface() {
    let (surface, r, len) = tube(96, 120, None);
    let (clean, _) = wall::clean::clean(&surface).unwrap();
    let target = 1.0;
    let m = wall::remesh::remesh(&clean, target);
    let mut lengths: Vec<Real> = m
        .edges()
        .iter()
        .map(|&[i, j]| (m.nodes[i] - m.nodes[j]).norm())
        .collect();
    lengths.sort_by(Real::total_cmp);
    let median = lengths[lengths.len() / 2];
    // Botsch & Kobbelt's band is [4/5, 4/3] of the target.
    assert!(
        median > 0.8 * target && median < 4.0 / 3.0 * target,
        "median edge {median}"
    );
    // An equilateral mesh of the tube's area has about A / (√3/4 L²) triangles.
    let ideal = 2.0 * PI * r * len / (3f64.sqrt() / 4.0 * target * target);
    let n = m.tris.len() as Real;
    assert!(
        n > 0.5 * ideal && n < 2.0 * ideal,
        "{n} triangles, ideal {ideal}"
    );
    let mut qualities: Vec<Real> = (0..m.tris.len())
        .map(|e| {
            let [a, b, c] = m.tris[e].map(|i| m.nodes[i]);
            let s = (b - a).norm_squared() + (c - b).norm_squared() + (a - c).norm_squared();
            2.0 * 3f64.sqrt() * (b - a).cross(&(c - a)).norm() / s
        })
        .collect();
    qualities.sort_by(Real::total_cmp);
    assert!(
        qualities[0] > 0.2,
        "worst triangle quality {}",
        qualities[0]
    );
    assert!(
        qualities[qualities.len() / 2] > 0.8,
        "median quality {}",
        qualities[qualities.len() / 2]
    );
    // On the input's 96-gon: between its inradius and circumradius.
    let inradius = r * (PI / 96.0).cos();
    for p in &m.nodes {
        let q = radius(p);
        assert!(
            q > inradius - 1e-9 && q < r + 1e-9,
            "vertex {p:?} off the surface (radius {q})"
        );
    }
    let loops = m.boundary_loops();
    assert_eq!(loops.len(), 2);
    for l in loops {
        let z0 = m.nodes[l[0]].z;
        assert!(z0.abs() < 1e-12 || (z0 - len).abs() < 1e-12);
        assert!(l.iter().all(|&i| (m.nodes[i].z - z0).abs() < 1e-12));
    }
}

/// A bend tighter than the wall: offsetting the full thickness would
/// pierce the wall on the bend's inside, so it is thinned there, and the
/// result is valid.
#[test]
fn a_tight_bend_is_thinned_not_folded() {
    let (surface, r, _) = tube(24, 40, Some(4.5));
    let t = 2.0; // the inside of the bend is 1.5 from the bend's axis
    let w = wall::build(&surface, &spec(t, 1, 1)).unwrap();
    assert!(w.thinned > 0, "nothing was thinned");
    assert!(w.min_thickness_fraction < 0.8);
    assert_eq!(w.quality.inverted, 0);
    let mut boundary: Vec<[usize; 3]> = Vec::new();
    for g in &w.groups {
        if let Faces::Linear(f) = &g.faces {
            boundary.extend(f);
        }
    }
    assert!(self_intersections(&w.mesh.nodes, &boundary).is_empty());
    // Away from the bend's inside the wall keeps its full thickness.
    let outer = group(&w, "outer").faces.nodes();
    let full = outer
        .iter()
        .filter(|&&i| {
            let base = w.mesh.nodes[i % surface.nodes.len()];
            ((w.mesh.nodes[i] - base).norm() - t).abs() < 1e-9
        })
        .count();
    assert!(
        full > outer.len() / 2,
        "{full} of {} outer nodes at full thickness (r {r})",
        outer.len()
    );
}

/// The Gmsh file `mesh wall` writes reads back (by our reader) as the same
/// mesh, with every group's nodes.
#[test]
fn the_gmsh_file_reads_back_with_its_groups() {
    let (surface, _, _) = tube(12, 4, None);
    for order in [1u8, 2] {
        let w = wall::build(&surface, &spec(0.5, 2, order)).unwrap();
        let text = vesselsim_io::mesh::gmsh_writer::wall_text(&w);
        let (mesh, read) = gmsh::parse_gmsh_groups(text.as_bytes(), Path::new("wall.msh")).unwrap();
        let Mesh::Tet(m) = mesh else {
            panic!("not a tet mesh")
        };
        assert_eq!(
            m.nodes, w.mesh.nodes,
            "order {order}: coordinates round-trip exactly"
        );
        assert_eq!(m.tets, w.mesh.tets);
        assert_eq!(m.mid_edges, w.mesh.mid_edges);
        for g in &w.groups {
            let found = read
                .iter()
                .find(|r| r.name == g.name)
                .expect("group read back");
            assert_eq!(
                found.nodes,
                g.faces.nodes(),
                "order {order}: group {}",
                g.name
            );
            assert_eq!(found.dim, 2);
        }
        assert!(read
            .iter()
            .any(|r| r.name == "wall" && r.dim == 3 && r.nodes.len() == m.nodes.len()));
    }
}

/// A shipped surface: its open boundary loops as its SOURCE.txt (or its
/// header) counts them, and a wall thickness and target edge in its unit.
struct Shipped {
    path: PathBuf,
    rims: usize,
    thickness: Real,
    target: Option<Real>,
}

fn shipped_surfaces() -> Vec<Shipped> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/meshes");
    let s = |p: &str, rims, thickness, target| Shipped {
        path: root.join(p),
        rims,
        thickness,
        target,
    };
    vec![
        // mm
        s("beamadapter_vessels/carotids.stl", 3, 0.4, Some(1.5)),
        s("beamadapter_vessels/phantom.obj", 8, 0.4, Some(1.5)),
        s(
            "beamadapter_vessels/aneurysm3d_surface.obj",
            0,
            0.2,
            Some(0.5),
        ),
        s(
            "vmtk_abdominal_aorta_bifurcation/aorta-surface-open-ends.stl",
            3,
            0.8,
            Some(2.0),
        ),
        s(
            "vmtk_abdominal_aorta_bifurcation/test_vmtksurfacedecimation_test_default_params.vtp",
            0,
            0.8,
            Some(2.0),
        ),
        // cm
        s("svfsi_pipe_wall_tet/wall_inner.vtp", 2, 0.2, Some(0.25)),
        s("svfsi_pipe_wall_tet/wall_outer.vtp", 2, 0.1, Some(0.3)),
        s("svfsi_pipe_wall_tet/wall_inlet.vtp", 2, 0.05, None),
        s("svfsi_pipe_wall_tet/wall_outlet.vtp", 2, 0.05, None),
        // m
        s("tube_lumen_visual.obj", 2, 0.0006, Some(0.0015)),
    ]
}

/// Every shipped lumen surface gets a valid wall: no inverted element, no
/// self-intersection, a volume near area × thickness (within 25 %: the
/// offset of a curved surface grows or shrinks with its curvature, and
/// thinning removes some), and its rims found.
#[test]
fn every_shipped_lumen_surface_gets_a_valid_wall() {
    for Shipped {
        path,
        rims,
        thickness,
        target,
    } in shipped_surfaces()
    {
        let Mesh::Tri(surface) = read_mesh(&path).unwrap() else {
            panic!("{}: not a surface", path.display())
        };
        let mut s = spec(thickness, 1, 1);
        s.target_edge = target;
        let w = wall::build(&surface, &s).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(w.quality.inverted, 0, "{}", path.display());
        let ratio = w.quality.volume / w.nominal_volume;
        assert!(
            (0.75..1.25).contains(&ratio),
            "{}: volume ratio {ratio}",
            path.display()
        );
        let mut boundary: Vec<[usize; 3]> = Vec::new();
        for g in &w.groups {
            if let Faces::Linear(f) = &g.faces {
                boundary.extend(f);
            }
        }
        assert!(
            self_intersections(&w.mesh.nodes, &boundary).is_empty(),
            "{}",
            path.display()
        );
        assert_eq!(w.rims.len(), rims, "{}", path.display());
    }
}

/// A thickness per vertex (a linear function of z) is carried through
/// remeshing exactly, since interpolation in a triangle is exact for a
/// linear field: on a straight tube each outer node sits the local
/// thickness out from its inner one.
#[test]
fn a_thickness_per_vertex_survives_remeshing() {
    let (surface, _, _) = tube(48, 40, None);
    let law = |z: Real| 0.3 + 0.03 * z;
    let values: Vec<Real> = surface.nodes.iter().map(|p| law(p.z)).collect();
    let w = wall::build(
        &surface,
        &WallSpec {
            thickness: Thickness::PerVertex(values),
            layers: 1,
            order: 1,
            target_edge: Some(0.8),
            point_arrays: Vec::new(),
        },
    )
    .unwrap();
    assert!(w.remeshed_from.is_some());
    let n = w.surface.nodes.len();
    let mut worst: Real = 0.0;
    for v in 0..n {
        let (inner, outer) = (w.mesh.nodes[v], w.mesh.nodes[n + v]);
        worst = worst.max(((outer - inner).norm() - law(inner.z)).abs());
    }
    // Round-off only, and the inner vertex's projection onto the 48-gon
    // (the law is linear in z, which projection keeps): 1e-9.
    assert!(worst < 1e-9, "thickness off by {worst}");
    let bad = wall::build(
        &surface,
        &WallSpec {
            thickness: Thickness::PerVertex(vec![0.1; surface.nodes.len() - 1]),
            layers: 1,
            order: 1,
            target_edge: None,
            point_arrays: Vec::new(),
        },
    )
    .unwrap_err()
    .to_string();
    assert!(bad.contains("one per vertex"), "{bad}");
}

/// A segmentation's point array (a stiffness linear in z) is carried onto
/// every wall node: each layer's copy of a surface vertex takes the value
/// interpolated there (exact for a linear field, remeshed or not), each
/// mid-edge node its edge's mean. It reaches the Gmsh file as `$NodeData`
/// and reads back on the same nodes, exactly.
#[test]
fn a_point_array_is_carried_onto_the_wall_and_into_the_file() {
    use vesselsim_io::mesh::{read_mesh_file, DataArray};
    let (surface, _, _) = tube(24, 10, None);
    let law = |z: Real| 400.0 + 25.0 * z;
    let layers = 2;
    for (order, target) in [(1, None), (2, Some(1.2))] {
        let w = wall::build(
            &surface,
            &WallSpec {
                point_arrays: vec![DataArray {
                    name: "E_kPa".into(),
                    components: 1,
                    values: surface.nodes.iter().map(|p| law(p.z)).collect(),
                }],
                target_edge: target,
                ..spec(0.4, layers, order)
            },
        )
        .unwrap();
        let a = &w.point_data[0];
        assert_eq!(a.values.len(), w.mesh.nodes.len());
        let n = w.surface.nodes.len();
        // Projection onto the input keeps z to round-off; interpolation
        // of a linear field is exact: 1e-9 of the values (~700).
        for i in 0..(layers + 1) * n {
            let want = law(w.surface.nodes[i % n].z);
            assert!(
                (a.values[i] - want).abs() < 1e-9 * want,
                "order {order}: node {i}: {} against {want}",
                a.values[i]
            );
        }
        for e in w.mesh.elements10() {
            for (k, [i, j]) in vesselsim::mesh::quadratic::MID_EDGES.iter().enumerate() {
                let mean = 0.5 * (a.values[e[*i]] + a.values[e[*j]]);
                assert_eq!(a.values[e[4 + k]], mean, "order {order}");
            }
        }
        let path = std::env::temp_dir().join(format!(
            "vesselsim-wall-array-{}-{order}.msh",
            std::process::id()
        ));
        std::fs::write(&path, vesselsim_io::mesh::gmsh_writer::wall_text(&w)).unwrap();
        let read = read_mesh_file(&path).unwrap();
        let back = read
            .arrays
            .point_data
            .iter()
            .find(|d| d.name == "E_kPa")
            .expect("the array is in the file");
        assert_eq!(back.values, a.values, "order {order}: written exactly");
    }
}
