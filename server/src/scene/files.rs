//! What a scene takes besides its own text: the files it names (meshes,
//! waveforms, traces) and the store its reduced model is kept in, handed
//! to the builder. The engine opens no file itself: `vesselsim_io`'s
//! `SceneDir` reads them beside the scene and keeps reduced models in the
//! cache folder; [`NoFiles`] has none (a scene of generated meshes, built
//! from text alone).

use crate::mesh::{MeshError, MeshFile};
use crate::physics::reduced::store::{NoStore, ReducedStore};
use crate::physics::schedule::Waveform;
use crate::trace::ToolTrace;
use std::path::Path;

/// The files a scene names, as the scene names them (relative paths are
/// the provider's to resolve). Errors name the file as resolved.
pub trait SceneFiles {
    /// How `file` is named in notes and errors.
    fn name(&self, file: &Path) -> String;
    /// A mesh file with its named groups and data arrays.
    fn mesh(&self, file: &Path) -> Result<MeshFile, MeshError>;
    /// A load's waveform (`t, factor` samples).
    fn waveform(&self, file: &Path) -> Result<Waveform, String>;
    /// A recorded trajectory (a moving clamp's).
    fn trace(&self, file: &Path) -> Result<ToolTrace, String>;
    /// Where a reduced model is kept between builds.
    fn reduced(&self) -> &dyn ReducedStore;
}

/// No files and no store: a scene that names a file is refused with the
/// file named.
pub struct NoFiles;

impl NoFiles {
    const NO_FOLDER: &'static str =
        "this scene was given as text alone, with no folder to read files from";

    fn refuse(file: &Path) -> String {
        format!("{}: {}", file.display(), Self::NO_FOLDER)
    }
}

impl SceneFiles for NoFiles {
    fn name(&self, file: &Path) -> String {
        file.display().to_string()
    }
    fn mesh(&self, file: &Path) -> Result<MeshFile, MeshError> {
        // MeshError::Invalid names its origin, the file, already.
        Err(MeshError::invalid(
            file.display().to_string(),
            Self::NO_FOLDER,
        ))
    }
    fn waveform(&self, file: &Path) -> Result<Waveform, String> {
        Err(Self::refuse(file))
    }
    fn trace(&self, file: &Path) -> Result<ToolTrace, String> {
        Err(Self::refuse(file))
    }
    fn reduced(&self) -> &dyn ReducedStore {
        &NoStore
    }
}
