//! Quadratic (10-node) tetrahedra (issue 16): the patch test, forces and
//! stiffness against finite differences, and the measured convergence
//! order on the Lamé tube against its analytic solution — a reference we
//! did not write — with linear tetrahedra on the same meshes beside it.

use crate::common;

use common::{held_system, lame, patch_error, Rng};
use vesselsim::mesh::generate::{tube_tet, TubeSpec};
use vesselsim::mesh::TetMesh;
use vesselsim::physics::forcefield::tet10::FemLinearTet10;
use vesselsim::physics::forcefield::{FemLinearTet, ForceField};
use vesselsim::physics::linalg::{BlockCsr, CgSettings};
use vesselsim::physics::material::Lame;
use vesselsim::physics::statics::solve_static;
use vesselsim::{Mat3, Real, Vec3};

const INNER: Real = 0.003;
const WALL: Real = 0.001;

/// A straight tube of `around × along × through` cells, of cells about as
/// long as they are wide at the lumen.
fn tube(around: usize, through: usize, order: u8) -> TetMesh {
    let along = (through * 2).max(2);
    let cell = 2.0 * std::f64::consts::PI * INNER / around as Real;
    tube_tet(&TubeSpec {
        inner_radius: INNER,
        wall: WALL,
        length: cell * along as Real,
        around,
        along,
        through,
        bend_radius: None,
        order,
    })
}

fn field(m: &TetMesh, l: Lame) -> (Box<dyn ForceField>, BlockCsr) {
    let pattern = BlockCsr::from_edges(m.nodes.len(), &m.edges());
    let ff: Box<dyn ForceField> = match m.order() {
        2 => Box::new(FemLinearTet10::new(&m.nodes, &m.elements10(), l, &pattern).unwrap()),
        _ => Box::new(FemLinearTet::new(&m.nodes, &m.tets, l, &pattern)),
    };
    (ff, pattern)
}

fn force(ff: &dyn ForceField, x: &[Vec3]) -> Vec<Vec3> {
    let mut f = vec![Vec3::zeros(); x.len()];
    ff.add_force(x, &mut f);
    f
}

/// Every node on the tube's boundary (lumen, outer wall, end caps).
fn boundary_nodes(m: &TetMesh) -> Vec<usize> {
    let mut on = vec![false; m.nodes.len()];
    for f in m.boundary_faces() {
        for i in f {
            on[i] = true;
        }
    }
    (0..m.nodes.len()).filter(|&i| on[i]).collect()
}

/// Checks `ff` at `x` against central differences: the force against
/// `−∇E` (every `stride`-th node, step `h`) and `K v` against the force's
/// derivative along a random `v` (step `hv`), each to `tol` of its scale.
fn check_differences(
    ff: &dyn ForceField,
    pattern: &BlockCsr,
    x: &[Vec3],
    rng: &mut Rng,
    stride: usize,
    (h, hv): (Real, Real),
    tol: Real,
) {
    let f = force(ff, x);
    let scale = f.iter().map(|v| v.norm()).fold(0.0, Real::max);
    let mut worst: Real = 0.0;
    for i in (0..x.len()).step_by(stride) {
        for c in 0..3 {
            let (mut xp, mut xm) = (x.to_vec(), x.to_vec());
            xp[i][c] += h;
            xm[i][c] -= h;
            let g = (ff.energy(&xp) - ff.energy(&xm)) / (2.0 * h);
            worst = worst.max((f[i][c] + g).abs());
        }
    }
    assert!(
        worst < tol * scale,
        "force off −∇E by {worst:e} (scale {scale:e})"
    );
    let mut k = pattern.clone();
    k.values.iter_mut().for_each(|b| *b = Mat3::zeros());
    ff.add_stiffness(x, &mut k, 1.0);
    let v: Vec<Vec3> = (0..x.len()).map(|_| rng.vec3()).collect();
    let mut kv = vec![Vec3::zeros(); x.len()];
    k.mul(&v, &mut kv);
    let xp: Vec<Vec3> = x.iter().zip(&v).map(|(a, b)| a + b * hv).collect();
    let xm: Vec<Vec3> = x.iter().zip(&v).map(|(a, b)| a - b * hv).collect();
    let (fp, fm) = (force(ff, &xp), force(ff, &xm));
    let kmax = kv.iter().map(|a| a.norm()).fold(0.0, Real::max);
    for i in 0..x.len() {
        let d = -(fp[i] - fm[i]) / (2.0 * hv);
        assert!(
            (d - kv[i]).norm() < tol * kmax,
            "node {i}: {d:?} against {:?}",
            kv[i]
        );
    }
}

#[test]
fn the_generator_places_mid_edge_nodes_on_the_true_wall() {
    // Every mid-edge node of a lumen or outer-wall edge lies on its
    // circle (the element is curved with the wall), not on the chord.
    let m = tube(8, 1, 2);
    assert_eq!(m.order(), 2);
    let mids = m.mid_edges.as_ref().unwrap();
    let mut on_circle = 0;
    for (t, mid) in m.tets.iter().zip(mids) {
        for (k, [i, j]) in vesselsim::mesh::quadratic::MID_EDGES.iter().enumerate() {
            let (a, b) = (m.nodes[t[*i]], m.nodes[t[*j]]);
            let r = |p: Vec3| p.x.hypot(p.y);
            for radius in [INNER, INNER + WALL] {
                if (r(a) - radius).abs() < 1e-12 && (r(b) - radius).abs() < 1e-12 {
                    let p = m.nodes[mid[k]];
                    assert!((r(p) - radius).abs() < 1e-12, "{p:?} off r = {radius}");
                    // An edge that turns round the axis is curved with the
                    // wall (an axial one is straight on the cylinder).
                    if (a.xy() - b.xy()).norm() > 1e-9 {
                        assert!((p - (a + b) * 0.5).norm() > 1e-6, "on the chord");
                        on_circle += 1;
                    }
                }
            }
        }
    }
    assert!(on_circle > 0);
    // A mid-edge node per edge: nodes = corners + edges.
    let corners = 8 * 3 * 2;
    assert_eq!(
        m.nodes.len(),
        corners + vesselsim::mesh::topology::element_edges(&m.tets).len()
    );
}

#[test]
fn force_is_minus_energy_gradient_and_stiffness_its_derivative() {
    // Central differences of the energy and of the force on a randomly
    // deformed curved mesh. The model is linear, so the differences are
    // exact up to round-off: tolerance 1e-6 of the force's scale.
    let m = tube(8, 1, 2);
    let (ff, pattern) = field(&m, lame(0.45));
    let mut rng = Rng::new(7);
    let x: Vec<Vec3> = m.nodes.iter().map(|p| p + rng.vec3() * 4e-5).collect();
    check_differences(&*ff, &pattern, &x, &mut rng, 7, (1e-8, 1e-7), 1e-6);
}

#[test]
fn patch_test_reproduces_a_linear_field_on_curved_elements() {
    // Isoparametric elements reproduce a linear field whatever their
    // curvature: boundary nodes given u = G X + c, the interior solved
    // for, must carry the same field. Tolerance 1e-8 of the imposed
    // displacement: what CG at 1e-13 leaves after round-off.
    let m = tube(12, 2, 2);
    let (ff, pattern) = field(&m, lame(0.4));
    let boundary = boundary_nodes(&m);
    assert!(boundary.len() < m.nodes.len(), "no interior node");
    let g = Mat3::new(0.01, -0.004, 0.002, 0.003, -0.006, 0.001, 0.0, 0.002, 0.008);
    let c = Vec3::new(1e-4, -2e-4, 5e-5);
    let worst = patch_error(ff, pattern, &m.nodes, &boundary, (g, c));
    assert!(
        worst < 1e-8 * 1e-4,
        "interior off the linear field by {worst:e} m"
    );
}

fn cg() -> CgSettings {
    CgSettings {
        max_iterations: 20_000,
        tolerance: 1e-13,
    }
}

/// The Lamé solution of a thick tube without body force: `u = (A r + B/r)
/// e_r`, `u_z = 0` (plane strain). Any A, B solve the Navier equations.
fn lame_displacement(p: Vec3) -> Vec3 {
    let (a, b) = (1e-3, 1e-3 * INNER * INNER);
    let r = p.x.hypot(p.y);
    let ur = a * r + b / r;
    Vec3::new(p.x / r * ur, p.y / r * ur, 0.0)
}

/// The largest nodal error (m) of the solved interior, the boundary given
/// the exact displacement; and the node count.
fn lame_error(around: usize, through: usize, order: u8) -> (Real, usize) {
    let m = tube(around, through, order);
    let (ff, pattern) = field(&m, lame(0.45));
    let boundary = boundary_nodes(&m);
    let sys = held_system(ff, pattern, &boundary, m.nodes.len());
    let mut x = m.nodes.clone();
    for &i in &boundary {
        x[i] += lame_displacement(m.nodes[i]);
    }
    solve_static(&sys, &mut x, 1e-12, 3, cg());
    let err = x
        .iter()
        .zip(&m.nodes)
        .map(|(xi, p)| (xi - p - lame_displacement(*p)).norm())
        .fold(0.0, Real::max);
    (err, m.nodes.len())
}

#[test]
fn quadratic_tetrahedra_converge_at_third_order_on_the_lame_tube() {
    // Three meshes, each halving the cell size. The measured order of
    // the largest nodal error is ≥ 2.5 for P2 (theory: h³ in the L²
    // norm, as fast or faster at the nodes; measured 3.4–3.7), and from
    // the second mesh on P2 is more accurate than P1 with as many nodes
    // (P1 on the next finer mesh; on the coarsest, 12 cells round, it is
    // not: measured 7.5e-9 against 4.1e-9 m).
    let levels = [(12, 1), (24, 2), (48, 4)];
    let p2: Vec<(Real, usize)> = levels.iter().map(|&(a, t)| lame_error(a, t, 2)).collect();
    let p1: Vec<(Real, usize)> = levels.iter().map(|&(a, t)| lame_error(a, t, 1)).collect();
    let order = |e: &[(Real, usize)], k: usize| (e[k].0 / e[k + 1].0).log2();
    eprintln!(
        "P2 (error m, nodes): {p2:?}, orders {:.2} {:.2}",
        order(&p2, 0),
        order(&p2, 1)
    );
    eprintln!(
        "P1 (error m, nodes): {p1:?}, orders {:.2} {:.2}",
        order(&p1, 0),
        order(&p1, 1)
    );
    let scale = 1e-3 * (INNER + WALL);
    assert!(p2[2].0 < 1e-3 * scale, "P2 finest error {:e} m", p2[2].0);
    assert!(order(&p2, 1) >= 2.5, "P2 order {:.2}", order(&p2, 1));
    for k in 1..2 {
        assert_eq!(p2[k].1, p1[k + 1].1, "as many nodes");
        assert!(
            p2[k].0 < p1[k + 1].0,
            "P2 level {k} ({:e} m, {} nodes) not better than P1 level {} ({:e} m, {} nodes)",
            p2[k].0,
            p2[k].1,
            k + 1,
            p1[k + 1].0,
            p1[k + 1].1
        );
    }
}

/// A quadratic tube written as Gmsh 2.2 (type 11, Gmsh's node order) and
/// as legacy VTK (type 24, VTK's), read back: the same elements.
#[test]
fn gmsh_and_vtk_quadratic_tetrahedra_read_back_in_one_node_order() {
    let m = tube(6, 1, 2);
    let elements = m.elements10();
    let dir = std::env::temp_dir().join(format!("vesselsim-p2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut msh = String::from("$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n");
    msh += &format!("{}\n", m.nodes.len());
    for (i, p) in m.nodes.iter().enumerate() {
        msh += &format!("{} {:.17e} {:.17e} {:.17e}\n", i + 1, p.x, p.y, p.z);
    }
    msh += &format!("$EndNodes\n$Elements\n{}\n", elements.len());
    for (e, el) in elements.iter().enumerate() {
        // Gmsh lists edge 23 (VTK's node 9) before edge 13 (VTK's 8).
        let mut g = *el;
        g.swap(8, 9);
        let ids: Vec<String> = g.iter().map(|i| (i + 1).to_string()).collect();
        msh += &format!("{} 11 2 0 1 {}\n", e + 1, ids.join(" "));
    }
    msh += "$EndElements\n";
    let mut vtk =
        String::from("# vtk DataFile Version 3.0\np2\nASCII\nDATASET UNSTRUCTURED_GRID\n");
    vtk += &format!("POINTS {} double\n", m.nodes.len());
    for p in &m.nodes {
        vtk += &format!("{:.17e} {:.17e} {:.17e}\n", p.x, p.y, p.z);
    }
    vtk += &format!("CELLS {} {}\n", elements.len(), 11 * elements.len());
    for el in &elements {
        let ids: Vec<String> = el.iter().map(|i| i.to_string()).collect();
        vtk += &format!("10 {}\n", ids.join(" "));
    }
    vtk += &format!("CELL_TYPES {}\n", elements.len());
    vtk += &"24\n".repeat(elements.len());
    for (name, text) in [("p2.msh", msh), ("p2.vtk", vtk)] {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let read = match vesselsim_io::mesh::read_mesh(&path).unwrap() {
            vesselsim::mesh::Mesh::Tet(t) => t,
            other => panic!("{name}: {other:?}"),
        };
        assert_eq!(read.order(), 2, "{name}");
        assert_eq!(read.elements10(), elements, "{name}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The shipped quadratic scene builds as fem-linear on 10-node
/// tetrahedra, its mass positive at every node and summing to the wall's
/// (HRZ lumping), and steps, as do fem-corotational and fem-stvk; the
/// edge-based models are refused by name.
#[test]
fn a_quadratic_scene_runs_fem_linear_and_refuses_the_edge_models() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/scenes/tet_fem_linear_p2_468.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let dir = path.parent().unwrap();
    let mut sim =
        vesselsim::scene::build("p2.toml", &text, &vesselsim_io::SceneDir::new(dir)).unwrap();
    assert_eq!(sim.info.element_kind.name(), "tetrahedron10");
    let mass: Real = sim.system.mass.iter().sum();
    assert!(sim.system.mass.iter().all(|&m| m > 0.0));
    // ρ π (b² − a²) L of the tube, to the faceting of the 18-gon: the
    // curved elements hold the true volume to 0.1 %.
    let (a, b, l) = (0.003, 0.0036, 0.03);
    let exact = 1060.0 * std::f64::consts::PI * (b * b - a * a) * l;
    assert!(
        (mass / exact - 1.0).abs() < 1e-3,
        "mass {mass} against {exact}"
    );
    for _ in 0..5 {
        sim.step().expect("step refused");
    }
    assert!(sim.is_finite() && sim.max_displacement() > 0.0);
    for kind in ["fem-corotational", "fem-stvk"] {
        let t = text.replace("kind = \"fem-linear\"", &format!("kind = \"{kind}\""));
        let mut other =
            vesselsim::scene::build("p2.toml", &t, &vesselsim_io::SceneDir::new(dir)).unwrap();
        assert_eq!(other.info.model, kind);
        for _ in 0..5 {
            other.step().expect(kind);
        }
        // Small strains: the non-linear wall moves as the linear one, to
        // the geometric non-linearity of a 2 kPa load (a few percent).
        let (a, b) = (sim.max_displacement(), other.max_displacement());
        assert!((a - b).abs() < 0.05 * a, "linear {a:e} m, {kind} {b:e} m");
    }
    for kind in ["tensor-mass", "mass-spring", "tensor-mass-stvk"] {
        let t = text.replace("kind = \"fem-linear\"", &format!("kind = \"{kind}\""));
        let err = vesselsim::scene::build("p2.toml", &t, &vesselsim_io::SceneDir::new(dir))
            .err()
            .expect(kind)
            .to_string();
        assert!(
            err.contains("model.kind") && err.contains("quadratic") && err.contains(kind),
            "{kind}: {err}"
        );
    }
}

#[test]
fn non_linear_quadratic_forces_and_tangents_match_finite_differences_and_ignore_rotation() {
    // The non-linear models, corotational and St Venant–Kirchhoff:
    // central differences of the energy and of the force at a large
    // random deformation (1e-4 m on 0.5 mm cells), tolerance 1e-5 of the
    // scale (the differences' truncation, h² of a smooth field, is far
    // below it); and a rigid rotation of the rest shape by 60° gives zero
    // force (to 1e-9 of the force of a 1 % strain).
    use vesselsim::physics::forcefield::tet10::{FemCorotationalTet10, StvkTet10};
    let m = tube(8, 1, 2);
    let pattern = BlockCsr::from_edges(m.nodes.len(), &m.edges());
    let e10 = m.elements10();
    let models: [(&str, Box<dyn ForceField>); 2] = [
        (
            "fem-corotational",
            Box::new(
                FemCorotationalTet10::new(&m.nodes, &e10, lame(0.45), &pattern, false).unwrap(),
            ),
        ),
        (
            "fem-stvk",
            Box::new(StvkTet10::new(&m.nodes, &e10, lame(0.45), &pattern).unwrap()),
        ),
    ];
    let rot = nalgebra::Rotation3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::FRAC_PI_3);
    let turned: Vec<Vec3> = m.nodes.iter().map(|p| rot * p).collect();
    let stretched: Vec<Vec3> = m
        .nodes
        .iter()
        .map(|p| Vec3::new(p.x, p.y, 1.01 * p.z))
        .collect();
    let largest = |f: Vec<Vec3>| f.iter().map(|v| v.norm()).fold(0.0, Real::max);
    for (name, ff) in &models {
        let mut rng = Rng::new(11);
        let x: Vec<Vec3> = m.nodes.iter().map(|p| p + rng.vec3() * 1e-4).collect();
        check_differences(&**ff, &pattern, &x, &mut rng, 5, (1e-8, 1e-8), 1e-5);
        let ref_force = largest(force(&**ff, &stretched));
        let ghost = largest(force(&**ff, &turned));
        assert!(
            ghost < 1e-9 * ref_force,
            "{name}: a rotation pulls with {ghost:e} N (1 % strain: {ref_force:e} N)"
        );
    }
}

/// The Lamé tube under internal pressure `p`, plane strain: `u_r = A r +
/// B / r` with `A = p a² (1 + ν)(1 − 2ν) / (E (b² − a²))` and
/// `B = p a² b² (1 + ν) / (E (b² − a²))`.
fn lame_under_pressure(p: Vec3, pressure: Real, e: Real, nu: Real) -> Vec3 {
    let (a, b) = (INNER, INNER + WALL);
    let d = e * (b * b - a * a);
    let ca = pressure * a * a * (1.0 + nu) * (1.0 - 2.0 * nu) / d;
    let cb = pressure * a * a * b * b * (1.0 + nu) / d;
    let r = p.x.hypot(p.y);
    let ur = ca * r + cb / r;
    Vec3::new(p.x / r * ur, p.y / r * ur, 0.0)
}

/// The largest nodal error of a P2 tube under 2 kPa in the lumen, its
/// end caps held at the analytic displacement; `consistent` loads the
/// 6-node faces through their shape functions, otherwise each face's
/// four flat triangles get a third of their `A n` per corner.
fn pressure_error(around: usize, through: usize, consistent: bool) -> Real {
    use vesselsim::physics::load::{quadratic_face_loads, Load};
    let (pressure, e, nu) = (2.0e3, 5.0e5, 0.45);
    let m = tube(around, through, 2);
    let (ff, pattern) = field(&m, lame(nu));
    let r = |i: usize| m.nodes[i].x.hypot(m.nodes[i].y);
    let length = m.nodes.iter().map(|p| p.z).fold(0.0, Real::max);
    let ends: Vec<usize> = (0..m.nodes.len())
        .filter(|&i| m.nodes[i].z < 1e-12 || m.nodes[i].z > length - 1e-12)
        .collect();

    let mids = m.mid_edges.as_ref().unwrap();
    let inner6: Vec<[usize; 6]> =
        vesselsim::mesh::quadratic::boundary_faces6(&m.nodes, &m.tets, mids)
            .into_iter()
            .filter(|f| f.iter().all(|&i| (r(i) - INNER).abs() < 1e-9))
            .collect();
    let load = if consistent {
        let rest = inner6
            .iter()
            .map(|f| quadratic_face_loads(&f.map(|i| m.nodes[i])))
            .collect();
        Load::QuadraticPressure {
            faces: inner6,
            pressure,
            rest_loads: Some(rest),
        }
    } else {
        let faces: Vec<[usize; 3]> = inner6
            .iter()
            .flat_map(|&[a, b, c, ab, bc, ca]| {
                [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]
            })
            .collect();
        Load::Pressure {
            rest_area_normals: Some(Load::area_normals(&faces, &m.nodes)),
            faces,
            pressure,
        }
    };
    let mut sys = held_system(ff, pattern, &ends, m.nodes.len());
    sys.loads.push(load);
    let mut x = m.nodes.clone();
    for &i in &ends {
        x[i] += lame_under_pressure(m.nodes[i], pressure, e, nu);
    }
    solve_static(&sys, &mut x, 1e-12, 3, cg());
    x.iter()
        .zip(&m.nodes)
        .map(|(xi, p)| (xi - p - lame_under_pressure(*p, pressure, e, nu)).norm())
        .fold(0.0, Real::max)
}

#[test]
fn a_pressure_on_quadratic_faces_keeps_third_order_on_the_lame_tube() {
    // The load consistent with the quadratic shape functions keeps the
    // order of the element (≥ 2.5 between the two finer meshes, measured
    // 2.62; the lumen moves 42 µm, the finest error is below a thousandth
    // of it, measured 1.3e-4); the lumped load on the split faces, what
    // collision sees, does not (measured order 0.81, 70× further off on
    // the finest mesh).
    let levels = [(12, 1), (24, 2), (48, 4)];
    let exact = lame_under_pressure(Vec3::new(INNER, 0.0, 0.0), 2.0e3, 5.0e5, 0.45).norm();
    let good: Vec<Real> = levels
        .iter()
        .map(|&(a, t)| pressure_error(a, t, true))
        .collect();
    let split: Vec<Real> = levels
        .iter()
        .map(|&(a, t)| pressure_error(a, t, false))
        .collect();
    let order = |e: &[Real]| (e[1] / e[2]).log2();
    eprintln!(
        "u_r(a) = {exact:e} m; consistent {good:?} (order {:.2}), split {split:?} (order {:.2})",
        order(&good),
        order(&split)
    );
    assert!(
        order(&good) >= 2.5,
        "consistent load: order {:.2}",
        order(&good)
    );
    assert!(
        good[2] < 1e-3 * exact,
        "consistent load: {:e} m of {exact:e}",
        good[2]
    );
    assert!(
        split[2] > good[2],
        "the split load is no worse: {split:?} against {good:?}"
    );
}

/// `fem-stvk` on linear tetrahedra is the energy of `tensor-mass-stvk`
/// evaluated the same way: the two scenes step to the same state, bit for
/// bit.
#[test]
fn fem_stvk_on_linear_tetrahedra_is_tensor_mass_stvk() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/scenes/tet_fem_linear_468.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let dir = path.parent().unwrap();
    let run = |kind: &str| {
        let t = text.replace("kind = \"fem-linear\"", &format!("kind = \"{kind}\""));
        let mut sim =
            vesselsim::scene::build("p1.toml", &t, &vesselsim_io::SceneDir::new(dir)).unwrap();
        for _ in 0..5 {
            sim.step().expect(kind);
        }
        sim.state.x
    };
    let (a, b) = (run("fem-stvk"), run("tensor-mass-stvk"));
    assert!(a.iter().zip(&b).all(|(p, q)| p == q));
}

#[test]
fn a_visual_surface_follows_the_curved_wall_through_the_quadratic_shape_functions() {
    // Points on the true lumen (radius INNER) between the mesh's nodes,
    // mapped into the P2 tube and into the P1 tube of the same corners.
    use vesselsim::collision::BarycentricMapping;
    let (p1, p2) = (tube(12, 1, 1), tube(12, 1, 2));
    let length = p1.nodes.iter().map(|q| q.z).fold(0.0, Real::max);
    let points: Vec<Vec3> = (0..40)
        .map(|k| {
            let a = 0.37 + k as Real * 0.61;
            let z = length * (0.1 + 0.8 * ((k * 7) % 40) as Real / 40.0);
            Vec3::new(INNER * a.cos(), INNER * a.sin(), z)
        })
        .collect();
    let (m1, m2) = (
        BarycentricMapping::onto_tets(&points, &p1),
        BarycentricMapping::onto_tets(&points, &p2),
    );
    assert_eq!((m1.corners, m2.corners), (4, 10));
    // On the curved wall, in a curved element (the host is the one that
    // holds the point, not the straight tetrahedron that does): nothing
    // extrapolated beyond the quadratic face's distance from the circle.
    assert!(
        m2.max_outside < 1e-3 * INNER,
        "P2 outside by {}",
        m2.max_outside
    );
    // Both reproduce the rest positions (an affine field) to round-off.
    let mut out = vec![Vec3::zeros(); points.len()];
    for (m, x) in [(&m1, &p1.nodes), (&m2, &p2.nodes)] {
        m.apply(x, &mut out);
        for (o, p) in out.iter().zip(&points) {
            assert!((o - p).norm() < 1e-12 * INNER, "{o} vs {p}");
        }
    }
    // A smooth non-affine field (an ovalising, bending-like displacement):
    // P2 interpolates it to third order, P1 to second. At 12 around the
    // P2 error must be at least ten times smaller (measured 22×).
    let u = |q: &Vec3| {
        Vec3::new(
            0.1 * q.x * q.x / INNER,
            0.05 * q.x * q.y / INNER,
            0.2 * q.y * q.z / INNER,
        )
    };
    let moved = |m: &TetMesh| -> Vec<Vec3> { m.nodes.iter().map(|q| q + u(q)).collect() };
    let error = |m: &BarycentricMapping, x: &[Vec3]| -> Real {
        let mut out = vec![Vec3::zeros(); points.len()];
        m.apply(x, &mut out);
        out.iter()
            .zip(&points)
            .map(|(o, p)| (o - (p + u(p))).norm())
            .fold(0.0, Real::max)
    };
    let (e1, e2) = (error(&m1, &moved(&p1)), error(&m2, &moved(&p2)));
    assert!(e2 * 10.0 < e1, "P2 {e2:e} m against P1 {e1:e} m");
}

/// A smooth problem with a body force and its exact solution: the thick
/// tube's wall held at its outer surface and loaded by its weight along
/// its axis, inner surface free — anti-plane shear, `u = u_z(r) e_z` with
/// `μ (u'' + u'/r) = −ρ g`, `u(b) = 0`, `u'(a) = 0`:
/// `u_z = ρg (b² − r²) / 4μ + ρg a² ln(r/b) / 2μ` (exact 3D elasticity for
/// any ν; the end caps are given it). Returns the largest nodal error of
/// the solved wall (m), with the body force taken consistently
/// (`∫ ρ N_i dV`) or from the lumped masses.
fn weight_error(around: usize, through: usize, consistent: bool) -> Real {
    let m = tube(around, through, 2);
    let l = lame(0.3);
    let (ff, pattern) = field(&m, l);
    let (a, b) = (INNER, INNER + WALL);
    let (rho, g) = (1060.0, 9.81);
    let exact = |p: Vec3| {
        let r = p.x.hypot(p.y);
        Vec3::new(
            0.0,
            0.0,
            rho * g * (b * b - r * r) / (4.0 * l.mu)
                + rho * g * a * a * (r / b).ln() / (2.0 * l.mu),
        )
    };
    let zmax = m.nodes.iter().map(|p| p.z).fold(0.0, Real::max);
    let held: Vec<usize> = (0..m.nodes.len())
        .filter(|&i| {
            let p = m.nodes[i];
            (p.x.hypot(p.y) - b).abs() < 1e-9 || p.z.abs() < 1e-12 || (p.z - zmax).abs() < 1e-12
        })
        .collect();
    let mut sys = held_system(ff, pattern, &held, m.nodes.len());
    let mass = vesselsim::physics::mass::lumped_tet(&m, rho);
    let weights = vesselsim::physics::mass::body_force_weights(&m, rho);
    sys.mass = mass;
    sys.loads = vec![vesselsim::physics::load::Load::Gravity {
        acceleration: Vec3::new(0.0, 0.0, g),
        weights: consistent.then_some(weights),
    }];
    let mut x = m.nodes.clone();
    for &i in &held {
        x[i] += exact(m.nodes[i]);
    }
    solve_static(&sys, &mut x, 1e-12, 3, cg());
    x.iter()
        .zip(&m.nodes)
        .map(|(xi, p)| (xi - p - exact(*p)).norm())
        .fold(0.0, Real::max)
}

#[test]
fn quadratic_tetrahedra_converge_at_third_order_under_a_body_force() {
    // Three meshes, each halving the cell size. With the consistent body
    // force the largest nodal error falls at order ≥ 2.5 (theory: h³ in
    // L², the nodes as fast or faster; measured 2.9 and 3.6). Taken from
    // the HRZ-lumped masses, as it was before, the load itself is off by
    // O(h²): measured orders 1.9 and 2.0, and 500× the consistent error on
    // the finest mesh (asserted: at least 10×).
    let levels = [(12, 1), (24, 2), (48, 4)];
    let consistent: Vec<Real> = levels
        .iter()
        .map(|&(a, t)| weight_error(a, t, true))
        .collect();
    let lumped: Vec<Real> = levels
        .iter()
        .map(|&(a, t)| weight_error(a, t, false))
        .collect();
    let order = |e: &[Real], k: usize| (e[k] / e[k + 1]).log2();
    eprintln!(
        "consistent {consistent:?} orders {:.2} {:.2}; lumped {lumped:?} orders {:.2} {:.2}",
        order(&consistent, 0),
        order(&consistent, 1),
        order(&lumped, 0),
        order(&lumped, 1)
    );
    assert!(
        order(&consistent, 1) >= 2.5,
        "order {:.2}",
        order(&consistent, 1)
    );
    assert!(
        10.0 * consistent[2] < lumped[2],
        "{consistent:?} vs {lumped:?}"
    );
}
