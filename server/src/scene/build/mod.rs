//! The scene builder: TOML text → [`Simulation`]. The scene is checked
//! first without its mesh ([`super::check`]); then each part is assembled
//! by its own module (mesh, model, fixed sets, loads, probes, solver,
//! tool, visual) and the warnings are decided apart ([`warnings`]). Only
//! what the scene names is built (no gravity, loads or probes unless
//! declared). Every error names the scene file, the field and the value.

mod fixed;
mod instrument;
mod loads;
mod mesh;
mod model;
mod properties;
mod reduced;
mod solver;
mod tool;
mod visual;
mod warnings;

pub use reduced::shadow_scene;

use super::config::{SceneConfig, Select};
use super::files::SceneFiles;
use super::select::select;
use crate::guard::{Guard, GuardSettings};
use crate::mesh::groups::named_groups;
use crate::mesh::{Mesh, MeshError, NodeGroup};
use crate::physics::integrate::Integrator;
use crate::physics::per_element::PerElement;
use crate::physics::schedule::Schedule;
use crate::physics::system::{MechanicalSystem, State};
use crate::sim::{Probe, SceneInfo, Simulation};
use crate::{Real, Vec3};
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    // The cause is in the message, not a `source()`: the daemon prints
    // the whole chain (`{:#}`), which would say it twice.
    #[error("{path}: cannot read scene: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    #[error("{origin}: {field}: {message}")]
    Invalid {
        origin: String,
        field: String,
        message: String,
    },
    #[error("{origin}: [mesh]: {cause}")]
    Mesh { origin: String, cause: MeshError },
}

/// Parses TOML text only (no mesh work), naming `origin` in errors.
pub fn parse(origin: &str, text: &str) -> Result<SceneConfig, SceneError> {
    toml::from_str(text).map_err(|e| SceneError::Toml {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Builds a simulation from scene text. `origin` names the scene in errors;
/// `files` gives the files it names (meshes, waveforms, traces) and keeps
/// its reduced model.
pub fn build(origin: &str, text: &str, files: &dyn SceneFiles) -> Result<Simulation, SceneError> {
    let cfg = parse(origin, text)?;
    build_config(origin, &cfg, files)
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
pub fn build_config(
    origin: &str,
    cfg: &SceneConfig,
    files: &dyn SceneFiles,
) -> Result<Simulation, SceneError> {
    build_config_with(origin, cfg, files, &mut |_, _| {})
}

/// [`build_config`], with an offline stage's progress told to `progress`.
pub fn build_config_with(
    origin: &str,
    cfg: &SceneConfig,
    files: &dyn SceneFiles,
    progress: &mut dyn FnMut(Real, &str),
) -> Result<Simulation, SceneError> {
    super::check::scene(origin, cfg)?;
    let unit = cfg.mesh.unit.to_metres();
    let mechanical = mesh::mechanical(origin, cfg, files)?;
    let material = properties::resolve(origin, &cfg.material, &mechanical)?;
    let mesh::Mechanical {
        mesh,
        groups: file_groups,
        warnings: mut notes,
        ..
    } = mechanical;
    let groups = named_groups(&mesh, &file_groups);
    let model = model::build(
        origin,
        &cfg.model,
        &material,
        &mesh,
        &cfg.material.prony,
        cfg.solver.dt,
    )?;
    let (fixed, clamps) = fixed::build(
        origin,
        &cfg.fixed,
        &mesh,
        &groups,
        unit,
        files,
        &model.masses,
    )?;
    let built = loads::build(
        origin,
        &cfg.load,
        &mesh,
        &groups,
        unit,
        files,
        cfg.model.kind,
        &material.density,
    )?;
    notes.extend(built.notes);
    let loads = built.loads;
    let schedule = Schedule {
        clamps,
        waveforms: built.waveforms,
    };
    let probes = probes(origin, cfg, &mesh, &groups, unit)?;
    let n = mesh.nodes().len();
    let mut system = MechanicalSystem {
        mass: model.masses,
        fields: model.fields,
        load_scale: vec![1.0; loads.len()],
        loads,
        fixed,
        rayleigh_mass: cfg.solver.rayleigh_mass,
        rayleigh_stiffness: cfg.solver.rayleigh_stiffness,
        pattern: model.pattern,
        applied: vec![Vec3::zeros(); n],
    };
    let contact = match &cfg.tool {
        None => None,
        Some(t) => {
            let thickness = material.thickness.clone().unwrap_or(PerElement::All(0.0));
            Some(tool::build(origin, t, &mesh, thickness, files, unit)?)
        }
    };
    let thickness = material.thickness.clone().unwrap_or(PerElement::All(0.0));
    let instruments = instrument::build(origin, &cfg.instrument, &mesh, &groups, unit, thickness)?;
    let touchable = match (&contact, &instruments) {
        (Some(c), _) => c.surface.mechanical_nodes(),
        (None, Some(i)) => i.surface().mechanical_nodes(),
        (None, None) => Vec::new(),
    };
    let loads_built = system.loads.len();
    let mut integrator = match &cfg.reduced {
        None => {
            notes.extend(warnings::scene(origin, cfg, &mesh, &system));
            solver::integrator(cfg, &system, &mesh)
        }
        Some(r) => {
            let (modal, more) = reduced::build(
                origin,
                cfg,
                r,
                files,
                reduced::Coarse {
                    mesh: &mesh,
                    system: &system,
                    touchable: &touchable,
                },
                progress,
            )?;
            notes.extend(more);
            // The fine model carries the elasticity and the loads; the
            // coarse system keeps its masses (for reports) and fixed nodes.
            system.fields.clear();
            system.loads.clear();
            Integrator::Modal(Box::new(modal))
        }
    };
    if let Integrator::Implicit(ie) = &mut integrator {
        if contact.is_some() || instruments.is_some() {
            ie.enable_contact(n, &touchable);
        }
    }
    let visual = match &cfg.visual {
        None => None,
        Some(v) => {
            let (model, note) = visual::build(origin, v, &mesh, files, unit)?;
            notes.extend(note);
            Some(model)
        }
    };
    let info = SceneInfo {
        loads: loads_built,
        model: cfg.model.kind.name(),
        element_kind: mesh.element_kind(),
        integrator: integrator.name(),
        linear_solver: if cfg.reduced.is_some() {
            "dense (reduced)"
        } else {
            solver::linear_solver_name(cfg)
        },
        warnings: notes,
    };
    let state = State {
        x: mesh.nodes().to_vec(),
        v: vec![Vec3::zeros(); n],
    };
    let guard = Guard::new(&state, GuardSettings::default());
    Ok(Simulation {
        mesh,
        system,
        state,
        integrator,
        time: 0.0,
        steps: 0,
        probes,
        info,
        contact,
        instruments,
        applied_before: vec![Vec3::zeros(); n],
        visual,
        surface_locator: None,
        guard,
        schedule,
        clock: (0.0, 0),
    })
}

/// `[[probe]]` tables → named node sets (names checked unique by
/// `check::scene`).
fn probes(
    origin: &str,
    cfg: &SceneConfig,
    mesh: &Mesh,
    groups: &[NodeGroup],
    unit: Real,
) -> Result<Vec<Probe>, SceneError> {
    cfg.probe
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let field = format!("probe[{k}].select");
            let nodes = non_empty(
                origin,
                &field,
                select(&p.select, mesh, groups, unit),
                &p.select,
            )?;
            Ok(Probe {
                name: p.name.clone(),
                nodes,
            })
        })
        .collect()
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
