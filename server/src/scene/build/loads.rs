//! `[[load]]` tables → loads on the mesh: forces spread over nodes,
//! pressures and tractions on the boundary faces a selection covers,
//! gravity. The numbers were checked by `check::scene`; what is left
//! here needs the mesh.

use super::{invalid, non_empty, SceneError};
use crate::mesh::{Mesh, NodeGroup, TetMesh, TriMesh};
use crate::physics::load::{quadratic_face_loads, Load};
use crate::physics::mass::body_force_weights;
use crate::physics::per_element::PerElement;
use crate::physics::schedule::{Pulse, Waveform};
use crate::physics::traction::{nodal_forces, Profile};
use crate::scene::check::DEFAULT_GRAVITY;
use crate::scene::config::{LoadConfig, ModelKind, PressureSide, Select, WaveformConfig};
use crate::scene::select::{faces_within, select};
use crate::scene::SceneFiles;
use crate::{Real, Vec3};

/// What `build` makes: the loads, their waveforms (by load index), and
/// notes about the surfaces they act on (each naming its `load[k]`).
pub(super) struct BuiltLoads {
    pub loads: Vec<Load>,
    pub waveforms: Vec<(usize, Waveform)>,
    pub notes: Vec<String>,
}

/// A load's waveform, its file read.
fn waveform(
    origin: &str,
    k: usize,
    w: &WaveformConfig,
    files: &dyn SceneFiles,
) -> Result<Waveform, SceneError> {
    match (&w.file, &w.pulse) {
        (Some(file), _) => files
            .waveform(file)
            .map_err(|e| invalid(origin, format!("load[{k}].waveform.file"), e)),
        (None, Some(p)) => Ok(Waveform::Pulse {
            pulse: Pulse {
                diastolic: p.diastolic,
                systolic: p.systolic,
                heart_rate: p.heart_rate,
            },
            reference: p.systolic,
        }),
        (None, None) => unreachable!("check::scene requires one waveform source"),
    }
}

#[allow(clippy::too_many_arguments)]
pub(super) fn build(
    origin: &str,
    loads: &[LoadConfig],
    mesh: &Mesh,
    groups: &[NodeGroup],
    unit: Real,
    files: &dyn SceneFiles,
    kind: ModelKind,
    density: &PerElement<Real>,
) -> Result<BuiltLoads, SceneError> {
    let mut out = Vec::new();
    let mut notes = Vec::new();
    let mut waveforms = Vec::new();
    let all = Select::All(true);
    for (k, l) in loads.iter().enumerate() {
        if let Some(w) = l.waveform() {
            waveforms.push((k, waveform(origin, k, w, files)?));
        }
        let selected = |sel: &Option<Select>| {
            let sel = sel.as_ref().unwrap_or(&all);
            let field = format!("load[{k}].select");
            non_empty(origin, &field, select(sel, mesh, groups, unit), sel)
        };
        out.push(match l {
            LoadConfig::Force { value, select, .. } => {
                let nodes = selected(select)?;
                force_on(mesh, nodes, Vec3::from(*value))
            }
            LoadConfig::Pressure {
                value,
                select,
                follow,
                side,
                waveform,
            } => {
                // check::scene: a value, or a pulse giving the pressure.
                let value = value
                    .or_else(|| waveform.as_ref().and_then(|w| w.pulse).map(|p| p.systolic))
                    .unwrap_or(0.0);
                let nodes = selected(select)?;
                let sel = select.as_ref().unwrap_or(&all);
                // Linear-strain models get the load of linear theory, a
                // dead one on the rest shape, unless asked otherwise:
                // following the surface they lack the geometric stiffness
                // that holds it (tensor-mass at 16 kPa on the default tube
                // went to 1e109 m).
                let follows = follow.unwrap_or(!kind.linear_strain());
                let pressure = Pressure {
                    origin,
                    k,
                    value,
                    follows,
                    side: *side,
                };
                let (load, found) = pressure.build(mesh, &nodes, sel)?;
                notes.extend(
                    found
                        .into_iter()
                        .map(|n| format!("{origin}: load[{k}]: {n}")),
                );
                load
            }
            LoadConfig::Traction {
                value,
                select,
                bell,
                ..
            } => {
                let nodes = selected(select)?;
                let sel = select.as_ref().unwrap_or(&all);
                let traction = Traction {
                    origin,
                    k,
                    value: Vec3::from(*value),
                    profile: match bell {
                        Some(b) => Profile::Bell {
                            center: Vec3::from(b.center) * unit,
                            radius: b.radius * unit,
                        },
                        None => Profile::Uniform,
                    },
                };
                traction.build(mesh, &nodes, sel)?
            }
            LoadConfig::Gravity { value, .. } => Load::Gravity {
                acceleration: Vec3::from(value.unwrap_or(DEFAULT_GRAVITY)),
                // Quadratic elements take the consistent body force, not
                // their (HRZ-lumped) masses.
                weights: match mesh {
                    Mesh::Tet(t) if t.order() == 2 => Some(body_force_weights(t, density.clone())),
                    _ => None,
                },
            },
        });
    }
    Ok(BuiltLoads {
        loads: out,
        waveforms,
        notes,
    })
}

/// One `[[load]] kind = "pressure"`, checked, to be put on a mesh.
struct Pressure<'a> {
    origin: &'a str,
    k: usize,
    value: Real,
    follows: bool,
    side: Option<PressureSide>,
}

impl Pressure<'_> {
    /// The load on the boundary faces whose nodes are all in `nodes`, and
    /// what was found about the surface; a quadratic mesh's 6-node faces
    /// take the load consistent with their shape functions.
    fn build(
        &self,
        mesh: &Mesh,
        nodes: &[usize],
        sel: &Select,
    ) -> Result<(Load, Vec<String>), SceneError> {
        let n = mesh.nodes().len();
        let none = || {
            invalid(
                self.origin,
                format!("load[{}].select", self.k),
                format!(
                    "{sel:?} selects {} nodes but no whole boundary face; pressure needs faces",
                    nodes.len()
                ),
            )
        };
        if let (Mesh::Tet(t), None) = (mesh, self.side) {
            if let Some(mids) = &t.mid_edges {
                let all = crate::mesh::quadratic::boundary_faces6(&t.nodes, &t.tets, mids);
                let faces = faces_within(&all, nodes, n);
                if faces.is_empty() {
                    return Err(none());
                }
                let rest_loads = (!self.follows).then(|| {
                    faces
                        .iter()
                        .map(|f| quadratic_face_loads(&f.map(|i| t.nodes[i])))
                        .collect()
                });
                let load = Load::QuadraticPressure {
                    faces,
                    pressure: self.value,
                    rest_loads,
                };
                return Ok((load, Vec::new()));
            }
        }
        let (surface, found) = pressure_surface(self.origin, self.k, mesh, self.side)?;
        let faces = faces_within(&surface, nodes, n);
        if faces.is_empty() {
            return Err(none());
        }
        let rest_area_normals = (!self.follows).then(|| Load::area_normals(&faces, mesh.nodes()));
        let load = Load::Pressure {
            faces,
            pressure: self.value,
            rest_area_normals,
        };
        Ok((load, found))
    }
}

/// One `[[load]] kind = "traction"`, checked, to be put on a mesh.
struct Traction<'a> {
    origin: &'a str,
    k: usize,
    value: Vec3,
    profile: Profile,
}

impl Traction<'_> {
    /// The nodal forces of the traction on the boundary faces whose nodes
    /// are all in `nodes` (6-node faces on a quadratic mesh, a surface's
    /// own triangles).
    fn build(&self, mesh: &Mesh, nodes: &[usize], sel: &Select) -> Result<Load, SceneError> {
        let x = mesh.nodes();
        let (value, profile) = (self.value, self.profile);
        let (loaded, forces, faces) = match mesh {
            Mesh::Tet(t) => match &t.mid_edges {
                Some(mids) => {
                    let all = crate::mesh::quadratic::boundary_faces6(&t.nodes, &t.tets, mids);
                    traction_on(&all, nodes, x, value, profile)
                }
                None => traction_on(&t.boundary_faces(), nodes, x, value, profile),
            },
            Mesh::Tri(t) => traction_on(&t.tris, nodes, x, value, profile),
        };
        if faces == 0 {
            return Err(invalid(
                self.origin,
                format!("load[{}].select", self.k),
                format!(
                    "{sel:?} selects {} nodes but no whole boundary face; a traction needs faces",
                    nodes.len()
                ),
            ));
        }
        if loaded.is_empty() {
            return Err(match profile {
                Profile::Bell { center, radius } => invalid(
                    self.origin,
                    format!("load[{}].bell", self.k),
                    format!(
                        "centre {:?} m, radius {radius:e} m meets none of the {faces} selected faces; expected the bell on the selected surface",
                        [center.x, center.y, center.z]
                    ),
                ),
                // Only faces of zero area carry nothing uniformly.
                Profile::Uniform => invalid(
                    self.origin,
                    format!("load[{}].select", self.k),
                    format!("{sel:?}: the {faces} selected faces have no area; expected faces a traction can act on"),
                ),
            });
        }
        Ok(Load::Nodal {
            nodes: loaded,
            forces,
        })
    }
}

/// A total force on selected nodes. On a quadratic mesh it is shared as a
/// uniform traction over the whole boundary faces the selection holds
/// would be, by the faces' six shape functions (a flat face's corners
/// take none of it, its mid-edge nodes a third each): spread evenly it
/// would load the corners a quadratic element leaves unloaded. Spread
/// evenly over the nodes otherwise (a linear mesh, or a quadratic
/// selection holding no whole face).
fn force_on(mesh: &Mesh, nodes: Vec<usize>, total: Vec3) -> Load {
    if let Mesh::Tet(TetMesh {
        mid_edges: Some(mids),
        tets,
        nodes: x,
    }) = mesh
    {
        let all = crate::mesh::quadratic::boundary_faces6(x, tets, mids);
        // A unit traction along x: each node's x force is its ∫ N dA over
        // the whole faces, which sum to their area.
        let (loaded, unit, _) = traction_on(&all, &nodes, x, Vec3::x(), Profile::Uniform);
        let area: Real = unit.iter().map(|w| w.x).sum();
        if area > 0.0 {
            return Load::Nodal {
                nodes: loaded,
                forces: unit.iter().map(|w| total * (w.x / area)).collect(),
            };
        }
    }
    let per_node = total / nodes.len() as Real;
    Load::Force { nodes, per_node }
}

/// The nodal forces of a traction on the faces of `all` whose nodes are
/// all in `nodes`, and how many such faces there were.
fn traction_on<const N: usize>(
    all: &[[usize; N]],
    nodes: &[usize],
    x: &[Vec3],
    value: Vec3,
    profile: Profile,
) -> (Vec<usize>, Vec<Vec3>, usize) {
    let faces = faces_within(all, nodes, x.len());
    let (loaded, forces) = nodal_forces(&faces, x, value, profile);
    (loaded, forces, faces.len())
}

/// The faces a pressure may act on: a solid's boundary (from outside the
/// material), or a surface's triangles wound to push from `side`.
fn pressure_surface(
    origin: &str,
    k: usize,
    mesh: &Mesh,
    side: Option<PressureSide>,
) -> Result<(Vec<[usize; 3]>, Vec<String>), SceneError> {
    match (mesh, side) {
        (Mesh::Tet(_), Some(s)) => Err(invalid(
            origin,
            format!("load[{k}].side"),
            format!("{s:?}: a solid's pressure acts on the faces selected, from outside the material; expected side only on a triangle surface"),
        )),
        (Mesh::Tet(t), None) => Ok((t.boundary_faces(), Vec::new())),
        (Mesh::Tri(t), side) => Ok(lumen_faces(t, side.unwrap_or(PressureSide::Inner))),
    }
}

/// A triangle surface's faces wound so that `−p A n` pushes from `side`
/// (towards the lumen for `Inner`), and what was found doing it.
fn lumen_faces(t: &TriMesh, side: PressureSide) -> (Vec<[usize; 3]>, Vec<String>) {
    let w = crate::mesh::orient::lumen_winding(&t.nodes, &t.tris);
    let outer = side == PressureSide::Outer;
    let tris = t
        .tris
        .iter()
        .zip(&w.flip)
        .map(|(&[a, b, c], &f)| if f != outer { [a, c, b] } else { [a, b, c] })
        .collect();
    let mut notes = Vec::new();
    if w.inconsistent > 0 {
        notes.push(format!(
            "{} of {} triangles were wound against their neighbours; the pressure uses a consistent winding",
            w.inconsistent,
            t.tris.len()
        ));
    }
    if w.undecided_parts > 0 {
        notes.push(format!(
            "{} part(s) of the surface enclose no volume once capped, so the lumen's side cannot be told; the pressure pushes against their winding as given",
            w.undecided_parts
        ));
    }
    if w.non_manifold_edges > 0 {
        notes.push(format!(
            "{} edges are shared by more than two triangles; the winding was not carried across them",
            w.non_manifold_edges
        ));
    }
    (tris, notes)
}

#[cfg(test)]
mod tests {
    use super::force_on;
    use crate::mesh::quadratic::MID_EDGES;
    use crate::mesh::{Mesh, TetMesh};
    use crate::physics::load::Load;
    use crate::Vec3;

    /// The unit tetrahedron as one straight quadratic element.
    fn one_element() -> Mesh {
        let corners = [Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()];
        let mut nodes = corners.to_vec();
        for [i, j] in MID_EDGES {
            nodes.push((corners[i] + corners[j]) * 0.5);
        }
        Mesh::Tet(TetMesh::quadratic(nodes, &[std::array::from_fn(|a| a)]))
    }

    /// The nodal force on each node of the mesh.
    fn per_node(load: &Load, n: usize) -> Vec<Vec3> {
        let mut f = vec![Vec3::zeros(); n];
        load.add_force(&vec![Vec3::zeros(); n], &vec![1.0; n], 1.0, &mut f);
        f
    }

    #[test]
    fn a_force_on_a_flat_quadratic_face_goes_a_third_to_each_mid_edge_node() {
        // The face z = 0: corners 0, 1, 2 and the mid-edge nodes of 01,
        // 12, 02 (nodes 4, 5, 6). The consistent nodal forces of a uniform
        // load on a flat six-node face are exactly 0 at the corners and a
        // third at each mid-edge node (∫ L (2L − 1) dA = 0, ∫ 4 L_i L_j dA
        // = A/3); to 1e-12 of the total, the face quadrature's round-off.
        let mesh = one_element();
        let total = Vec3::new(0.0, 0.0, -0.03);
        let f = per_node(&force_on(&mesh, vec![0, 1, 2, 4, 5, 6], total), 10);
        for (i, fi) in f.iter().enumerate() {
            let want = if [4, 5, 6].contains(&i) {
                total / 3.0
            } else {
                Vec3::zeros()
            };
            assert!(
                (fi - want).norm() < 1e-12 * total.norm(),
                "node {i}: {fi:?}"
            );
        }
    }

    #[test]
    fn a_force_on_quadratic_nodes_holding_no_whole_face_is_spread_evenly() {
        let mesh = one_element();
        let total = Vec3::new(0.02, 0.0, 0.0);
        let f = per_node(&force_on(&mesh, vec![0, 1], total), 10);
        assert!((f[0] - total / 2.0).norm() < 1e-15 && (f[1] - total / 2.0).norm() < 1e-15);
        assert!(f[2..].iter().all(|x| x.norm() == 0.0));
    }
}
