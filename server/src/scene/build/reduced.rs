//! `[reduced]` → the reduced model of the scene's `[model]` on the fine
//! mesh `[reduced.fine]`, shown on the coarse `[mesh]`
//! ([`crate::physics::reduced`]). The fine scene is the same scene with
//! the fine mesh (its fixed sets and loads selected on it), built by the
//! same builder; its basis is interpolated at the coarse nodes through
//! the fine elements' shape functions. Kept by content in the
//! [`SceneFiles`]' store: the first build of a scene pays the offline
//! stage, later ones read it back.

use super::{build_config_with, invalid, SceneError};
use crate::collision::{BarycentricMapping, CollisionSurface, ContactPatch, VertexSource};
use crate::mesh::Mesh;
use crate::physics::reduced::snapshots;
use crate::physics::reduced::store::{self, Refused};
use crate::physics::reduced::stvk::{self, ReducedStvk};
use crate::physics::reduced::{ritz, ModalEuler, ModalModel};
use crate::physics::system::MechanicalSystem;
use crate::scene::config::{
    IntegratorKind, LinearSolverKind, LoadConfig, ModelKind, ReducedConfig, SceneConfig,
    DEFAULT_DERIVATIVE_SEEDS, DEFAULT_SNAPSHOTS,
};
use crate::scene::SceneFiles;
use crate::{Real, Vec3};

/// The largest multiple of a load a static snapshot may ask for: the
/// basis is for the loads the scene declares, not ten times them.
const MAX_SNAPSHOT: Real = 10.0;

/// A coarse node farther than this outside the fine mesh (relative to the
/// fine mesh's size) is reported: it moves with the nearest fine element.
const OUTSIDE_NOTE: Real = 1e-3;

/// The coarse side of a reduced scene: the mesh it is shown on, its
/// system (for the fixed nodes) and the nodes the tool can touch.
#[derive(Clone, Copy)]
pub(super) struct Coarse<'a> {
    pub mesh: &'a Mesh,
    pub system: &'a MechanicalSystem,
    pub touchable: &'a [usize],
}

/// The integrator of a reduced scene on its coarse side, and notes for
/// the scene's report.
pub(super) fn build(
    origin: &str,
    cfg: &SceneConfig,
    r: &ReducedConfig,
    files: &dyn SceneFiles,
    coarse: Coarse,
    progress: &mut dyn FnMut(Real, &str),
) -> Result<(ModalEuler, Vec<String>), SceneError> {
    let Coarse { mesh, .. } = coarse;
    let nonlinear = cfg.model.kind == ModelKind::FemStvk;
    if !cfg.model.kind.linear_strain() && !nonlinear {
        return Err(invalid(
            origin,
            "model.kind",
            format!(
                "\"{}\" with [reduced]: expected \"fem-linear\" or \"tensor-mass\" (a linear reduced model) or \"fem-stvk\" (the non-linear one); corotation has no exact projection",
                cfg.model.kind.name()
            ),
        ));
    }
    if let (false, Some(d)) = (nonlinear, r.derivatives) {
        return Err(invalid(
            origin,
            "reduced.derivatives",
            format!("{d} with model.kind = \"{}\": expected no entry (modal derivatives are for the non-linear reduced model, model.kind = \"fem-stvk\")", cfg.model.kind.name()),
        ));
    }
    if let Some(s) = &r.snapshots {
        if !nonlinear {
            return Err(invalid(
                origin,
                "reduced.snapshots",
                format!("{s:?} with model.kind = \"{}\": expected no entry (static snapshots are for the non-linear reduced model, model.kind = \"fem-stvk\")", cfg.model.kind.name()),
            ));
        }
        if s.iter()
            .any(|m| !(m.is_finite() && *m > 0.0 && *m <= MAX_SNAPSHOT))
            || s.windows(2).any(|w| w[1] <= w[0])
        {
            return Err(invalid(
                origin,
                "reduced.snapshots",
                format!("{s:?}: expected ascending multiples of the loads in (0, {MAX_SNAPSHOT}]"),
            ));
        }
    }
    if cfg.solver.integrator != IntegratorKind::ImplicitEuler {
        return Err(invalid(
            origin,
            "solver.integrator",
            "\"explicit-euler\" with [reduced]: expected \"implicit-euler\" (the reduced model steps by implicit Euler in its basis)",
        ));
    }
    if let Some(k) = cfg.load.iter().position(|l| {
        matches!(
            l,
            LoadConfig::Pressure {
                follow: Some(true),
                ..
            }
        )
    }) {
        return Err(invalid(
            origin,
            format!("load[{k}].follow"),
            "true with [reduced]: expected a dead load (false or absent); the reduced model's loads act on its rest shape",
        ));
    }
    if let Some(k) = cfg.fixed.iter().position(|f| f.motion.is_some()) {
        return Err(invalid(
            origin,
            format!("fixed[{k}].motion"),
            "with [reduced]: expected a clamp at rest (the reduced basis is built for the clamps where they are)",
        ));
    }
    let store = files.reduced();
    let key = cache_key(origin, cfg, r, files, coarse)?;
    let place = store.location(&key);
    let mut notes = Vec::new();
    let fits = |m: &ModalModel| m.coarse.len() == 3 * mesh.nodes().len() * m.rank();
    // Whoever builds this model first holds its lock; another build of the
    // same scene (a second test, a second server) waits and reads it back
    // instead of paying the offline stage twice.
    let _building = store.lock(&key);
    let kept = match store.read(&key) {
        Ok(m) if fits(&m) => Ok(m),
        Ok(_) => Err(Refused::Unusable(
            "it does not fit the scene's coarse mesh".into(),
        )),
        Err(why) => Err(why),
    };
    let model = match kept {
        Ok(m) => {
            progress(1.0, "read from the cache");
            notes.push(format!("{origin}: [reduced]: read from {place}"));
            m
        }
        Err(why) => {
            if let Refused::Unusable(why) = why {
                notes.push(format!(
                    "{origin}: [reduced]: {place} refused: {why}; building it again"
                ));
            }
            let t0 = std::time::Instant::now();
            let (m, offline) = compute(origin, cfg, r, files, coarse, progress)?;
            notes.extend(offline);
            let took = t0.elapsed().as_secs_f64();
            match store.write(&key, &m) {
                Ok(()) => notes.push(format!(
                    "{origin}: [reduced]: built in {took:.1} s and kept in {place}"
                )),
                Err(e) => notes.push(format!(
                    "{origin}: [reduced]: built in {took:.1} s; not kept ({place}: {e})"
                )),
            }
            for gone in store.evict(&key) {
                notes.push(format!(
                    "{origin}: [reduced]: the cache is over its bound; evicted {gone}, the least recently used"
                ));
            }
            m
        }
    };
    notes.push(match model.stvk {
        Some(_) => format!(
            "{origin}: [reduced]: {} modes, {} static corrections, {} modal derivatives and {} static snapshots of a {}-node fine StVK model, projected exactly (non-linear: large rotations as far as the basis carries them)",
            model.modes, model.corrections, model.derivatives, model.snapshots, model.fine_nodes
        ),
        None => format!(
            "{origin}: [reduced]: {} modes and {} static corrections of a {}-node fine model (linear: small rotations only)",
            model.modes, model.corrections, model.fine_nodes
        ),
    });
    let integrator = ModalEuler::new(model, mesh.nodes(), cfg.solver.dt)
        .map_err(|m| invalid(origin, "reduced", m))?;
    Ok((integrator, notes))
}

/// What the model depends on: the coarse and fine meshes as built (nodes,
/// elements, named groups, data arrays: not how they were generated or
/// which file they came from), the fine wall's properties on each
/// element, the model, fixed sets, loads, the `[reduced]` settings, the
/// tool's patch and the nodes it can touch, and the cache's format and
/// algorithm version.
fn cache_key(
    origin: &str,
    cfg: &SceneConfig,
    r: &ReducedConfig,
    files: &dyn SceneFiles,
    coarse: Coarse,
) -> Result<String, SceneError> {
    let (fine_origin, fine_cfg) = fine_scene(origin, cfg, r);
    let fine = super::mesh::mechanical(&fine_origin, &fine_cfg, files)?;
    let fine_material = super::properties::resolve(&fine_origin, &fine_cfg.material, &fine)?;
    let settings = format!(
        "{}\n{:?}\n{:?}\n{:?}\nmodes {} derivatives {:?} snapshots {:?}\npatch {:?}",
        String::from_utf8_lossy(files.reduced().version()),
        cfg.model,
        cfg.fixed,
        cfg.load,
        r.modes,
        r.derivatives,
        r.snapshots,
        cfg.tool.as_ref().and_then(|t| t.patch_radius)
    );
    let coarse_mesh = format!("{:?}", coarse.mesh);
    let fine_mesh = format!("{:?}\n{:?}\n{:?}", fine.mesh, fine.groups, fine.arrays);
    let material = format!("{fine_material:?}");
    let touch: Vec<u8> = coarse
        .touchable
        .iter()
        .flat_map(|&j| (j as u64).to_le_bytes())
        .collect();
    Ok(store::key(&[
        settings.as_bytes(),
        coarse_mesh.as_bytes(),
        fine_mesh.as_bytes(),
        material.as_bytes(),
        &touch,
    ]))
}

/// The fine scene: the scene on `[reduced.fine]`'s mesh, without what only
/// the coarse side has (tool, instruments, visual, probes), solved directly.
fn fine_scene(origin: &str, cfg: &SceneConfig, r: &ReducedConfig) -> (String, SceneConfig) {
    let mut fine_cfg = cfg.clone();
    fine_cfg.mesh = r.fine.clone();
    fine_cfg.reduced = None;
    fine_cfg.tool = None;
    // The instruments step against the coarse wall the model is shown on;
    // built on the fine mesh too they were only work thrown away.
    fine_cfg.instrument.clear();
    fine_cfg.visual = None;
    fine_cfg.probe.clear();
    fine_cfg.solver.linear = LinearSolverKind::Cholesky;
    (format!("{origin}: [reduced.fine]"), fine_cfg)
}

/// The fine model as the error estimate runs it ([`crate::estimate`]):
/// the fine scene with the tool kept (the same surface, penalty and
/// patch) but frictionless and undamped, since a quasi-static check has
/// no path for friction to depend on, and a step so long that one step
/// of a linear model is its equilibrium (the mass term is `1/dt²` of
/// the stiffness' scale: 1e-6 of the carotid's lowest mode's). Its loads
/// keep no waveform: the check sets their scales.
pub fn shadow_scene(origin: &str, cfg: &SceneConfig) -> Option<(String, SceneConfig)> {
    let r = cfg.reduced.as_ref()?;
    let (_, mut shadow) = fine_scene(origin, cfg, r);
    shadow.tool = cfg.tool.clone().map(|mut t| {
        t.friction = 0.0;
        t.damping = 0.0;
        t.max_speed = None;
        t.position = None;
        t
    });
    shadow.solver.dt = SHADOW_DT;
    Some((format!("{origin}: the error estimate's fine model"), shadow))
}

/// The error estimate's step (s): the longest a scene may ask for.
const SHADOW_DT: Real = crate::limits::DT.hi;

/// The offline stage: the fine model, its basis, the basis at the coarse
/// nodes, and the residual compliance at the touchable ones.
fn compute(
    origin: &str,
    cfg: &SceneConfig,
    r: &ReducedConfig,
    files: &dyn SceneFiles,
    coarse: Coarse,
    progress: &mut dyn FnMut(Real, &str),
) -> Result<(ModalModel, Vec<String>), SceneError> {
    let mut notes = Vec::new();
    let (fine_origin, fine_cfg) = fine_scene(origin, cfg, r);
    let fine = build_config_with(&fine_origin, &fine_cfg, files, &mut |_, _| {})?;
    let Mesh::Tet(fine_mesh) = &fine.mesh else {
        return Err(invalid(
            origin,
            "reduced.fine",
            "a triangle mesh: expected a tetrahedral fine mesh (the reduced model is of a solid wall)",
        ));
    };
    let rest = fine.mesh.nodes();
    let loads = unit_loads(&fine.system, rest);
    let map = coarse_on_fine(origin, coarse.mesh, fine_mesh)?;
    let probes = touch_probes(cfg, &fine.mesh, coarse, &map);
    let nonlinear = cfg.model.kind == ModelKind::FemStvk;
    // The fine wall's modulus on each of its elements: read from the fine
    // mesh's own arrays when `[material]` names them.
    let fine_material = super::properties::resolve(
        &fine_origin,
        &fine_cfg.material,
        &super::mesh::mechanical(&fine_origin, &fine_cfg, files)?,
    )?;
    let young = &fine_material.young_modulus;
    let reference = young.range(fine_mesh.tets.len()).1;
    let points = if nonlinear {
        stvk::strain_points(fine_mesh, &young.map(|e| e / reference))
    } else {
        Vec::new()
    };
    let lame = crate::physics::material::Lame::of(reference, fine_material.poisson_ratio);
    let hessian = |a: &[Real], b: &[Real]| stvk::hessian_load(&points, lame, a, b);
    let snapshots = match nonlinear {
        true => {
            let multiples = r.snapshots.as_deref().unwrap_or(&DEFAULT_SNAPSHOTS);
            static_snapshots(
                origin,
                &fine.system,
                rest,
                &loads,
                multiples,
                progress,
                &mut notes,
            )
        }
        false => Vec::new(),
    };
    let derivatives = nonlinear.then(|| ritz::Derivatives {
        seeds: r.derivatives.unwrap_or(DEFAULT_DERIVATIVE_SEEDS),
        hessian: &hessian,
        snapshots: &snapshots,
    });
    // The linear model's whole offline stage, or its middle part when
    // snapshots come before it and the StVK energy is projected after.
    let (start, share) = if nonlinear { (0.2, 0.4) } else { (0.0, 0.98) };
    let basis = ritz::compute(
        &fine.system,
        rest,
        r.modes,
        &loads,
        &probes,
        derivatives,
        |x, stage| progress(start + share * x, stage),
    )
    .map_err(|m| invalid(origin, "reduced", m))?;
    let projected = nonlinear.then(|| {
        ReducedStvk::project(&points, lame, &basis.vectors, |x| {
            let from = start + share;
            progress(from + (0.98 - from) * x, "projecting the StVK energy")
        })
    });
    progress(0.98, "the basis at the coarse nodes");
    let coarse_values = basis_at_coarse(&basis, &map, coarse);
    let load = generalised_loads(&basis, &loads, &fine.system);
    progress(1.0, "done");
    let model = ModalModel {
        eigenvalues: basis.eigenvalues,
        coarse: coarse_values,
        load,
        modes: basis.modes,
        corrections: basis.corrections,
        derivatives: basis.derivatives,
        snapshots: basis.snapshots,
        fine_nodes: rest.len(),
        touchable: coarse.touchable.iter().map(|&j| j as u32).collect(),
        residual: basis.residual,
        stvk: projected,
    };
    Ok((model, notes))
}

/// Each of the fine system's loads at its nominal value, at rest.
fn unit_loads(fine: &MechanicalSystem, rest: &[Vec3]) -> Vec<Vec<Vec3>> {
    fine.loads
        .iter()
        .map(|l| {
            let mut f = vec![Vec3::zeros(); rest.len()];
            l.add_force(rest, &fine.mass, 1.0, &mut f);
            f
        })
        .collect()
}

/// The coarse nodes in the fine elements; refused when the fine mesh does
/// not cover the coarse one.
fn coarse_on_fine(
    origin: &str,
    mesh: &Mesh,
    fine_mesh: &crate::mesh::TetMesh,
) -> Result<BarycentricMapping, SceneError> {
    let map = BarycentricMapping::onto_tets(mesh.nodes(), fine_mesh);
    if map.max_outside > OUTSIDE_NOTE * bounds_diagonal(&fine_mesh.nodes) {
        return Err(invalid(
            origin,
            "reduced.fine",
            format!(
                "a coarse node lies {:.3e} m outside the fine mesh; expected the fine mesh to cover the coarse one (same geometry, finer)",
                map.max_outside
            ),
        ));
    }
    Ok(map)
}

/// Where the tool can touch: the basis is read at each touchable coarse
/// node, and a contact there loads the fine model at that point, or over
/// the tool's patch around it.
fn touch_probes(
    cfg: &SceneConfig,
    fine: &Mesh,
    coarse: Coarse,
    map: &BarycentricMapping,
) -> Vec<ritz::Probe> {
    let patch = cfg
        .tool
        .as_ref()
        .and_then(|t| t.patch_radius)
        .unwrap_or(0.0);
    let samples: Vec<ritz::FinePoint> = coarse
        .touchable
        .iter()
        .map(|&i| map.entries(i).map(|(n, w)| (n as usize, w)).collect())
        .collect();
    let loads_at = if patch > 0.0 {
        fine_patches(fine, coarse.mesh.nodes(), coarse.touchable, patch)
    } else {
        samples.clone()
    };
    loads_at
        .into_iter()
        .zip(samples)
        .map(|(load, sample)| ritz::Probe { load, sample })
        .collect()
}

/// The static shapes of each load at `multiples` of it (the non-linear
/// model's snapshots); a load whose solves stop early is noted.
fn static_snapshots(
    origin: &str,
    fine: &MechanicalSystem,
    rest: &[Vec3],
    loads: &[Vec<Vec3>],
    multiples: &[Real],
    progress: &mut dyn FnMut(Real, &str),
    notes: &mut Vec<String>,
) -> Vec<Vec<Real>> {
    let mut out = Vec::new();
    for (k, load) in loads.iter().enumerate() {
        let (found, failed) = snapshots::static_snapshots(fine, rest, load, multiples, |x| {
            progress(
                0.2 * (k as Real + x) / loads.len() as Real,
                "static snapshots",
            )
        });
        if let Some(why) = failed {
            notes.push(format!(
                "{origin}: [reduced]: load[{k}]: {} of {} static snapshots ({why})",
                found.len(),
                multiples.len()
            ));
        }
        out.extend(found);
    }
    out
}

/// The basis interpolated at the coarse nodes (zero where they are held).
fn basis_at_coarse(basis: &ritz::RitzBasis, map: &BarycentricMapping, coarse: Coarse) -> Vec<Real> {
    let rank = basis.eigenvalues.len();
    let nc = coarse.mesh.nodes().len();
    let free = coarse.system.fixed.free();
    let mut out = vec![0.0; 3 * nc * rank];
    for j in 0..rank {
        let col = basis.vectors.column(j);
        let block = &mut out[3 * nc * j..3 * nc * (j + 1)];
        for i in 0..nc {
            let mut u = Vec3::zeros();
            for (node, w) in map.entries(i) {
                let n = node as usize;
                u += Vec3::new(col[3 * n], col[3 * n + 1], col[3 * n + 2]) * w;
            }
            let u = u.component_mul(&free[i]);
            block[3 * i..3 * i + 3].copy_from_slice(u.as_slice());
        }
    }
    out
}

/// One generalised load per load and basis vector, so each load keeps its
/// own waveform.
fn generalised_loads(
    basis: &ritz::RitzBasis,
    loads: &[Vec<Vec3>],
    fine: &MechanicalSystem,
) -> Vec<Real> {
    let rank = basis.eigenvalues.len();
    let free = fine.fixed.free();
    let vectors = &basis.vectors;
    loads
        .iter()
        .flat_map(|f| {
            (0..rank).map(move |j| {
                let col = vectors.column(j);
                (0..f.len())
                    .map(|i| {
                        (0..3)
                            .map(|a| col[3 * i + a] * f[i][a] * free[i][a])
                            .sum::<Real>()
                    })
                    .sum::<Real>()
            })
        })
        .collect()
}

/// The tool's contact patch of radius `a` on the fine mesh's surface
/// around each touchable coarse node ([`ContactPatch`]): the loads whose
/// residual compliance a patch contact at that node meets.
fn fine_patches(
    fine: &Mesh,
    coarse: &[Vec3],
    touchable: &[usize],
    a: Real,
) -> Vec<ritz::FinePoint> {
    let surface = CollisionSurface::of_mesh(fine, 0.0);
    let VertexSource::Nodes(nodes) = &surface.source else {
        unreachable!("a mesh's own surface has its nodes for vertices")
    };
    let mut patch = ContactPatch::new(&surface, a);
    // The tree's queries fill at most the buffer's capacity.
    let mut scratch = Vec::with_capacity(surface.triangles.len());
    touchable
        .iter()
        .map(|&i| {
            let mut point = ritz::FinePoint::new();
            let Some((t, tp)) = surface.nearest_point(coarse[i], &mut scratch) else {
                return point;
            };
            patch.for_each_weight(&surface, t as u32, &tp, |v, w| {
                point.push((nodes[v], w));
                true
            });
            point
        })
        .collect()
}

fn bounds_diagonal(x: &[Vec3]) -> Real {
    let (mut lo, mut hi) = (Vec3::repeat(Real::INFINITY), Vec3::repeat(-Real::INFINITY));
    for p in x {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (hi - lo).norm()
}
