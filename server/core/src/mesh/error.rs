//! Errors and warnings about meshes, each naming the file (when there is
//! one), the element or node, and what is wrong.

use std::path::PathBuf;

/// Why a mesh could not be read or used.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    // The cause is in the message, not a `source()`: a chain printed
    // whole (`{:#}`) would say it twice.
    #[error("{path}: cannot read: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("{path}: unsupported mesh format '{extension}' (expected .msh, .vtk, .vtu, .vtp, .stl or .obj)")]
    UnsupportedFormat { path: PathBuf, extension: String },
    #[error("{origin}: {message}")]
    Invalid { origin: String, message: String },
}

impl MeshError {
    pub fn parse(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        MeshError::Parse {
            path: path.into(),
            message: message.into(),
        }
    }

    pub fn invalid(origin: impl Into<String>, message: impl Into<String>) -> Self {
        MeshError::Invalid {
            origin: origin.into(),
            message: message.into(),
        }
    }
}
