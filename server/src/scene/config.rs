//! The scene schema, as serde types. Unknown fields are rejected with the
//! field's name (serde's `deny_unknown_fields`), so a typo never passes
//! silently. Field names are fixed by the engine-core issue, so that scenes
//! written elsewhere keep working.

use crate::mesh::generate::TubeSpec;
use crate::Real;
use serde::Deserialize;
use std::path::PathBuf;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneConfig {
    pub mesh: MeshConfig,
    pub material: MaterialConfig,
    pub model: ModelConfig,
    #[serde(default)]
    pub solver: SolverConfig,
    #[serde(default)]
    pub fixed: Vec<FixedConfig>,
    #[serde(default)]
    pub load: Vec<LoadConfig>,
    #[serde(default)]
    pub probe: Vec<ProbeConfig>,
    /// The rigid tool; no collision is built without it.
    pub tool: Option<ToolConfig>,
    /// A renderer's surface mapped onto the mechanical mesh.
    pub visual: Option<VisualConfig>,
    /// A reduced model of a fine mesh, shown on `[mesh]`.
    pub reduced: Option<ReducedConfig>,
    /// Guidewires and catheters pushed and turned through introducers.
    #[serde(default)]
    pub instrument: Vec<InstrumentConfig>,
}

/// `[reduced]`: the scene's `[model]` on the fine mesh `[reduced.fine]`
/// (same material, fixed sets and loads, selected on the fine mesh),
/// reduced to its lowest `modes` vibration modes plus one static
/// correction per load, and stepped on the coarse `[mesh]`, whose nodes
/// it moves and where the tool touches. With `model.kind = "fem-stvk"`
/// the reduced model is non-linear (the fine StVK projected on the
/// basis) and the basis gains the modal derivatives of its lowest
/// `derivatives` modes and of the loads' static shapes (default
/// [`DEFAULT_DERIVATIVE_SEEDS`]) and the fine model's equilibria under
/// each load at the multiples `snapshots` of it (default
/// [`DEFAULT_SNAPSHOTS`]).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReducedConfig {
    pub modes: usize,
    pub derivatives: Option<usize>,
    pub snapshots: Option<Vec<Real>>,
    pub fine: MeshConfig,
}

/// The multiples of each load whose fine equilibria enter the basis when
/// `[reduced]` does not say: a load applied at once rings up to about
/// twice its static answer, so rest to twice it is what the wall visits.
pub const DEFAULT_SNAPSHOTS: [Real; 4] = [0.5, 1.0, 1.5, 2.0];

/// The modes that seed modal derivatives when `[reduced]` does not say:
/// with one load's static shape, 15 derivatives and a rank about 30 at
/// 12 modes, whose online cost (`O(r⁴/2)`) stays well inside a 1 ms tick.
pub const DEFAULT_DERIVATIVE_SEEDS: usize = 4;

/// The largest contact stiffness a scene may ask for (N/m): 100 N/mm,
/// ten times what haptic devices render; the implicit step is tested
/// stable up to it at dt = 1 ms.
pub const MAX_CONTACT_STIFFNESS: Real = 1.0e5;

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ToolShapeKind {
    Sphere,
    Capsule,
}

/// `[tool]`: lengths in metres whatever the mesh's unit (a tool is
/// specified by its maker); `collision_mesh` in the mesh's unit and frame.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolConfig {
    pub shape: ToolShapeKind,
    /// m.
    pub radius: Real,
    /// m, capsules only: the core segment behind the tip.
    pub length: Option<Real>,
    /// Penalty stiffness (N/m).
    pub stiffness: Real,
    /// Penalty damping (N·s/m).
    #[serde(default)]
    pub damping: Real,
    /// Coulomb coefficient.
    #[serde(default)]
    pub friction: Real,
    /// m: the radius of the disc each contact's force is spread over (the
    /// tip's contact patch, [`crate::collision::ContactPatch`]). Without
    /// it (or 0) a contact is a point, whose felt force depends on the
    /// mesh: it grows softer with every refinement.
    pub patch_radius: Option<Real>,
    /// A surface file mapped onto the mechanical mesh, used instead of its
    /// own surface for contact.
    pub collision_mesh: Option<PathBuf>,
    /// m/s: the fastest the tool follows its commanded pose. A pose further
    /// than a step at this speed is followed at it, over the coming steps
    /// (a `servo_cp` 52 mm away no longer moves the tool 52 mm in one
    /// tick). Without it the tool slows only near the wall (half its
    /// radius a step).
    pub max_speed: Option<Real>,
    /// Initial pose (m); the tool is absent until a pose is commanded
    /// when this is not given.
    pub position: Option<[Real; 3]>,
    /// Initial orientation `[w, x, y, z]`.
    pub orientation: Option<[Real; 4]>,
}

/// `[visual]`: a surface file (in the mesh's unit and frame).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VisualConfig {
    pub mesh: PathBuf,
}

/// Length unit of the mesh's coordinates and of selection geometry.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
pub enum Unit {
    #[default]
    #[serde(rename = "m")]
    Metre,
    #[serde(rename = "cm")]
    Centimetre,
    #[serde(rename = "mm")]
    Millimetre,
}

impl Unit {
    /// Metres per unit.
    pub fn to_metres(self) -> Real {
        match self {
            Unit::Metre => 1.0,
            Unit::Centimetre => 1e-2,
            Unit::Millimetre => 1e-3,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshConfig {
    /// A mesh file, relative to the scene file's folder.
    pub file: Option<PathBuf>,
    /// A generated vessel segment.
    pub generate: Option<Generate>,
    #[serde(default)]
    pub unit: Unit,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Generate {
    TubeTet(TubeSpec),
    TubeTri(TubeSpec),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialConfig {
    pub young_modulus: Property,
    pub poisson_ratio: Real,
    pub density: Property,
    pub thickness: Option<Property>,
    /// A viscoelastic wall: the Prony terms of its relaxation modulus
    /// `E(t) = E₀ (1 − Σ g_k (1 − e^{−t/τ_k}))`, `E₀` = `young_modulus`
    /// (the instantaneous modulus). None: elastic.
    #[serde(default)]
    pub prony: Vec<PronyConfig>,
}

/// One Prony term: the share `fraction` (g) of the instantaneous modulus
/// that relaxes with time constant `tau` (s).
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PronyConfig {
    pub fraction: Real,
    pub tau: Real,
}

/// A wall property: one number for the whole wall, or per element from a
/// data array of the mesh file, `{ array = "NAME", scale = S }` — the
/// array's values times `scale` (default 1) in the field's SI unit. A
/// point array gives an element the mean of its corner nodes' values; a
/// cell array its own value.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(
    untagged,
    expecting = "a number, or an array of the mesh file as { array = \"NAME\", scale = S }"
)]
pub enum Property {
    Value(Real),
    Array(ArrayProperty),
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArrayProperty {
    /// The array's name in the mesh file.
    pub array: String,
    /// What one unit of the array is in the field's SI unit.
    #[serde(default = "unit_scale")]
    pub scale: Real,
}

fn unit_scale() -> Real {
    1.0
}

impl Property {
    /// The number, when the property is one.
    pub fn value(&self) -> Option<Real> {
        match self {
            Property::Value(v) => Some(*v),
            Property::Array(_) => None,
        }
    }
}

impl From<Real> for Property {
    fn from(v: Real) -> Self {
        Property::Value(v)
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    pub kind: ModelKind,
    /// Triangle meshes: add discrete-shell hinge bending with the plate
    /// rigidity `D = E t³ / (12 (1 − ν²))`.
    #[serde(default)]
    pub bending: bool,
    /// `fem-corotational`: use the rest stiffness in the implicit matrix
    /// (constant, factored once) instead of the exact tangent.
    #[serde(default)]
    pub frozen_matrix: bool,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    TensorMass,
    TensorMassStvk,
    FemLinear,
    FemCorotational,
    /// St Venant–Kirchhoff FEM: on linear elements the energy of
    /// `tensor-mass-stvk` (the same element-by-element evaluation), on
    /// quadratic tetrahedra its integral over the 10-node element.
    FemStvk,
    MassSpring,
}

impl ModelKind {
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::TensorMass => "tensor-mass",
            ModelKind::TensorMassStvk => "tensor-mass-stvk",
            ModelKind::FemLinear => "fem-linear",
            ModelKind::FemCorotational => "fem-corotational",
            ModelKind::FemStvk => "fem-stvk",
            ModelKind::MassSpring => "mass-spring",
        }
    }

    /// Linear strain: the model of small displacements on the rest shape
    /// (tensor-mass, linear FEM). Its consistent pressure is a dead load.
    pub fn linear_strain(self) -> bool {
        matches!(self, ModelKind::TensorMass | ModelKind::FemLinear)
    }
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum IntegratorKind {
    #[default]
    ImplicitEuler,
    ExplicitEuler,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LinearSolverKind {
    #[default]
    Cg,
    /// Sparse direct L Lᵀ: factored once for linear models at a fixed dt,
    /// every step for non-linear ones.
    Cholesky,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PreconditionerKind {
    /// A sparse Cholesky factor up to 400k unknowns (factored once for
    /// linear models, frozen and refreshed on demand for non-linear ones);
    /// above that multigrid on a generated tube-tet, else IC(0) for linear
    /// models and block-Jacobi otherwise.
    #[default]
    Auto,
    BlockJacobi,
    Ic0,
    Cholesky,
    /// Geometric multigrid on a generated tube-tet grid: time and memory
    /// linear in the nodes, at a few times the factor's step on the sizes
    /// measured (BENCHMARKS.md, *Scaling*).
    Multigrid,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum OrderingKind {
    Auto,
    Amd,
    NestedDissection,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    pub integrator: IntegratorKind,
    pub linear: LinearSolverKind,
    /// CG preconditioner.
    pub preconditioner: PreconditionerKind,
    /// The sparse Cholesky factor's fill-reducing ordering: "auto" (both
    /// tried, the smaller factor kept), "amd" or "nested-dissection".
    pub ordering: OrderingKind,
    /// CG iteration cap.
    pub max_iterations: usize,
    /// CG relative residual tolerance; 0 runs exactly `max_iterations`.
    pub tolerance: Real,
    /// Extra Newton iterations after the linearised step.
    pub newton_iterations: usize,
    /// Time step (s).
    pub dt: Real,
    /// Rayleigh α (1/s).
    pub rayleigh_mass: Real,
    /// Rayleigh β (s).
    pub rayleigh_stiffness: Real,
}

impl Default for SolverConfig {
    fn default() -> Self {
        SolverConfig {
            integrator: IntegratorKind::ImplicitEuler,
            linear: LinearSolverKind::Cg,
            preconditioner: PreconditionerKind::Auto,
            ordering: OrderingKind::Auto,
            max_iterations: 200,
            tolerance: 1e-6,
            newton_iterations: 0,
            dt: 1e-3,
            rayleigh_mass: 0.0,
            rayleigh_stiffness: 0.0,
        }
    }
}

/// A set of nodes, by region (in the mesh's unit) or by index.
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Select {
    Box {
        min: [Real; 3],
        max: [Real; 3],
    },
    Sphere {
        center: [Real; 3],
        radius: Real,
    },
    /// Nodes whose distance to the axis line through `point` lies in
    /// `[r_min, r_max]`.
    Cylinder {
        point: [Real; 3],
        axis: [Real; 3],
        #[serde(default)]
        r_min: Real,
        r_max: Real,
    },
    /// 0-based indices in the mesh file's node order.
    Nodes(Vec<usize>),
    /// A tube's end rims: a tetrahedral mesh's flat end faces, a triangle
    /// mesh's boundary loops.
    OpenEnds(bool),
    /// A named node set: a Gmsh physical group, or `rim_N` (open rims,
    /// largest first), `inner`, `outer` (see `mesh::groups`).
    Group(String),
    /// A named boundary surface: `inner` or `outer` of a wall, or a Gmsh
    /// physical surface.
    Surface(String),
    /// Every node.
    All(bool),
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
pub enum Axis {
    #[serde(rename = "x")]
    X,
    #[serde(rename = "y")]
    Y,
    #[serde(rename = "z")]
    Z,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixedConfig {
    pub select: Select,
    /// Components to fix; all three when absent.
    pub axes: Option<Vec<Axis>>,
    /// The set moves rigidly (on its fixed axes) instead of staying put.
    pub motion: Option<MotionConfig>,
}

/// A fixed set's rigid motion: exactly one of `file` (a tool-trace CSV,
/// `t, x, y, z[, qw, qx, qy, qz]`, taken relative to its first sample) or
/// `velocity` (m/s, constant from t = 0). Rotations turn about `pivot`
/// (the mesh's unit), by default the set's centroid at rest.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionConfig {
    pub file: Option<PathBuf>,
    pub velocity: Option<[Real; 3]>,
    pub pivot: Option<[Real; 3]>,
}

/// A load's value in time: exactly one of `file` (a CSV of time (s) and
/// factor on the load's value) or `pulse` (the cardiac cycle; pressure
/// loads only, and then the pressure's `value` is not given).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveformConfig {
    pub file: Option<PathBuf>,
    pub pulse: Option<PulseConfig>,
}

/// Pressures in Pa, the heart rate in beats per minute.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PulseConfig {
    pub diastolic: Real,
    pub systolic: Real,
    pub heart_rate: Real,
}

/// The side of a triangle surface a pressure acts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PressureSide {
    /// From the lumen: a positive pressure inflates the vessel.
    Inner,
    /// From outside: a positive pressure squeezes it.
    Outer,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LoadConfig {
    /// A total force (N), spread evenly over the selected nodes; on a
    /// quadratic mesh shared as a uniform traction over the whole boundary
    /// faces the selection holds, by their six shape functions.
    Force {
        value: [Real; 3],
        select: Option<Select>,
        waveform: Option<WaveformConfig>,
    },
    /// A pressure (Pa) on the boundary faces whose nodes are all selected.
    /// Following the deforming surface, except on linear-strain models
    /// (tensor-mass, linear FEM), where it is a dead load on the rest
    /// shape (the consistent one for linear theory) unless `follow = true`.
    /// On a triangle surface it acts from the lumen (`side = "inner"`, the
    /// default: the side the surface encloses once its rims are capped,
    /// whatever its winding) or from outside (`side = "outer"`).
    /// `value` may be left out when `waveform.pulse` gives the pressure.
    Pressure {
        value: Option<Real>,
        select: Option<Select>,
        follow: Option<bool>,
        side: Option<PressureSide>,
        waveform: Option<WaveformConfig>,
    },
    /// A traction (Pa: force per rest area, fixed in direction, a dead
    /// load) on the boundary faces whose nodes are all selected,
    /// integrated with the elements' shape functions (3- and 6-node
    /// faces). With `bell`, it falls from `value` at the bell's centre to
    /// zero at its radius as `(1 − r²/R²)²` (a total of `π R² / 3` times
    /// `value` on a flat wall): a pressing finger or a tool's patch as a
    /// load, the same on every mesh.
    Traction {
        value: [Real; 3],
        select: Option<Select>,
        bell: Option<BellConfig>,
        waveform: Option<WaveformConfig>,
    },
    /// Gravity (m/s²); (0, 0, −9.81) when `value` is absent.
    Gravity {
        value: Option<[Real; 3]>,
        waveform: Option<WaveformConfig>,
    },
}

impl LoadConfig {
    pub fn waveform(&self) -> Option<&WaveformConfig> {
        match self {
            LoadConfig::Force { waveform, .. }
            | LoadConfig::Pressure { waveform, .. }
            | LoadConfig::Traction { waveform, .. }
            | LoadConfig::Gravity { waveform, .. } => waveform.as_ref(),
        }
    }
}

/// A traction's bell profile: centre and radius in the mesh's unit, like
/// selection geometry.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BellConfig {
    pub center: [Real; 3],
    pub radius: Real,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeConfig {
    pub name: String,
    pub select: Select,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum InstrumentKind {
    Guidewire,
    Catheter,
}

impl InstrumentKind {
    pub fn name(self) -> &'static str {
        match self {
            InstrumentKind::Guidewire => "guidewire",
            InstrumentKind::Catheter => "catheter",
        }
    }
}

/// `[[instrument]]`: a guidewire or catheter pushed and turned through an
/// introducer, as its datasheet gives it. Lengths and diameters in metres
/// whatever the mesh's unit (an instrument is specified by its maker);
/// the entry's `point` in the mesh's unit and frame, like selection
/// geometry. The robot's joints are its insertion (m past the entry) and
/// rotation (rad about the entry's direction).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InstrumentConfig {
    /// The name commands and traces use (CRTK's device name).
    pub name: String,
    pub kind: InstrumentKind,
    /// Total length (m).
    pub length: Real,
    /// m.
    pub outer_diameter: Real,
    /// m: a catheter's bore; 0 (the default) for a solid wire.
    #[serde(default)]
    pub inner_diameter: Real,
    /// The body's material: Young's modulus (Pa), and exactly one of the
    /// shear modulus (Pa) and Poisson's ratio; density (kg/m³).
    pub young_modulus: Real,
    pub shear_modulus: Option<Real>,
    pub poisson_ratio: Option<Real>,
    pub density: Real,
    /// The body's Coulomb coefficient against the wall (and a wire's
    /// against the bore it lies in).
    #[serde(default)]
    pub friction: Real,
    /// A softer distal segment.
    pub tip: Option<TipConfig>,
    /// The distal end's rest shape; straight when absent.
    pub shape: Option<ShapeConfig>,
    /// Required, but for an instrument `inside` a catheter, which enters
    /// through that catheter's introducer.
    pub entry: Option<EntryConfig>,
    /// The name of the catheter whose bore this instrument lies in.
    pub inside: Option<String>,
    /// Insertion at the start (m past the entry); a quarter element when
    /// absent.
    pub insertion: Option<Real>,
    /// The elements' length (m); 2 mm when absent.
    pub element_length: Option<Real>,
    /// The wall's (and the bore's) penalty on a node (N/m); 10⁴ when
    /// absent.
    pub contact_stiffness: Option<Real>,
    /// Mass-proportional damping of the rod (1/s): the drag of blood and
    /// the drive's friction; 50 when absent.
    pub damping: Option<Real>,
    /// The insertion joint's travel `[min, max]` (m); from a quarter
    /// element to the instrument's length when absent.
    pub travel: Option<[Real; 2]>,
    /// The fastest the insertion joint follows its command (m/s); 0.2
    /// when absent.
    pub max_speed: Option<Real>,
    /// The fastest the rotation joint follows its command (rad/s); 4π
    /// (two turns a second) when absent.
    pub max_turn_rate: Option<Real>,
    /// A tip force above this (N) is flagged in the sample and logged as
    /// a perforation risk (the wall does not tear).
    pub perforation_force_n: Option<Real>,
}

/// A softer distal segment: its length (m) and material; what it does not
/// give is the body's.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TipConfig {
    pub length: Real,
    pub young_modulus: Real,
    pub shear_modulus: Option<Real>,
    pub poisson_ratio: Option<Real>,
    pub density: Option<Real>,
    pub friction: Option<Real>,
}

/// The distal end's rest shape: an angled tip (the last `length` metres
/// turned through `angle_deg` degrees) or a J of `radius` metres.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ShapeConfig {
    Straight,
    Angled { angle_deg: Real, length: Real },
    J { radius: Real },
}

/// Where the instrument enters: an open rim of the mesh by group name
/// (`rim_0`, a Gmsh group), entered at its centre along its axis into
/// the vessel, or a `point` (mesh unit) and `direction`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EntryConfig {
    pub group: Option<String>,
    pub point: Option<[Real; 3]>,
    pub direction: Option<[Real; 3]>,
}
