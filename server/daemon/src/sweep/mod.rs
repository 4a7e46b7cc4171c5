//! `vesseld sweep`: the speed–accuracy trade, measured. A grid of model ×
//! mesh resolution × solver × time step on four standard vessel problems,
//! each point's single-thread step rate and its error against a reference:
//!
//! - **pressure**: a thick tube (b = 2a, ten radii long, ends clamped) under
//!   1 kPa inside, 0.1 s after the load with strong damping; error: the
//!   inner wall's radial displacement at mid-length against Lamé's plane
//!   strain solution (analytic);
//! - **indent**: the reference tube pushed in at one spot of its outer
//!   wall by a bell-shaped traction (radius 1.2 mm, 33 kPa at its centre:
//!   50 mN on a flat wall); error: the RMS over the first 50 ms of the
//!   displacement history at the mid-wall point under the bell's centre
//!   against the reference run;
//! - **drag**: the tube as a cantilever (one end clamped) dragged sideways
//!   by a uniform shear traction of 0.1 N on its free rim's annulus — a
//!   large deflection with large rotation; error: the history of the mean
//!   displacement of eight mid-wall points on the free rim over 100 ms
//!   against the reference run;
//! - **felt**: the reference tube's lumen wall pressed 0.3 mm by a 1 mm
//!   catheter tip (2 N/mm penalty, a 0.5 mm contact patch) over 40 ms and
//!   held 10 ms; error: the RMS over the 50 ms of the force the tool feels
//!   against the reference run's, relative to its largest.
//!
//! Models: each engine model on linear tetrahedra; `-p2` the same on
//! quadratic ones (same cells); `fem-corotational-frozen(-p2)` the
//! corotational forces with the rest stiffness as the implicit matrix
//! (factored once: a linear model's step cost); `reduced-p2` the linear FEM of a P2 mesh
//! with twice the cells each way, reduced to 48 modes and its loads'
//! static shapes, shown on the grid mesh (`[reduced]`; its offline stage is
//! cached, not timed); `reduced-stvk-p2` the same fine mesh's St
//! Venant–Kirchhoff model projected exactly on 12 modes, the static
//! shapes and the modal derivatives of the lowest four and of the loads'
//! shapes (non-linear: large rotations).
//!
//! The reference is the mesh-converged model: corotational FEM on
//! quadratic tetrahedra on a finer mesh than any grid point's (30×20×2),
//! its exact tangent, CG to 1e-10, run at each point's own time step. A
//! point's `error` is against it: what the mesh and the model cost, at the
//! rate the point runs (the issue's "within 5 % of a mesh-converged model
//! at 1 kHz"). The time step's own cost is reported beside it:
//! `error_fine_dt` is against the same reference at dt = 0.25 ms, and the
//! report gives the reference's own distance between the two. Results: a
//! CSV, a Markdown table and one SVG plot per problem (error against step
//! rate, one series per model, the Pareto front of all points with each
//! point labelled, and the 1 kHz line).

mod curves;
mod problem;
mod report;
mod run;
mod scene;
#[cfg(test)]
mod tests;

pub use curves::{response_curves, scaling};
pub use problem::Family;
pub use report::{csv, markdown, plots, today};
pub use run::sweep;
