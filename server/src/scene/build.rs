//! The scene builder: TOML text → [`Simulation`]. It reads or generates the
//! mesh, converts it to metres, validates it, and builds only what the
//! scene names (no gravity, loads or probes unless declared). Every error
//! names the scene file, the field and the value.

use super::config::{
    Axis, Generate, IntegratorKind, LinearSolverKind, LoadConfig, ModelKind, OrderingKind,
    PreconditionerKind, PressureSide, SceneConfig, Select, ToolConfig, ToolShapeKind,
    MAX_CONTACT_STIFFNESS,
};
use super::limits;
use super::select::{faces_within, select};
use crate::collision::{
    Aabb, BarycentricMapping, CollisionSurface, Pose, Tool, ToolContact, ToolShape, VisualModel,
};
use crate::guard::{Guard, GuardSettings};
use crate::mesh::TriMesh;
use crate::mesh::{generate, io, validate, Mesh, MeshError};
use crate::physics::constraint::FixedNodes;
use crate::physics::contact::PenaltyLaw;
use crate::physics::forcefield::{
    FemCorotationalTet, FemCorotationalTri, FemLinearTet, FemLinearTri, ForceField, HingeBending,
    MassSpring, StvkTet, StvkTri, TensorMassTet, TensorMassTri,
};
use crate::physics::integrate::{ExplicitEuler, ImplicitEuler, Integrator, LinearSolve};
use crate::physics::linalg::{BlockCsr, CgSettings, FillOrdering, Preconditioner, TubeGrid};
use crate::physics::load::Load;
use crate::physics::mass;
use crate::physics::system::{MechanicalSystem, State};
use crate::sim::{Probe, SceneInfo, Simulation};
use crate::{Real, Vec3};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: cannot read scene: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    #[error("{origin}: {field}: {message}")]
    Invalid {
        origin: String,
        field: String,
        message: String,
    },
    #[error("{origin}: [mesh]: {source}")]
    Mesh {
        origin: String,
        #[source]
        source: MeshError,
    },
}

/// Reads a scene file and builds it (relative mesh paths resolve against
/// the scene's folder).
pub fn load_scene(path: &Path) -> Result<Simulation, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    build(&path.display().to_string(), &text, dir)
}

/// Parses TOML text only (no mesh work), naming `origin` in errors.
pub fn parse(origin: &str, text: &str) -> Result<SceneConfig, SceneError> {
    toml::from_str(text).map_err(|e| SceneError::Toml {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Builds a simulation from scene text. `origin` names the scene in errors;
/// `dir` is where relative mesh files are looked up.
pub fn build(origin: &str, text: &str, dir: &Path) -> Result<Simulation, SceneError> {
    let cfg = parse(origin, text)?;
    build_config(origin, &cfg, dir)
}

pub(super) fn invalid(
    origin: &str,
    field: impl Into<String>,
    message: impl Into<String>,
) -> SceneError {
    SceneError::Invalid {
        origin: origin.to_string(),
        field: field.into(),
        message: message.into(),
    }
}

/// Builds from a parsed scene.
pub fn build_config(origin: &str, cfg: &SceneConfig, dir: &Path) -> Result<Simulation, SceneError> {
    // Every number the scene gives, checked before anything is loaded or
    // assembled.
    super::check::numbers(origin, cfg)?;
    let unit = cfg.mesh.unit.to_metres();
    let mesh_err = |source| SceneError::Mesh {
        origin: origin.to_string(),
        source,
    };

    // Mesh: exactly one of file / generate.
    let (mesh, mesh_origin) = match (&cfg.mesh.file, &cfg.mesh.generate) {
        (Some(_), Some(_)) => {
            return Err(invalid(
                origin,
                "mesh",
                "both `file` and `generate` given; expected exactly one",
            ))
        }
        (None, None) => {
            return Err(invalid(
                origin,
                "mesh",
                "neither `file` nor `generate` given; expected exactly one",
            ))
        }
        (Some(file), None) => {
            let path = dir.join(file);
            (
                io::read_mesh(&path).map_err(mesh_err)?,
                path.display().to_string(),
            )
        }
        (None, Some(g)) => {
            let (spec, kind) = match g {
                Generate::TubeTet(s) => (s, "tube-tet"),
                Generate::TubeTri(s) => (s, "tube-tri"),
            };
            spec.check()
                .map_err(|m| invalid(origin, "mesh.generate", m))?;
            let mesh = match g {
                Generate::TubeTet(s) => Mesh::Tet(generate::tube_tet(s)),
                Generate::TubeTri(s) => Mesh::Tri(generate::tube_tri(s)),
            };
            (mesh, format!("{origin}: generated {kind}"))
        }
    };
    let mut mesh = mesh;
    mesh.scale(unit);
    let (mesh, mesh_warnings) = validate::validate(&mesh_origin, mesh).map_err(mesh_err)?;
    let mut warnings: Vec<String> = mesh_warnings
        .iter()
        .map(|w| format!("{mesh_origin}: {w}"))
        .collect();

    let material = super::check::material(cfg);

    // Force fields (dispatch on the mesh's element type) and mass.
    let n = mesh.nodes().len();
    let kind = cfg.model.kind;
    if cfg.model.frozen_matrix && kind != ModelKind::FemCorotational {
        return Err(invalid(
            origin,
            "model.frozen_matrix",
            format!(
                "true with kind '{}': only fem-corotational has a matrix to freeze",
                kind.name()
            ),
        ));
    }
    let (pattern, fields, masses): (BlockCsr, Vec<Box<dyn ForceField>>, Vec<Real>) = match &mesh {
        Mesh::Tet(t) => {
            if cfg.model.bending {
                return Err(invalid(
                    origin,
                    "model.bending",
                    "true on a tetrahedral mesh: a solid wall bends by itself; bending is for triangle (shell) meshes",
                ));
            }
            let pattern = BlockCsr::from_edges(n, &t.edges());
            let lame = material.lame();
            let field: Box<dyn ForceField> = match kind {
                ModelKind::TensorMass => {
                    Box::new(TensorMassTet::new(&t.nodes, &t.tets, lame, &pattern))
                }
                ModelKind::TensorMassStvk => {
                    Box::new(StvkTet::new(&t.nodes, &t.tets, lame, &pattern))
                }
                ModelKind::FemLinear => {
                    Box::new(FemLinearTet::new(&t.nodes, &t.tets, lame, &pattern))
                }
                ModelKind::FemCorotational => Box::new(FemCorotationalTet::new(
                    &t.nodes,
                    &t.tets,
                    lame,
                    &pattern,
                    cfg.model.frozen_matrix,
                )),
                ModelKind::MassSpring => Box::new(MassSpring::tet(
                    &t.nodes,
                    &t.tets,
                    material.young_modulus,
                    &pattern,
                )),
            };
            (pattern, vec![field], mass::lumped_tet(t, material.density))
        }
        Mesh::Tri(t) => {
            let Some(thickness) = material.thickness else {
                return Err(invalid(
                    origin,
                    "material.thickness",
                    "missing: a triangle (membrane) mesh needs the wall thickness in metres",
                ));
            };
            let mut pairs = t.edges();
            if cfg.model.bending {
                pairs.extend(HingeBending::extra_pairs(&t.tris));
            }
            let pattern = BlockCsr::from_edges(n, &pairs);
            let lame = material.lame_plane_stress();
            let field: Box<dyn ForceField> = match kind {
                ModelKind::TensorMass => Box::new(TensorMassTri::new(
                    &t.nodes, &t.tris, thickness, lame, &pattern,
                )),
                ModelKind::TensorMassStvk => {
                    Box::new(StvkTri::new(&t.nodes, &t.tris, thickness, lame, &pattern))
                }
                ModelKind::FemLinear => Box::new(FemLinearTri::new(
                    &t.nodes, &t.tris, thickness, lame, &pattern,
                )),
                ModelKind::MassSpring => Box::new(MassSpring::tri(
                    &t.nodes,
                    &t.tris,
                    material.young_modulus,
                    thickness,
                    &pattern,
                )),
                ModelKind::FemCorotational => Box::new(FemCorotationalTri::new(
                    &t.nodes,
                    &t.tris,
                    thickness,
                    lame,
                    &pattern,
                    cfg.model.frozen_matrix,
                )),
            };
            let mut fields = vec![field];
            if cfg.model.bending {
                let nu = material.poisson_ratio;
                let rigidity =
                    material.young_modulus * thickness.powi(3) / (12.0 * (1.0 - nu * nu));
                fields.push(Box::new(HingeBending::new(
                    &t.nodes, &t.tris, rigidity, &pattern,
                )));
            }
            (
                pattern,
                fields,
                mass::lumped_tri(t, material.density, thickness),
            )
        }
    };

    // Fixed nodes; nodes in no element have no mass and are fixed too.
    let mut fixed = FixedNodes::none(n);
    for (k, f) in cfg.fixed.iter().enumerate() {
        let field = format!("fixed[{k}].select");
        let nodes = non_empty(origin, &field, select(&f.select, &mesh, unit), &f.select)?;
        let axes = match &f.axes {
            None => [true; 3],
            Some(list) => {
                if list.is_empty() {
                    return Err(invalid(
                        origin,
                        format!("fixed[{k}].axes"),
                        "empty list; expected some of \"x\", \"y\", \"z\" (or omit for all)",
                    ));
                }
                let mut a = [false; 3];
                for ax in list {
                    a[match ax {
                        Axis::X => 0,
                        Axis::Y => 1,
                        Axis::Z => 2,
                    }] = true;
                }
                a
            }
        };
        fixed.fix(&nodes, axes);
    }
    let massless: Vec<usize> = (0..n).filter(|&i| masses[i] <= 0.0).collect();
    if !massless.is_empty() {
        fixed.fix(&massless, [true; 3]);
    }

    // Loads.
    let mut loads = Vec::new();
    let all = Select::All(true);
    for (k, l) in cfg.load.iter().enumerate() {
        match l {
            LoadConfig::Force { value, select: sel } => {
                let v = Vec3::new(value[0], value[1], value[2]);
                for c in value {
                    limits::FORCE
                        .check(*c)
                        .map_err(|m| invalid(origin, format!("load[{k}].value"), m))?;
                }
                let sel = sel.as_ref().unwrap_or(&all);
                let nodes = non_empty(
                    origin,
                    &format!("load[{k}].select"),
                    select(sel, &mesh, unit),
                    sel,
                )?;
                let per_node = v / nodes.len() as Real;
                loads.push(Load::Force { nodes, per_node });
            }
            LoadConfig::Pressure {
                value,
                select: sel,
                follow,
                side,
            } => {
                limits::PRESSURE
                    .check(*value)
                    .map_err(|m| invalid(origin, format!("load[{k}].value"), m))?;
                let sel = sel.as_ref().unwrap_or(&all);
                let nodes = non_empty(
                    origin,
                    &format!("load[{k}].select"),
                    select(sel, &mesh, unit),
                    sel,
                )?;
                let surface = match (&mesh, side) {
                    (Mesh::Tet(_), Some(s)) => {
                        return Err(invalid(
                            origin,
                            format!("load[{k}].side"),
                            format!("{s:?}: a solid's pressure acts on the faces selected, from outside the material; expected side only on a triangle surface"),
                        ))
                    }
                    (Mesh::Tet(t), None) => t.boundary_faces(),
                    (Mesh::Tri(t), side) => {
                        let (tris, notes) =
                            lumen_faces(t, side.unwrap_or(PressureSide::Inner));
                        warnings.extend(notes.into_iter().map(|n| format!("{origin}: load[{k}]: {n}")));
                        tris
                    }
                };
                let faces = faces_within(&surface, &nodes, n);
                if faces.is_empty() {
                    return Err(invalid(
                        origin,
                        format!("load[{k}].select"),
                        format!("{sel:?} selects {} nodes but no whole boundary face; pressure needs faces", nodes.len()),
                    ));
                }
                // Linear-strain models get the load of linear theory, a
                // dead one on the rest shape, unless asked otherwise:
                // following the surface they lack the geometric stiffness
                // that holds it (tensor-mass at 16 kPa on the default tube
                // went to 1e109 m).
                let follows = follow.unwrap_or(!kind.linear_strain());
                let rest_area_normals =
                    (!follows).then(|| Load::area_normals(&faces, mesh.nodes()));
                loads.push(Load::Pressure {
                    faces,
                    pressure: *value,
                    rest_area_normals,
                });
            }
            LoadConfig::Gravity { value } => {
                let g = value.unwrap_or([0.0, 0.0, -9.81]);
                for c in g {
                    limits::ACCELERATION
                        .check(c)
                        .map_err(|m| invalid(origin, format!("load[{k}].value"), m))?;
                }
                let g = Vec3::new(g[0], g[1], g[2]);
                loads.push(Load::Gravity { acceleration: g });
            }
        }
    }

    // Probes.
    let mut probes = Vec::new();
    for (k, p) in cfg.probe.iter().enumerate() {
        if probes.iter().any(|q: &Probe| q.name == p.name) {
            return Err(invalid(
                origin,
                format!("probe[{k}].name"),
                format!("'{}' is used twice; expected unique names", p.name),
            ));
        }
        let nodes = non_empty(
            origin,
            &format!("probe[{k}].select"),
            select(&p.select, &mesh, unit),
            &p.select,
        )?;
        probes.push(Probe {
            name: p.name.clone(),
            nodes,
        });
    }

    let s = &cfg.solver;
    let model = kind.name();
    let system = MechanicalSystem {
        mass: masses,
        fields,
        loads,
        fixed,
        rayleigh_mass: s.rayleigh_mass,
        rayleigh_stiffness: s.rayleigh_stiffness,
        pattern,
        applied: vec![Vec3::zeros(); n],
    };
    let integrator = match s.integrator {
        IntegratorKind::ImplicitEuler => {
            let mut ie = ImplicitEuler::new(
                &system,
                CgSettings {
                    max_iterations: s.max_iterations,
                    tolerance: s.tolerance,
                },
                s.newton_iterations,
            );
            ie.preconditioner = match s.preconditioner {
                PreconditionerKind::Auto => None,
                PreconditionerKind::BlockJacobi => Some(Preconditioner::BlockJacobi),
                PreconditionerKind::Ic0 => Some(Preconditioner::IncompleteCholesky),
                PreconditionerKind::Cholesky => Some(Preconditioner::Cholesky),
                PreconditionerKind::Multigrid => Some(Preconditioner::Multigrid),
            };
            match (&cfg.mesh.generate, &mesh) {
                (Some(Generate::TubeTet(t)), Mesh::Tet(m)) => {
                    ie.set_tube_grid(
                        TubeGrid {
                            around: t.around,
                            along: t.along,
                            through: t.through,
                        },
                        &m.nodes,
                    );
                }
                _ if s.preconditioner == PreconditionerKind::Multigrid => {
                    return Err(invalid(
                        origin,
                        "solver.preconditioner",
                        "\"multigrid\": coarsens a generated tube's grid; expected `[mesh] generate = { kind = \"tube-tet\", .. }` (or another preconditioner for this mesh)",
                    ));
                }
                _ => {}
            }
            ie.set_ordering(match s.ordering {
                OrderingKind::Auto => FillOrdering::Auto,
                OrderingKind::Amd => FillOrdering::Amd,
                OrderingKind::NestedDissection => FillOrdering::NestedDissection,
            });
            ie.linear = match s.linear {
                LinearSolverKind::Cg => LinearSolve::Cg,
                LinearSolverKind::Cholesky => LinearSolve::Cholesky,
            };
            Integrator::Implicit(ie)
        }
        IntegratorKind::ExplicitEuler => Integrator::Explicit(ExplicitEuler::new(&system)),
    };
    let linear_solver = match (s.integrator, s.linear) {
        (IntegratorKind::ExplicitEuler, _) => "none",
        (_, LinearSolverKind::Cg) => "cg",
        (_, LinearSolverKind::Cholesky) => "cholesky",
    };
    if n > 0
        && system.fixed.constrained().is_empty()
        && !warnings.iter().any(|w| w.contains("fixed"))
    {
        warnings.push(format!("{origin}: no [[fixed]] nodes: the vessel floats free (rigid motions are unconstrained)"));
    }
    let following = system.loads.iter().any(|l| {
        matches!(
            l,
            Load::Pressure {
                rest_area_normals: None,
                ..
            }
        )
    });
    if kind.linear_strain() && following {
        // A following pressure turns with every wrinkle of the surface;
        // a real wall holds it by the geometric stiffness of its tension,
        // which a linear model does not have. Measured on the shipped
        // carotid surface with bending: 1e106 m after 0.3 s; 0.85 mm with
        // the same load on tensor-mass-stvk, bounded with follow = false
        // (server/tests/scene.rs); on the default solid tube at 16 kPa,
        // 2.2e109 m after 0.5 s (docs/stability.md).
        warnings.push(format!(
            "{origin}: a following pressure (follow = true) on a linear model ({model}): it lacks the geometric stiffness of the wall's tension that holds such a load, so wrinkles of a surface that is not a perfect tube grow without bound; leave follow unset (a dead load, the consistent one for linear models) or use a non-linear model (tensor-mass-stvk, fem-corotational)"
        ));
    }
    if matches!(mesh, Mesh::Tri(_))
        && !cfg.model.bending
        && (!cfg.load.is_empty() || cfg.tool.is_some())
    {
        // A membrane resists stretching only: a tube can ovalise and a
        // flat patch fold without stretching (inextensional modes), so
        // a load that is not perfectly symmetric — any real vessel's
        // surface under pressure — moves them without bound. Measured
        // on the shipped carotid surface under 1 kPa: a median
        // displacement of 28 mm after 0.1 s without bending, 0.59 mm
        // with it (server/tests/scene.rs).
        warnings.push(format!(
            "{origin}: model.bending = false on a triangle (membrane) mesh: a membrane has no stiffness against ovalising or folding, so a load on a surface that is not a perfect tube moves it without bound; set [model] bending = true for real vessel surfaces"
        ));
    }
    let state = State {
        x: mesh.nodes().to_vec(),
        v: vec![Vec3::zeros(); n],
    };
    let mut warnings_after = Vec::new();
    let info = SceneInfo {
        model,
        element_kind: mesh.element_kind(),
        integrator: integrator.name(),
        linear_solver,
        warnings,
    };
    let mut integrator = integrator;
    let contact = match &cfg.tool {
        None => None,
        Some(t) => {
            let tc = build_tool(
                origin,
                t,
                &mesh,
                material.thickness.unwrap_or(0.0),
                dir,
                unit,
            )?;
            if let Integrator::Implicit(ie) = &mut integrator {
                ie.enable_contact(n);
            }
            Some(tc)
        }
    };
    let visual = match &cfg.visual {
        None => None,
        Some(v) => {
            let surface = read_surface(origin, "visual.mesh", &v.mesh, dir, unit)?;
            let mapping = match &mesh {
                Mesh::Tet(m) => BarycentricMapping::onto_tets(&surface.nodes, m),
                Mesh::Tri(m) => BarycentricMapping::onto_tris(&surface.nodes, m),
            };
            let model = VisualModel {
                mesh: surface,
                mapping,
            };
            let tol = 1e-6_f64.max(1e-3 * bounding_diagonal(mesh.nodes()));
            if model.max_outside() > tol {
                warnings_after.push(format!(
                    "{origin}: visual.mesh: a vertex lies {:.3e} m outside the mechanical mesh; its motion is extrapolated",
                    model.max_outside()
                ));
            }
            Some(model)
        }
    };
    let mut info = info;
    info.warnings.append(&mut warnings_after);
    let guard = Guard::new(&state, GuardSettings::default());
    Ok(Simulation {
        mesh,
        system,
        state,
        integrator,
        dt: s.dt,
        time: 0.0,
        steps: 0,
        probes,
        info,
        contact,
        visual,
        surface_locator: None,
        guard,
    })
}

fn bounding_diagonal(nodes: &[Vec3]) -> Real {
    let b = Aabb::of_points(nodes.iter().copied());
    if nodes.is_empty() {
        0.0
    } else {
        (b.max - b.min).norm()
    }
}

/// Reads a surface file (a triangle mesh; a tetrahedral one gives its
/// boundary), in the mesh's unit.
fn read_surface(
    origin: &str,
    field: &str,
    file: &Path,
    dir: &Path,
    unit: Real,
) -> Result<TriMesh, SceneError> {
    let path = dir.join(file);
    let mesh = io::read_mesh(&path).map_err(|e| invalid(origin, field, e.to_string()))?;
    let mut surface = match mesh {
        Mesh::Tri(t) => t,
        Mesh::Tet(t) => {
            let faces = t.boundary_faces();
            TriMesh::new(t.nodes, faces)
        }
    };
    for p in &mut surface.nodes {
        *p *= unit;
    }
    if surface.tris.is_empty() {
        return Err(invalid(
            origin,
            field,
            format!("{}: no triangles; expected a surface mesh", path.display()),
        ));
    }
    if let Some(i) = surface
        .nodes
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(invalid(
            origin,
            field,
            format!("{}: node {i} is not finite", path.display()),
        ));
    }
    if let Some((t, _)) = surface
        .tris
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i >= surface.nodes.len()))
    {
        return Err(invalid(
            origin,
            field,
            format!(
                "{}: triangle {t} names a node past the {} given",
                path.display(),
                surface.nodes.len()
            ),
        ));
    }
    Ok(surface)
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

fn positive_finite(origin: &str, field: &str, v: Real, what: &str) -> Result<(), SceneError> {
    if !(v > 0.0) || !v.is_finite() {
        return Err(invalid(origin, field, format!("{v}: expected {what}")));
    }
    Ok(())
}

/// The `[tool]` table → the tool, its collision surface and penalty law.
fn build_tool(
    origin: &str,
    t: &ToolConfig,
    mesh: &Mesh,
    thickness: Real,
    dir: &Path,
    unit: Real,
) -> Result<ToolContact, SceneError> {
    positive_finite(origin, "tool.radius", t.radius, "a radius > 0 in metres")?;
    let shape = match (t.shape, t.length) {
        (ToolShapeKind::Sphere, None) => ToolShape::Sphere,
        (ToolShapeKind::Sphere, Some(l)) => {
            return Err(invalid(
                origin,
                "tool.length",
                format!("{l}: a sphere has no length; expected it only with shape = \"capsule\""),
            ))
        }
        (ToolShapeKind::Capsule, None) => {
            return Err(invalid(
                origin,
                "tool.length",
                "missing: a capsule needs its core length in metres",
            ))
        }
        (ToolShapeKind::Capsule, Some(l)) => {
            positive_finite(origin, "tool.length", l, "a length > 0 in metres")?;
            ToolShape::Capsule { length: l }
        }
    };
    if !(t.stiffness > 0.0) || !(t.stiffness <= MAX_CONTACT_STIFFNESS) {
        return Err(invalid(
            origin,
            "tool.stiffness",
            format!(
                "{}: expected a stiffness in (0, {MAX_CONTACT_STIFFNESS:e}] N/m",
                t.stiffness
            ),
        ));
    }
    limits::TOOL_DAMPING
        .check(t.damping)
        .map_err(|m| invalid(origin, "tool.damping", m))?;
    if !(t.friction >= 0.0) || !(t.friction <= 10.0) {
        return Err(invalid(
            origin,
            "tool.friction",
            format!("{}: expected a Coulomb coefficient in [0, 10]", t.friction),
        ));
    }
    let surface = match &t.collision_mesh {
        None => CollisionSurface::of_mesh(mesh, thickness),
        Some(file) => {
            let s = read_surface(origin, "tool.collision_mesh", file, dir, unit)?;
            CollisionSurface::mapped(&s, mesh)
        }
    };
    let mut pose = Pose::identity_at(Vec3::zeros());
    if let Some(q) = t.orientation {
        let norm = q.iter().map(|c| c * c).sum::<Real>().sqrt();
        if !(norm > 1e-6) || !norm.is_finite() {
            return Err(invalid(
                origin,
                "tool.orientation",
                format!("{q:?}: expected a non-zero quaternion [w, x, y, z]"),
            ));
        }
    }
    let mut present = false;
    if let Some(p) = t.position {
        if !p.iter().all(|c| c.is_finite()) {
            return Err(invalid(
                origin,
                "tool.position",
                format!("{p:?}: expected finite metres"),
            ));
        }
        pose = Pose::from_wxyz(p, t.orientation.unwrap_or([1.0, 0.0, 0.0, 0.0]));
        present = true;
    } else if t.orientation.is_some() {
        return Err(invalid(
            origin,
            "tool.orientation",
            "given without tool.position; expected both or neither",
        ));
    }
    let tool = Tool {
        shape,
        radius: t.radius,
        pose,
        previous: pose,
        present,
    };
    Ok(ToolContact::new(
        tool,
        surface,
        PenaltyLaw {
            stiffness: t.stiffness,
            damping: t.damping,
            friction: t.friction,
        },
    ))
}

/// A selection's nodes, or an error when it selects none (usually a unit
/// mistake: a box in mm on a mesh in m).
fn non_empty(
    origin: &str,
    field: &str,
    nodes: Result<Vec<usize>, String>,
    sel: &Select,
) -> Result<Vec<usize>, SceneError> {
    let nodes = nodes.map_err(|m| invalid(origin, field, m))?;
    if nodes.is_empty() {
        return Err(invalid(
            origin,
            field,
            format!("{sel:?} selects no nodes; expected at least one (selection geometry is in the mesh's unit)"),
        ));
    }
    Ok(nodes)
}
