//! Gmsh `.msh` reader: format 4.1 (ASCII and binary) and 2.x ASCII (2.0, 2.1,
//! 2.2). Node tags are arbitrary integers; they are mapped to 0-based
//! indices in the order the nodes appear in the file. Element type 4
//! (4-node tetrahedron), 11 (10-node tetrahedron) and 2 (3-node triangle)
//! make the mesh; every other type is skipped. Physical groups
//! (`$PhysicalNames`, and in 4.1 the `$Entities` that carry them) are read
//! as named node sets, from elements of every type, so a scene can select
//! `rim_1` or `inner` by name. `$NodeData` and `$ElementData` (ASCII, or
//! binary in a 4.1 binary file) are read as named data arrays, the view
//! name being the first string tag; `$ElementNodeData` and other sections
//! are skipped.
//!
//! Hand-written rather than through the `mshio` crate: mshio only reads 4.1,
//! and for files whose node tags are contiguous it drops the tags, so a file
//! whose nodes are not listed in tag order would be read with the wrong
//! connectivity; it also cannot give line numbers.

use super::{capacity, Cells, DataArray, FileArrays, MeshFile, Scanner};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use vesselsim_core::mesh::{Mesh, MeshError, NodeGroup};
use vesselsim_core::Vec3;

/// Reads a Gmsh `.msh` file (4.1 ASCII/binary or 2.x ASCII).
pub fn read_gmsh(path: &Path) -> Result<Mesh, MeshError> {
    read_gmsh_groups(path).map(|(m, _)| m)
}

/// [`read_gmsh`] with the file's physical groups.
pub fn read_gmsh_groups(path: &Path) -> Result<(Mesh, Vec<NodeGroup>), MeshError> {
    let data = super::read_bytes(path)?;
    parse_gmsh_groups(&data, path)
}

#[derive(Clone, Copy, PartialEq)]
enum Version {
    V2,
    V41,
}

/// Binary number layout of a 4.1 binary file.
#[derive(Clone, Copy)]
struct Binary {
    little: bool,
    size_t: usize,
}

struct Reader<'a> {
    s: Scanner<'a>,
    version: Version,
    binary: Option<Binary>,
    nodes: Vec<Vec3>,
    tag_to_index: HashMap<u64, usize>,
    cells: Cells,
    element_count: usize,
    saw_nodes: bool,
    /// (dimension, physical tag) → name.
    physical_names: HashMap<(i64, i64), String>,
    /// 4.1: (dimension, entity tag) → its physical tags.
    entity_groups: HashMap<(i64, i64), Vec<i64>>,
    /// The (dimension, physical tag)s of the elements being read.
    current: Vec<(i64, i64)>,
    group_nodes: BTreeMap<(i64, i64), Vec<usize>>,
    node_data: Vec<TaggedData>,
    element_data: Vec<TaggedData>,
}

/// A `$NodeData` / `$ElementData` view: values by node or element tag.
struct TaggedData {
    name: String,
    components: usize,
    tags: Vec<u64>,
    values: Vec<f64>,
}

/// Parses the bytes of a `.msh` file; `path` is used in errors.
pub fn parse_gmsh(data: &[u8], path: &Path) -> Result<Mesh, MeshError> {
    parse_gmsh_groups(data, path).map(|(m, _)| m)
}

/// [`parse_gmsh`] with the file's physical groups: each named by
/// `$PhysicalNames`, or by its tag when it has no name.
pub fn parse_gmsh_groups(data: &[u8], path: &Path) -> Result<(Mesh, Vec<NodeGroup>), MeshError> {
    parse_gmsh_file(data, path).map(|f| (f.mesh, f.groups))
}

/// [`parse_gmsh_groups`] with the file's `$NodeData` (per node) and
/// `$ElementData` (per element of the mesh read) arrays.
pub fn parse_gmsh_file(data: &[u8], path: &Path) -> Result<MeshFile, MeshError> {
    let mut s = Scanner::new(data, path);
    let (first, at) = s
        .nonblank_line()
        .ok_or_else(|| MeshError::parse(path, "empty file (expected $MeshFormat)"))?;
    if first != "$MeshFormat" {
        return Err(s.err_at(at, format!("expected $MeshFormat, found '{first}'")));
    }
    let (version, binary) = mesh_format(&mut s)?;
    let mut r = Reader::new(s, version, binary);
    r.expect_end("MeshFormat")?;
    while let Some((line, at)) = r.s.nonblank_line() {
        let Some(name) = line.strip_prefix('$') else {
            return Err(r.s.err_at(
                at,
                format!("expected a section header ($Name), found '{line}'"),
            ));
        };
        r.section(name, at)?;
    }
    r.finish(path)
}

/// `$MeshFormat`'s line: the version, and for a binary file its byte
/// order (read from the marker that follows) and size_t.
fn mesh_format(s: &mut Scanner) -> Result<(Version, Option<Binary>), MeshError> {
    let data_len = s.data.len();
    let (fmt, at) = s
        .nonblank_line()
        .ok_or_else(|| s.err_at(data_len, "unexpected end of file in $MeshFormat"))?;
    let parts: Vec<&str> = fmt.split_whitespace().collect();
    if parts.len() < 3 {
        return Err(s.err_at(
            at,
            format!("expected 'version file-type data-size', found '{fmt}'"),
        ));
    }
    let version = match parts[0] {
        "4.1" => Version::V41,
        "2" | "2.0" | "2.1" | "2.2" => Version::V2,
        v => {
            return Err(s.err_at(
                at,
                format!("unsupported Gmsh format version {v} (supported: 4.1, 2.2); re-save with Gmsh as 4.1 or 2.2"),
            ))
        }
    };
    let binary = match parts[1] {
        "0" => None,
        "1" => {
            if version == Version::V2 {
                return Err(s.err_at(
                    at,
                    "binary Gmsh 2.x files are not supported (save as ASCII 2.2, or 4.1)",
                ));
            }
            let size_t: usize = match parts[2] {
                "8" => 8,
                "4" => 4,
                d => {
                    return Err(s.err_at(at, format!("unsupported data-size {d} (expected 8 or 4)")))
                }
            };
            let one = s.bytes(4, "the binary endianness marker")?;
            let little = match [one[0], one[1], one[2], one[3]] {
                [1, 0, 0, 0] => true,
                [0, 0, 0, 1] => false,
                _ => {
                    return Err(s.err_byte(
                        s.pos - 4,
                        "bad binary endianness marker (expected the integer 1)",
                    ))
                }
            };
            Some(Binary { little, size_t })
        }
        t => {
            return Err(s.err_at(
                at,
                format!("bad file-type '{t}' in $MeshFormat (expected 0 or 1)"),
            ))
        }
    };
    Ok((version, binary))
}

impl<'a> Reader<'a> {
    fn new(s: Scanner<'a>, version: Version, binary: Option<Binary>) -> Self {
        Reader {
            s,
            version,
            binary,
            nodes: Vec::new(),
            tag_to_index: HashMap::new(),
            cells: Cells::default(),
            element_count: 0,
            saw_nodes: false,
            physical_names: HashMap::new(),
            entity_groups: HashMap::new(),
            current: Vec::new(),
            group_nodes: BTreeMap::new(),
            node_data: Vec::new(),
            element_data: Vec::new(),
        }
    }

    /// One `$Name` … `$EndName` section, `at` its header's position.
    fn section(&mut self, name: &str, at: usize) -> Result<(), MeshError> {
        let r = self;
        match name {
            "Nodes" => {
                match r.version {
                    Version::V2 => r.nodes_v2()?,
                    Version::V41 => r.nodes_v41()?,
                }
                r.saw_nodes = true;
                r.expect_end("Nodes")?;
            }
            "Elements" => {
                if !r.saw_nodes {
                    return Err(r.s.err_at(at, "$Elements before $Nodes"));
                }
                match r.version {
                    Version::V2 => r.elements_v2()?,
                    Version::V41 => r.elements_v41()?,
                }
                r.expect_end("Elements")?;
            }
            "PhysicalNames" => {
                r.physical_names()?;
                r.expect_end("PhysicalNames")?;
            }
            "Entities" if r.version == Version::V41 => {
                r.entities()?;
                r.expect_end("Entities")?;
            }
            "NodeData" | "ElementData" => {
                let d = r.tagged_data(name)?;
                if name == "NodeData" {
                    r.node_data.push(d);
                } else {
                    r.element_data.push(d);
                }
                r.expect_end(name)?;
            }
            _ => r.skip_section(name, at)?,
        }
        Ok(())
    }

    /// The mesh, its named groups and its data arrays, from what the
    /// sections gathered.
    fn finish(self, path: &Path) -> Result<MeshFile, MeshError> {
        let Reader {
            nodes,
            cells,
            physical_names,
            group_nodes,
            tag_to_index,
            node_data,
            element_data,
            ..
        } = self;
        let groups = group_nodes
            .into_iter()
            .map(|((dim, tag), mut nodes)| {
                nodes.sort_unstable();
                nodes.dedup();
                NodeGroup {
                    name: physical_names
                        .get(&(dim, tag))
                        .cloned()
                        .unwrap_or_else(|| tag.to_string()),
                    dim: dim as u8,
                    nodes,
                }
            })
            .collect();
        let n_nodes = nodes.len();
        let (mesh, origins) = cells.finish_with_cells(path, nodes)?;
        let point_data = node_data
            .into_iter()
            .map(|d| d.on_nodes(&tag_to_index, n_nodes, path))
            .collect::<Result<_, _>>()?;
        let cell_data = element_data
            .into_iter()
            .map(|d| {
                let row: HashMap<u64, usize> =
                    d.tags.iter().enumerate().map(|(i, &t)| (t, i)).collect();
                d.array()
                    .on_elements(&origins, |tag| row.get(&tag).copied())
            })
            .collect();
        Ok(MeshFile {
            mesh,
            groups,
            arrays: FileArrays {
                point_data,
                cell_data,
                unreadable: None,
            },
        })
    }
}

impl TaggedData {
    fn array(&self) -> DataArray {
        DataArray {
            name: self.name.clone(),
            components: self.components,
            values: self.values.clone(),
        }
    }

    /// The values on the mesh's nodes, NaN at a node the view leaves out.
    fn on_nodes(
        self,
        index: &HashMap<u64, usize>,
        n: usize,
        path: &Path,
    ) -> Result<DataArray, MeshError> {
        let k = self.components;
        let mut values = vec![f64::NAN; n * k];
        for (row, tag) in self.tags.iter().enumerate() {
            let Some(&i) = index.get(tag) else {
                return Err(MeshError::parse(
                    path,
                    format!(
                        "$NodeData '{}': node tag {tag} is not defined in $Nodes",
                        self.name
                    ),
                ));
            };
            values[i * k..(i + 1) * k].copy_from_slice(&self.values[row * k..(row + 1) * k]);
        }
        Ok(DataArray {
            name: self.name,
            components: k,
            values,
        })
    }
}

impl<'a> Reader<'a> {
    fn loc_err(&self, pos: usize, msg: impl std::fmt::Display) -> MeshError {
        if self.binary.is_some() {
            self.s.err_byte(pos, msg)
        } else {
            self.s.err_at(pos, msg)
        }
    }

    fn expect_end(&mut self, name: &str) -> Result<(), MeshError> {
        let want = format!("$End{name}");
        match self.s.nonblank_line() {
            Some((l, _)) if l == want => Ok(()),
            Some((l, at)) => Err(self.loc_err(at, format!("expected {want}, found '{l}'"))),
            None => Err(self.loc_err(
                self.s.data.len(),
                format!("unexpected end of file: missing {want}"),
            )),
        }
    }

    fn skip_section(&mut self, name: &str, at: usize) -> Result<(), MeshError> {
        let want = format!("$End{name}");
        if self.binary.is_some() {
            // Binary sections cannot be read line by line: look for the end marker.
            let hay = &self.s.data[self.s.pos..];
            match hay.windows(want.len()).position(|w| w == want.as_bytes()) {
                Some(i) => {
                    self.s.pos += i + want.len();
                    Ok(())
                }
                None => Err(self.loc_err(at, format!("section ${name} has no {want}"))),
            }
        } else {
            while let Some((l, _)) = self.s.line() {
                if l.trim() == want {
                    return Ok(());
                }
            }
            Err(self.loc_err(at, format!("section ${name} has no {want}")))
        }
    }

    fn add_node(&mut self, tag: u64, p: Vec3, pos: usize) -> Result<(), MeshError> {
        let idx = self.nodes.len();
        if self.tag_to_index.insert(tag, idx).is_some() {
            return Err(self.loc_err(pos, format!("node tag {tag} is defined twice")));
        }
        self.nodes.push(p);
        Ok(())
    }

    fn node_index(&self, tag: u64, element: usize, pos: usize) -> Result<usize, MeshError> {
        self.tag_to_index.get(&tag).copied().ok_or_else(|| {
            self.loc_err(
                pos,
                format!(
                    "element {element} refers to node tag {tag}, which is not defined in $Nodes ({} nodes)",
                    self.nodes.len()
                ),
            )
        })
    }

    // ---- numbers, ASCII or binary ----

    fn raw<const N: usize>(&mut self, what: &str) -> Result<[u8; N], MeshError> {
        let b = self.s.bytes(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(b);
        if let Some(bin) = self.binary {
            if !bin.little {
                a.reverse();
            }
        }
        Ok(a)
    }

    fn int(&mut self, what: &str) -> Result<i64, MeshError> {
        match self.binary {
            None => self.s.parse(what),
            Some(_) => Ok(i32::from_le_bytes(self.raw::<4>(what)?) as i64),
        }
    }

    fn size(&mut self, what: &str) -> Result<u64, MeshError> {
        match self.binary {
            None => self.s.parse(what),
            Some(b) if b.size_t == 4 => Ok(u32::from_le_bytes(self.raw::<4>(what)?) as u64),
            Some(_) => Ok(u64::from_le_bytes(self.raw::<8>(what)?)),
        }
    }

    fn double(&mut self, what: &str) -> Result<f64, MeshError> {
        match self.binary {
            None => self.s.parse(what),
            Some(_) => Ok(f64::from_le_bytes(self.raw::<8>(what)?)),
        }
    }

    fn count(&mut self, what: &str) -> Result<usize, MeshError> {
        let pos = self.s.pos;
        let n = self.size(what)?;
        usize::try_from(n).map_err(|_| self.loc_err(pos, format!("{what} {n} is too large")))
    }

    // ---- physical groups ----

    /// `$PhysicalNames`: a count, then `dim tag "name"` per line (ASCII in
    /// binary files too).
    fn physical_names(&mut self) -> Result<(), MeshError> {
        let Some((line, at)) = self.s.nonblank_line() else {
            return Err(self.loc_err(
                self.s.data.len(),
                "unexpected end of file in $PhysicalNames",
            ));
        };
        let n: usize = line.trim().parse().map_err(|_| {
            self.loc_err(
                at,
                format!("expected the number of physical names, found '{line}'"),
            )
        })?;
        for _ in 0..n {
            let Some((line, at)) = self.s.nonblank_line() else {
                return Err(self.loc_err(
                    self.s.data.len(),
                    "unexpected end of file in $PhysicalNames",
                ));
            };
            let bad = || format!("expected 'dimension tag \"name\"', found '{line}'");
            let mut parts = line.splitn(3, char::is_whitespace);
            let dim: i64 = parts
                .next()
                .and_then(|t| t.parse().ok())
                .ok_or_else(|| self.loc_err(at, bad()))?;
            let tag: i64 = parts
                .next()
                .and_then(|t| t.parse().ok())
                .ok_or_else(|| self.loc_err(at, bad()))?;
            let name = parts
                .next()
                .map(|t| t.trim())
                .and_then(|t| t.strip_prefix('"'))
                .and_then(|t| t.strip_suffix('"'))
                .ok_or_else(|| self.loc_err(at, bad()))?;
            self.physical_names.insert((dim, tag), name.to_string());
        }
        Ok(())
    }

    /// 4.1 `$Entities`: which physical tags each point, curve, surface and
    /// volume carries (bounding boxes and bounding entities are skipped).
    fn entities(&mut self) -> Result<(), MeshError> {
        let mut counts = [0usize; 4];
        for (d, c) in counts.iter_mut().enumerate() {
            *c = self.count(&format!("the number of entities of dimension {d}"))?;
        }
        for (dim, &n) in counts.iter().enumerate() {
            for _ in 0..n {
                let tag = self.int(&format!("an entity tag of dimension {dim}"))?;
                let coordinates = if dim == 0 { 3 } else { 6 };
                for _ in 0..coordinates {
                    self.double("an entity's bounding box")?;
                }
                let np = self.count("the number of physical tags")?;
                let mut phys = Vec::with_capacity(np.min(64));
                for _ in 0..np {
                    phys.push(self.int("a physical tag")?);
                }
                if dim > 0 {
                    let nb = self.count("the number of bounding entities")?;
                    for _ in 0..nb {
                        self.int("a bounding entity's tag")?;
                    }
                }
                if !phys.is_empty() {
                    self.entity_groups.insert((dim as i64, tag), phys);
                }
            }
        }
        Ok(())
    }

    // ---- format 2.x ----

    fn nodes_v2(&mut self) -> Result<(), MeshError> {
        let n = self.count("the number of nodes")?;
        self.nodes.reserve(capacity(n, self.s.data.len() / 8));
        for i in 0..n {
            self.s.skip_ws();
            let pos = self.s.pos;
            let tag: u64 = self.s.parse(&format!("the tag of node {i}"))?;
            let x = self.s.parse("an x coordinate")?;
            let y = self.s.parse("a y coordinate")?;
            let z = self.s.parse("a z coordinate")?;
            self.add_node(tag, Vec3::new(x, y, z), pos)?;
        }
        Ok(())
    }

    fn elements_v2(&mut self) -> Result<(), MeshError> {
        let n = self.count("the number of elements")?;
        // The count line has been read by token; finish it.
        self.s.line();
        for e in 0..n {
            let Some((line, at)) = self.s.nonblank_line() else {
                return Err(self.s.err_at(
                    self.s.data.len(),
                    format!("unexpected end of file: $Elements announces {n} elements, found {e}"),
                ));
            };
            let nums: Vec<u64> = line
                .split_whitespace()
                .map(|t| t.parse::<u64>())
                .collect::<Result<_, _>>()
                .map_err(|_| {
                    self.s.err_at(
                        at,
                        format!("element {e}: expected non-negative integers, found '{line}'"),
                    )
                })?;
            if nums.len() < 3 {
                return Err(self.s.err_at(
                    at,
                    format!("element {e}: expected 'tag type ntags tags… nodes…', found '{line}'"),
                ));
            }
            let (etype, ntags) = (nums[1], nums[2] as usize);
            let first_node = 3usize.saturating_add(ntags);
            let node_tags = nums.get(first_node..).unwrap_or(&[]);
            // The first tag is the physical group (0: none).
            self.current.clear();
            if let (Some(&phys), Some(dim)) = (nums.get(3).filter(|_| ntags > 0), gmsh_dim(etype)) {
                if phys > 0 {
                    self.current.push((dim, phys as i64));
                }
            }
            self.cells.cell = nums[0];
            self.element(e, etype, node_tags, at)?;
        }
        self.element_count += n;
        Ok(())
    }

    /// Stores element number `e` of Gmsh type `etype` with node tags `tags`.
    fn element(&mut self, e: usize, etype: u64, tags: &[u64], pos: usize) -> Result<(), MeshError> {
        if !self.current.is_empty() {
            let mut idx = Vec::with_capacity(tags.len());
            for &t in tags {
                idx.push(self.node_index(t, e, pos)?);
            }
            for g in &self.current {
                self.group_nodes.entry(*g).or_default().extend(&idx);
            }
        }
        let want = match etype {
            4 => 4,
            2 => 3,
            11 => 10,
            _ => {
                self.cells.ignore(gmsh_type_name(etype));
                return Ok(());
            }
        };
        if tags.len() != want {
            return Err(self.loc_err(
                pos,
                format!(
                    "element {e} (type {etype}, {}) has {} node tags, expected {want}",
                    gmsh_type_name(etype),
                    tags.len()
                ),
            ));
        }
        let mut idx = [0usize; 10];
        for (k, &t) in tags.iter().enumerate() {
            idx[k] = self.node_index(t, e, pos)?;
        }
        if want == 10 {
            // Gmsh lists edge 23 before edge 13; the mesh keeps VTK's order.
            idx.swap(8, 9);
            self.cells.push_tet10(idx);
        } else if want == 4 {
            let idx = [idx[0], idx[1], idx[2], idx[3]];
            self.cells.push_tet(idx);
        } else {
            self.cells.push_tri([idx[0], idx[1], idx[2]]);
        }
        Ok(())
    }

    // ---- post-processing data ----

    /// A `$NodeData` / `$ElementData` section after its header line: string
    /// tags (the first is the view's name), real tags, integer tags (time
    /// step, components, count), then `tag value…` per entity; binary
    /// after the ASCII tags in a binary file.
    fn tagged_data(&mut self, section: &str) -> Result<TaggedData, MeshError> {
        let at = self.s.pos;
        let n_strings: usize = self
            .s
            .parse(&format!("${section}: the number of string tags"))?;
        self.s.line();
        let mut name = String::new();
        for k in 0..n_strings {
            let (l, _) = self.s.line().ok_or_else(|| {
                self.loc_err(
                    self.s.data.len(),
                    format!("unexpected end of file in ${section}"),
                )
            })?;
            if k == 0 {
                name = l.trim().trim_matches('"').to_string();
            }
        }
        let n_reals: usize = self
            .s
            .parse(&format!("${section}: the number of real tags"))?;
        for _ in 0..n_reals {
            self.s.parse::<f64>(&format!("${section}: a real tag"))?;
        }
        let n_ints: usize = self
            .s
            .parse(&format!("${section}: the number of integer tags"))?;
        let mut ints = Vec::with_capacity(n_ints.min(8));
        for _ in 0..n_ints {
            ints.push(
                self.s
                    .parse::<i64>(&format!("${section}: an integer tag"))?,
            );
        }
        let (Some(&components), Some(&count)) = (ints.get(1), ints.get(2)) else {
            return Err(self.loc_err(
                at,
                format!("${section} '{name}': {n_ints} integer tags, expected at least 3 (time step, components, count)"),
            ));
        };
        let (Ok(components @ 1..), Ok(count)) =
            (usize::try_from(components), usize::try_from(count))
        else {
            return Err(self.loc_err(
                at,
                format!(
                    "${section} '{name}': bad component count {components} or entity count {count}"
                ),
            ));
        };
        if self.binary.is_some() {
            // The ASCII tags end with their line; the binary entries follow.
            self.s.line();
        }
        let mut tags = Vec::with_capacity(capacity(count, self.s.data.len() / 8));
        let mut values = Vec::with_capacity(capacity(count * components, self.s.data.len() / 8));
        for _ in 0..count {
            // `int` in binary files, 4.1 included (the format's spec and
            // meshio agree), unlike the `size_t` tags of $Nodes.
            let at = self.s.pos;
            let tag = self.int(&format!("${section} '{name}': an entity tag"))?;
            let tag = u64::try_from(tag).map_err(|_| {
                self.loc_err(at, format!("${section} '{name}': bad entity tag {tag}"))
            })?;
            tags.push(tag);
            for _ in 0..components {
                values.push(self.double(&format!("${section} '{name}': a value"))?);
            }
        }
        Ok(TaggedData {
            name,
            components,
            tags,
            values,
        })
    }

    // ---- format 4.1 ----

    fn nodes_v41(&mut self) -> Result<(), MeshError> {
        let blocks = self.count("the number of node blocks")?;
        let total = self.count("the number of nodes")?;
        self.size("the minimum node tag")?;
        self.size("the maximum node tag")?;
        self.nodes.reserve(capacity(total, self.s.data.len() / 8));
        for b in 0..blocks {
            let pos = self.s.pos;
            let dim = self.int(&format!("the entity dimension of node block {b}"))?;
            self.int("the entity tag")?;
            let parametric = self.int("the parametric flag")?;
            let n = self.count("the number of nodes in the block")?;
            let extra = match (parametric, dim) {
                (0, _) => 0,
                (1, d @ 0..=3) => d as usize,
                _ => {
                    return Err(self.loc_err(
                        pos,
                        format!("node block {b}: bad parametric flag {parametric} or entity dimension {dim}"),
                    ))
                }
            };
            let mut tags = Vec::with_capacity(capacity(n, self.s.data.len()));
            for _ in 0..n {
                tags.push((self.size("a node tag")?, self.s.pos));
            }
            for (tag, tag_pos) in tags {
                let x = self.double("an x coordinate")?;
                let y = self.double("a y coordinate")?;
                let z = self.double("a z coordinate")?;
                for _ in 0..extra {
                    self.double("a parametric coordinate")?;
                }
                self.add_node(tag, Vec3::new(x, y, z), tag_pos)?;
            }
        }
        if self.nodes.len() != total {
            return Err(self.loc_err(
                self.s.pos,
                format!(
                    "$Nodes announces {total} nodes but its blocks hold {}",
                    self.nodes.len()
                ),
            ));
        }
        Ok(())
    }

    fn elements_v41(&mut self) -> Result<(), MeshError> {
        let blocks = self.count("the number of element blocks")?;
        self.count("the number of elements")?;
        self.size("the minimum element tag")?;
        self.size("the maximum element tag")?;
        let mut e = self.element_count;
        for b in 0..blocks {
            let pos = self.s.pos;
            let dim = self.int(&format!("the entity dimension of element block {b}"))?;
            let entity = self.int("the entity tag")?;
            self.current = self
                .entity_groups
                .get(&(dim, entity))
                .map(|tags| tags.iter().map(|&t| (dim, t.abs())).collect())
                .unwrap_or_default();
            let etype = self.int("the element type")?;
            let n = self.count("the number of elements in the block")?;
            let etype = u64::try_from(etype).map_err(|_| {
                self.loc_err(pos, format!("element block {b}: bad element type {etype}"))
            })?;
            match self.binary {
                None => {
                    self.s.line();
                    for _ in 0..n {
                        let Some((line, at)) = self.s.nonblank_line() else {
                            return Err(self.s.err_at(
                                self.s.data.len(),
                                format!("unexpected end of file in element block {b}"),
                            ));
                        };
                        let nums: Vec<u64> = line
                            .split_whitespace()
                            .map(|t| t.parse::<u64>())
                            .collect::<Result<_, _>>()
                            .map_err(|_| {
                                self.s.err_at(
                                    at,
                                    format!(
                                        "element {e}: expected 'tag node-tags…', found '{line}'"
                                    ),
                                )
                            })?;
                        let tags = nums.get(1..).unwrap_or(&[]);
                        self.cells.cell = nums.first().copied().unwrap_or(0);
                        self.element(e, etype, tags, at)?;
                        e += 1;
                    }
                }
                Some(_) => {
                    let Some(per) = gmsh_nodes_per_element(etype) else {
                        return Err(self.loc_err(
                            pos,
                            format!("element block {b}: unknown element type {etype}, cannot skip it in a binary file"),
                        ));
                    };
                    let mut tags = Vec::with_capacity(per);
                    for _ in 0..n {
                        let at = self.s.pos;
                        self.cells.cell = self.size("an element tag")?;
                        tags.clear();
                        for _ in 0..per {
                            tags.push(self.size("an element's node tag")?);
                        }
                        self.element(e, etype, &tags, at)?;
                        e += 1;
                    }
                }
            }
        }
        self.element_count = e;
        Ok(())
    }
}

/// A name for a Gmsh element type, for messages.
fn gmsh_type_name(t: u64) -> &'static str {
    match t {
        1 => "2-node line",
        2 => "3-node triangle",
        3 => "4-node quadrangle",
        4 => "4-node tetrahedron",
        5 => "8-node hexahedron",
        6 => "6-node prism",
        7 => "5-node pyramid",
        8 => "3-node line",
        9 => "6-node triangle",
        10 => "9-node quadrangle",
        11 => "10-node tetrahedron",
        15 => "1-node point",
        _ => "other Gmsh element",
    }
}

/// The dimension of a Gmsh element type (what its physical tag is keyed by).
fn gmsh_dim(t: u64) -> Option<i64> {
    Some(match t {
        15 => 0,
        1 | 8 | 26 | 27 | 28 => 1,
        2 | 3 | 9 | 10 | 16 | 20..=25 => 2,
        4..=7 | 11..=14 | 17..=19 | 29..=31 => 3,
        _ => return None,
    })
}

/// Number of nodes of a Gmsh element type (for skipping binary blocks).
fn gmsh_nodes_per_element(t: u64) -> Option<usize> {
    Some(match t {
        1 => 2,
        2 => 3,
        3 => 4,
        4 => 4,
        5 => 8,
        6 => 6,
        7 => 5,
        8 => 3,
        9 => 6,
        10 => 9,
        11 => 10,
        12 => 27,
        13 => 18,
        14 => 14,
        15 => 1,
        16 => 8,
        17 => 20,
        18 => 15,
        19 => 13,
        20 => 9,
        21 => 10,
        22 => 12,
        23 => 15,
        24 => 15,
        25 => 21,
        26 => 4,
        27 => 5,
        28 => 6,
        29 => 20,
        30 => 35,
        31 => 56,
        _ => return None,
    })
}
