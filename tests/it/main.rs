//! End-to-end tests of the workspace as a user meets it (the shipped
//! scenes, a recorded trace replayed against its golden run, our output
//! read by VTK, the contact patch against scikit-fem, the rod against
//! PyElastica), one module per
//! behaviour, linked into one test binary.

mod engine_without_io;
mod module_graph;
mod patch_contact;
mod replay;
mod rod_pyelastica;
mod shipped_scenes;
mod sources;
mod vtk_reads_quadratic_output;
