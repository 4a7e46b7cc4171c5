//! A scene from its file: the text read, the files it names read from the
//! scene's folder, its reduced model kept in the cache folder
//! ([`crate::cache`]).

use crate::cache::CacheDir;
use std::path::{Path, PathBuf};
use vesselsim::mesh::{MeshError, MeshFile};
use vesselsim::physics::reduced::store::ReducedStore;
use vesselsim::physics::schedule::Waveform;
use vesselsim::scene::{self, SceneError, SceneFiles};
use vesselsim::sim::Simulation;
use vesselsim::trace::ToolTrace;
use vesselsim::Real;

/// The files of a scene in the folder `dir` (relative names resolve
/// against it), and the cache folder its reduced model is kept in.
#[derive(Debug, Clone)]
pub struct SceneDir {
    pub dir: PathBuf,
    pub cache: CacheDir,
}

impl SceneDir {
    /// Files in `dir`; the cache where the environment says.
    pub fn new(dir: impl AsRef<Path>) -> Self {
        SceneDir {
            dir: dir.as_ref().to_path_buf(),
            cache: CacheDir::from_env(),
        }
    }

    /// The folder of the scene file `path`.
    pub fn of(path: &Path) -> Self {
        Self::new(path.parent().unwrap_or(Path::new(".")))
    }

    fn path(&self, file: &Path) -> PathBuf {
        self.dir.join(file)
    }
}

impl SceneFiles for SceneDir {
    fn name(&self, file: &Path) -> String {
        self.path(file).display().to_string()
    }
    fn mesh(&self, file: &Path) -> Result<MeshFile, MeshError> {
        crate::mesh::read_mesh_file(&self.path(file))
    }
    fn waveform(&self, file: &Path) -> Result<Waveform, String> {
        crate::waveform::read(&self.path(file)).map_err(|e| e.to_string())
    }
    fn trace(&self, file: &Path) -> Result<ToolTrace, String> {
        crate::trace::read(&self.path(file)).map_err(|e| e.to_string())
    }
    fn reduced(&self) -> &dyn ReducedStore {
        &self.cache
    }
}

/// Reads a scene file and builds it (relative mesh paths resolve against
/// the scene's folder).
pub fn load_scene(path: &Path) -> Result<Simulation, SceneError> {
    load_scene_with_progress(path, &mut |_, _| {})
}

/// Reads a scene file and builds it, telling `progress(fraction, stage)`
/// how an offline stage (a `[reduced]` model not yet cached) advances.
pub fn load_scene_with_progress(
    path: &Path,
    progress: &mut dyn FnMut(Real, &str),
) -> Result<Simulation, SceneError> {
    let (origin, cfg) = read_config(path)?;
    scene::build::build_config_with(&origin, &cfg, &SceneDir::of(path), progress)
}

/// A scene file's text, parsed, named by its path.
fn read_config(path: &Path) -> Result<(String, scene::SceneConfig), SceneError> {
    let text = std::fs::read_to_string(path).map_err(|cause| SceneError::Io {
        path: path.to_path_buf(),
        cause,
    })?;
    let origin = path.display().to_string();
    let cfg = scene::build::parse(&origin, &text)?;
    Ok((origin, cfg))
}

/// The fine model that checks a reduced scene's error as it runs
/// ([`vesselsim::estimate::FineShadow`]), built for the scene file at
/// `path` whose coarse mesh is `coarse`; none when the scene is not
/// reduced.
pub fn load_fine_shadow(
    path: &Path,
    coarse: &vesselsim::mesh::Mesh,
) -> Result<Option<vesselsim::estimate::FineShadow>, SceneError> {
    let (origin, cfg) = read_config(path)?;
    vesselsim::estimate::FineShadow::build(&origin, &cfg, &SceneDir::of(path), coarse)
}
