//! The model the scene names, on the mesh it has: the matrix pattern, the
//! force fields and the lumped masses. Tetrahedra and triangles take
//! different fields and different Lamé parameters (3-D against plane
//! stress), so each has its own function.

use super::{invalid, SceneError};
use crate::mesh::{Mesh, TetMesh, TriMesh};
use crate::physics::forcefield::tet10::{
    FemCorotationalTet10, FemLinearTet10, FoldedElement, StvkTet10,
};
use crate::physics::forcefield::{
    FemCorotational, FemCorotationalTet, FemCorotationalTri, FemLinearTet, FemLinearTri,
    ForceField, HingeBending, MassSpring, PronyTerm, StvkTet, StvkTri, TensorMassTet,
    TensorMassTri, Viscoelastic,
};
use crate::physics::linalg::BlockCsr;
use crate::physics::mass;
use crate::physics::material::{ElementMaterial, Lame};
use crate::physics::per_element::PerElement;
use crate::scene::config::{ModelConfig, ModelKind, PronyConfig};
use crate::{Real, Vec3};

/// What the mechanical system is assembled from.
pub(super) struct Model {
    pub pattern: BlockCsr,
    pub fields: Vec<Box<dyn ForceField>>,
    pub masses: Vec<Real>,
}

/// The model on `mesh`; with Prony terms (`check::scene` has ensured a
/// model that takes them), a viscoelastic one, `dt` its first step.
pub(super) fn build(
    origin: &str,
    cfg: &ModelConfig,
    material: &ElementMaterial,
    mesh: &Mesh,
    prony: &[PronyConfig],
    dt: Real,
) -> Result<Model, SceneError> {
    let memory = Memory {
        terms: prony
            .iter()
            .map(|t| PronyTerm {
                fraction: t.fraction,
                tau: t.tau,
            })
            .collect(),
        dt,
    };
    let mut model = match mesh {
        Mesh::Tet(t) => solid(origin, cfg, material, t, &memory)?,
        Mesh::Tri(t) => membrane(origin, cfg, material, t, &memory)?,
    };
    if cfg.kind.linear_strain() && !memory.terms.is_empty() {
        viscoelastic(&mut model, &memory, mesh.nodes());
    }
    Ok(model)
}

/// A viscoelastic wall's Prony terms (none: elastic) and first step.
struct Memory {
    terms: Vec<PronyTerm>,
    dt: Real,
}

impl Memory {
    /// The corotational field, with the memory when there is one.
    fn corotational<const N: usize>(&self, f: FemCorotational<N>) -> FemCorotational<N> {
        if self.terms.is_empty() {
            f
        } else {
            f.with_prony(&self.terms, self.dt)
        }
    }
}

fn solid(
    origin: &str,
    cfg: &ModelConfig,
    material: &ElementMaterial,
    t: &TetMesh,
    memory: &Memory,
) -> Result<Model, SceneError> {
    if cfg.bending {
        return Err(invalid(
            origin,
            "model.bending",
            "true on a tetrahedral mesh: a solid wall bends by itself; bending is for triangle (shell) meshes",
        ));
    }
    let pattern = BlockCsr::from_edges(t.nodes.len(), &t.edges());
    let lame = material.lame();
    if t.order() == 2 {
        let field = quadratic(origin, cfg, lame, t, &pattern, memory)?;
        return Ok(Model {
            pattern,
            fields: vec![field],
            masses: mass::lumped_tet(t, material.density.clone()),
        });
    }
    let (x, e) = (&t.nodes, &t.tets);
    let field: Box<dyn ForceField> = match cfg.kind {
        ModelKind::TensorMass => Box::new(TensorMassTet::new(x, e, lame, &pattern)),
        ModelKind::TensorMassStvk | ModelKind::FemStvk => {
            Box::new(StvkTet::new(x, e, lame, &pattern))
        }
        ModelKind::FemLinear => Box::new(FemLinearTet::new(x, e, lame, &pattern)),
        ModelKind::FemCorotational => Box::new(memory.corotational(FemCorotationalTet::new(
            x,
            e,
            lame,
            &pattern,
            cfg.frozen_matrix,
        ))),
        ModelKind::MassSpring => Box::new(MassSpring::tet(
            x,
            e,
            material.young_modulus.clone(),
            &pattern,
        )),
    };
    Ok(Model {
        pattern,
        fields: vec![field],
        masses: mass::lumped_tet(t, material.density.clone()),
    })
}

/// The models that run on quadratic (10-node) tetrahedra; the others are
/// refused by name.
fn quadratic(
    origin: &str,
    cfg: &ModelConfig,
    lame: PerElement<Lame>,
    t: &TetMesh,
    pattern: &BlockCsr,
    memory: &Memory,
) -> Result<Box<dyn ForceField>, SceneError> {
    // Validation refuses a folding element; one that reaches here is named.
    let folded = |e: FoldedElement| invalid(origin, "mesh", e.to_string());
    match cfg.kind {
        ModelKind::FemLinear => Ok(Box::new(
            FemLinearTet10::new(&t.nodes, &t.elements10(), lame, pattern).map_err(folded)?,
        )),
        ModelKind::FemStvk => Ok(Box::new(
            StvkTet10::new(&t.nodes, &t.elements10(), lame, pattern).map_err(folded)?,
        )),
        ModelKind::FemCorotational => {
            let f = FemCorotationalTet10::new(
                &t.nodes,
                &t.elements10(),
                lame,
                pattern,
                cfg.frozen_matrix,
            )
            .map_err(folded)?;
            Ok(Box::new(if memory.terms.is_empty() {
                f
            } else {
                f.with_prony(&memory.terms, memory.dt)
            }))
        }
        other => Err(invalid(
            origin,
            "model.kind",
            format!(
                "'{}' on a quadratic (10-node) tetrahedral mesh: tensor-mass, its StVK variant and mass-spring are defined on the edges of linear tetrahedra only; expected kind = \"fem-linear\", \"fem-corotational\" or \"fem-stvk\" for this mesh, or a linear mesh (order = 1)",
                other.name()
            ),
        )),
    }
}

/// A linear model's elastic field made viscoelastic; bending, where there
/// is any, stays elastic.
fn viscoelastic(model: &mut Model, memory: &Memory, rest: &[Vec3]) {
    let elastic = model.fields.remove(0);
    model.fields.insert(
        0,
        Box::new(Viscoelastic::new(elastic, &memory.terms, rest, memory.dt)),
    );
}

fn membrane(
    origin: &str,
    cfg: &ModelConfig,
    material: &ElementMaterial,
    t: &TriMesh,
    memory: &Memory,
) -> Result<Model, SceneError> {
    let Some(thickness) = material.thickness.clone() else {
        return Err(invalid(
            origin,
            "material.thickness",
            "missing: a triangle (membrane) mesh needs the wall thickness in metres",
        ));
    };
    let mut pairs = t.edges();
    if cfg.bending {
        pairs.extend(HingeBending::extra_pairs(&t.tris));
    }
    let pattern = BlockCsr::from_edges(t.nodes.len(), &pairs);
    let lame = material.lame_plane_stress();
    let (x, e) = (&t.nodes, &t.tris);
    let field: Box<dyn ForceField> = match cfg.kind {
        ModelKind::TensorMass => {
            Box::new(TensorMassTri::new(x, e, thickness.clone(), lame, &pattern))
        }
        ModelKind::TensorMassStvk | ModelKind::FemStvk => {
            Box::new(StvkTri::new(x, e, thickness.clone(), lame, &pattern))
        }
        ModelKind::FemLinear => {
            Box::new(FemLinearTri::new(x, e, thickness.clone(), lame, &pattern))
        }
        ModelKind::MassSpring => Box::new(MassSpring::tri(
            x,
            e,
            material.young_modulus.clone(),
            thickness.clone(),
            &pattern,
        )),
        ModelKind::FemCorotational => Box::new(memory.corotational(FemCorotationalTri::new(
            x,
            e,
            thickness.clone(),
            lame,
            &pattern,
            cfg.frozen_matrix,
        ))),
    };
    let mut fields = vec![field];
    if cfg.bending {
        let nu = material.poisson_ratio;
        let rigidity = material.young_modulus.zip(&thickness, e.len(), |young, t| {
            young * t.powi(3) / (12.0 * (1.0 - nu * nu))
        });
        fields.push(Box::new(HingeBending::new(x, e, rigidity, &pattern)));
    }
    Ok(Model {
        pattern,
        fields,
        masses: mass::lumped_tri(t, material.density.clone(), thickness),
    })
}
