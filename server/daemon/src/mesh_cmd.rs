//! `vesseld mesh wall`: from a segmented lumen surface to a simulation-ready
//! wall (or membrane) in one command, with a report of what was mended,
//! the rims by name, and the elements' quality. Lengths on the command line
//! are metres like every physical quantity; the output keeps the surface's
//! unit, so a scene reads it with the same `unit` as the surface.

use crate::rounded::rounded;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use vesselsim::mesh::wall::{self, Thickness, Wall, WallSpec};
use vesselsim::mesh::{Mesh, TriMesh};
use vesselsim::Real;
use vesselsim_io::mesh as io;
use vesselsim_io::mesh::gmsh_writer::{write_gmsh41, GroupCells, PhysicalGroup};
use vesselsim_io::mesh::DataArray;

#[derive(clap::Subcommand, Debug)]
pub enum MeshCommand {
    /// Grow a tetrahedral wall out of a lumen surface (STL, OBJ, VTP, VTK,
    /// or MSH with triangles) and write it as Gmsh 4.1 with physical groups
    /// rim_0, rim_1, … (open rims, largest first), inner, outer and wall.
    /// Exits 2 when the surface cannot be given a valid wall.
    Wall(WallArgs),
}

#[derive(clap::Args, Debug)]
pub struct WallArgs {
    /// The lumen surface.
    #[arg(long, value_name = "FILE")]
    surface: PathBuf,
    /// The surface file's length unit, as a scene's `[mesh] unit`.
    #[arg(long, value_enum, default_value_t = LengthUnit::M)]
    unit: LengthUnit,
    /// Wall thickness in metres (e.g. 0.0005 for 0.5 mm). A wall needs
    /// this or --thickness-array.
    #[arg(long, value_name = "M", conflicts_with = "thickness_array")]
    thickness: Option<Real>,
    /// Take the thickness per vertex from this point array of the surface
    /// file (VTK XML .vtp/.vtu), times --thickness-scale.
    #[arg(long, value_name = "NAME")]
    thickness_array: Option<String>,
    /// Metres per unit of --thickness-array's values (1e-3 for an array in mm).
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    thickness_scale: Real,
    /// Prism layers through the wall; each prism is three tetrahedra. Two
    /// is the fewest with which linear tetrahedra bend at all well.
    #[arg(long, default_value_t = 2)]
    layers: usize,
    /// 1: linear tetrahedra; 2: 10-node tetrahedra.
    #[arg(long, default_value_t = 1)]
    order: u8,
    /// Remesh the surface to edges of about this length (metres) first,
    /// e.g. to bring a segmentation of tens of thousands of triangles to
    /// a mesh that steps at haptic rate.
    #[arg(long, value_name = "M")]
    target_edge: Option<Real>,
    /// Write the cleaned (and remeshed) surface as a triangle membrane,
    /// with its rims as line groups, instead of a wall.
    #[arg(long)]
    membrane: bool,
    /// The output file (.msh, Gmsh 4.1 ASCII).
    #[arg(long, value_name = "FILE.msh")]
    out: PathBuf,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum LengthUnit {
    M,
    Cm,
    Mm,
}

impl LengthUnit {
    fn metres(self) -> Real {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Cm => 1e-2,
            LengthUnit::Mm => 1e-3,
        }
    }

    fn name(self) -> &'static str {
        match self {
            LengthUnit::M => "m",
            LengthUnit::Cm => "cm",
            LengthUnit::Mm => "mm",
        }
    }
}

pub fn run(cmd: &MeshCommand) -> Result<ExitCode> {
    match cmd {
        MeshCommand::Wall(a) => wall_cmd(a),
    }
}

fn wall_cmd(a: &WallArgs) -> Result<ExitCode> {
    let (surface, arrays) = read_surface(&a.surface)?;
    let per_metre = 1.0 / a.unit.metres();
    let u = a.unit.name();
    println!(
        "surface {}: {} vertices, {} triangles (unit {u})",
        a.surface.display(),
        surface.nodes.len(),
        surface.tris.len()
    );
    let target = a.target_edge.map(|l| l * per_metre);
    if a.membrane {
        let (s, report, from, rims) = wall::prepare(&surface, target)
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.surface.display()))?;
        print_clean(&report, from, &s, u);
        print_rims(&rims, u);
        let lines: Vec<Vec<[usize; 2]>> = rims.iter().map(|r| r.edges.clone()).collect();
        let names: Vec<String> = (0..rims.len()).map(|k| format!("rim_{k}")).collect();
        let mut groups: Vec<PhysicalGroup> = names
            .iter()
            .zip(&lines)
            .map(|(name, l)| PhysicalGroup {
                name,
                cells: GroupCells::Lines(l),
            })
            .collect();
        groups.push(PhysicalGroup {
            name: "membrane",
            cells: GroupCells::Tris(&s.tris),
        });
        let carried = wall::carry(&surface, &scalar_arrays(&arrays), &s)
            .map_err(|e| anyhow::anyhow!("{}: {e}", a.surface.display()))?;
        print_carried(&carried);
        write_gmsh41(&a.out, &s.nodes, &groups, &carried)?;
        println!(
            "wrote {}: groups {}, membrane",
            a.out.display(),
            names.join(", ")
        );
        return Ok(ExitCode::SUCCESS);
    }
    let thickness = match (&a.thickness, &a.thickness_array) {
        (Some(t), _) => Thickness::Uniform(t * per_metre),
        (None, Some(name)) => Thickness::PerVertex(
            thickness_array(&a.surface, &arrays, name)?
                .iter()
                .map(|v| v * a.thickness_scale * per_metre)
                .collect(),
        ),
        (None, None) => bail!("a wall needs --thickness or --thickness-array (or give --membrane)"),
    };
    let spec = WallSpec {
        thickness,
        layers: a.layers,
        order: a.order,
        target_edge: target,
        point_arrays: scalar_arrays(&arrays),
    };
    let w = wall::build(&surface, &spec).map_err(|e| wall_error(a, &surface, &spec, e))?;
    print_clean(&w.clean, w.remeshed_from, &w.surface, u);
    print_rims(&w.rims, u);
    print_wall(&w, &spec, u);
    print_carried(&w.point_data);
    write_wall(&a.out, &w)?;
    let names: Vec<&str> = w.groups.iter().map(|g| g.name.as_str()).collect();
    println!(
        "wrote {}: groups {}, wall",
        a.out.display(),
        names.join(", ")
    );
    Ok(ExitCode::SUCCESS)
}

/// Why `mesh wall` made no wall, naming the file. A lumen that intersects
/// itself is often a segmentation's small defect that the command's own
/// remesh smooths away: then the message names the `--target-edge` that
/// mends it (tried here), in metres as the option takes it and in the
/// surface's unit, and the point in the surface's unit.
fn wall_error(
    a: &WallArgs,
    surface: &TriMesh,
    spec: &WallSpec,
    e: wall::WallError,
) -> anyhow::Error {
    let file = a.surface.display();
    let source = match &a.thickness_array {
        Some(name) => format!(" (thickness from point array {name})"),
        None => String::new(),
    };
    let wall::WallError::LumenSelfIntersection { near } = &e else {
        return anyhow::anyhow!("{file}{source}: {e}");
    };
    let u = a.unit.name();
    let at = format!(
        "the lumen surface intersects itself near {} {u}",
        wall::point_text(near)
    );
    if let Some(edge) = spec.target_edge {
        return anyhow::anyhow!(
            "{file}: {at}, even remeshed to edges of {} {u}; repair the segmentation, or try another --target-edge",
            rounded(edge)
        );
    }
    match remesh_that_mends(surface, spec) {
        Some(edge) => anyhow::anyhow!(
            "{file}: {at}; remeshed to edges of about {} {u} it makes a valid wall: run again with --target-edge {} (metres), or repair the segmentation",
            rounded(edge),
            rounded(edge * a.unit.metres())
        ),
        None => anyhow::anyhow!(
            "{file}: {at}; remeshing (--target-edge) at 1 to 3 times its mean edge does not mend it: repair the segmentation first"
        ),
    }
}

/// The first edge length, from the surface's mean edge up to three times
/// it (two significant digits, in its unit), at which the remeshed surface
/// gives a wall; none when no such remesh does.
fn remesh_that_mends(surface: &TriMesh, spec: &WallSpec) -> Option<Real> {
    let (sum, count) = surface.tris.iter().fold((0.0, 0usize), |(s, c), t| {
        let e: Real = (0..3)
            .map(|k| (surface.nodes[t[k]] - surface.nodes[t[(k + 1) % 3]]).norm())
            .sum();
        (s + e, c + 3)
    });
    let mean = sum / count.max(1) as Real;
    [1.0, 1.5, 2.0, 3.0]
        .iter()
        .map(|f| two_digits(f * mean))
        .find(|&edge| {
            let remeshed = WallSpec {
                target_edge: Some(edge),
                ..spec.clone()
            };
            wall::build(surface, &remeshed).is_ok()
        })
}

/// `v` rounded to two significant digits (a value to type as an option).
fn two_digits(v: Real) -> Real {
    if !(v > 0.0 && v.is_finite()) {
        return v;
    }
    let scale = (10.0 as Real).powi(1 - v.log10().floor() as i32);
    (v * scale).round() / scale
}

/// The surface's scalar point arrays: what is carried onto the output's
/// nodes (a segmentation's stiffness, thickness, …), for a scene's
/// `{ array = "NAME" }`.
fn scalar_arrays(arrays: &[DataArray]) -> Vec<DataArray> {
    arrays
        .iter()
        .filter(|a| a.components == 1)
        .cloned()
        .collect()
}

fn print_carried(arrays: &[DataArray]) {
    if arrays.is_empty() {
        return;
    }
    let names: Vec<String> = arrays.iter().map(|a| format!("'{}'", a.name)).collect();
    println!(
        "point arrays carried onto the nodes ($NodeData, for a scene's {{ array = \"NAME\" }}): {}",
        names.join(", ")
    );
}

/// The values of the one-component point array `name`.
fn thickness_array<'a>(path: &Path, arrays: &'a [DataArray], name: &str) -> Result<&'a [Real]> {
    let Some(a) = arrays.iter().find(|a| a.name == name) else {
        let names: Vec<&str> = arrays.iter().map(|a| a.name.as_str()).collect();
        bail!(
            "{}: --thickness-array {name}: no point array of that name (the file has: {})",
            path.display(),
            if names.is_empty() {
                "none".to_string()
            } else {
                names.join(", ")
            }
        );
    };
    if a.components != 1 {
        bail!(
            "{}: --thickness-array {name}: {} components per point; expected 1 (a thickness)",
            path.display(),
            a.components
        );
    }
    Ok(&a.values)
}

/// The surface as triangles and its point arrays; a volume mesh is
/// refused (it has a wall).
fn read_surface(path: &Path) -> Result<(TriMesh, Vec<DataArray>)> {
    let (mesh, arrays) = io::read_mesh_arrays(path)?;
    match mesh {
        Mesh::Tri(t) => Ok((t, arrays)),
        Mesh::Tet(t) => bail!(
            "{}: holds {} tetrahedra, a volume mesh already; `mesh wall` grows a wall out of a lumen surface (triangles)",
            path.display(),
            t.tets.len()
        ),
    }
}

fn print_clean(r: &wall::CleanReport, from: Option<usize>, s: &TriMesh, u: &str) {
    println!(
        "cleaned: {} vertices welded, {} degenerate and {} duplicate triangles dropped, {} unused vertices dropped, {} triangles reversed to face away from the lumen; {} part(s){}",
        r.welded,
        r.degenerate,
        r.duplicates,
        r.unused,
        r.reversed,
        r.parts,
        if r.undecided_parts > 0 {
            format!(
                ", {} without an inside (kept the file's winding)",
                r.undecided_parts
            )
        } else {
            String::new()
        }
    );
    let mut lengths: Vec<Real> = s
        .edges()
        .iter()
        .map(|&[i, j]| (s.nodes[i] - s.nodes[j]).norm())
        .collect();
    lengths.sort_by(Real::total_cmp);
    let median = lengths.get(lengths.len() / 2).copied().unwrap_or(0.0);
    match from {
        Some(n) => println!(
            "remeshed: {n} → {} triangles, {} vertices, median edge {median:.4} {u}",
            s.tris.len(),
            s.nodes.len()
        ),
        None => println!(
            "surface used as it is: {} triangles, median edge {median:.4} {u}",
            s.tris.len()
        ),
    }
}

fn print_rims(rims: &[wall::Rim], u: &str) {
    if rims.is_empty() {
        println!("rims: none (a closed surface)");
    }
    for (k, r) in rims.iter().enumerate() {
        println!(
            "rim_{k}: centre ({:.3}, {:.3}, {:.3}) {u}, outward normal ({:.3}, {:.3}, {:.3}), area {:.4} {u}² (radius {:.3} {u}), {} vertices",
            r.centre.x,
            r.centre.y,
            r.centre.z,
            r.normal.x,
            r.normal.y,
            r.normal.z,
            r.area,
            r.radius(),
            r.nodes.len()
        );
    }
}

fn print_wall(w: &Wall, spec: &WallSpec, u: &str) {
    let q = &w.quality;
    println!(
        "wall: {} nodes, {} tetrahedra (order {}, {} layer(s))",
        w.mesh.nodes.len(),
        q.elements,
        spec.order,
        spec.layers
    );
    println!(
        "quality: min dihedral angle {:.1}°, aspect ratio median {:.2}, max {:.2} (1 = regular); volume {:.4} {u}³ = {:.3} × area × thickness",
        q.min_dihedral_deg,
        q.median_aspect,
        q.max_aspect,
        q.volume,
        q.volume / w.nominal_volume
    );
    if w.thinned > 0 {
        println!(
            "thinned: {} surface vertices, to as little as {:.0} % of the thickness, where the wall would otherwise fold or pierce itself",
            w.thinned,
            100.0 * w.min_thickness_fraction
        );
    }
}

fn write_wall(out: &Path, w: &Wall) -> Result<()> {
    std::fs::write(out, vesselsim_io::mesh::gmsh_writer::wall_text(w))
        .with_context(|| format!("writing {}", out.display()))
}
