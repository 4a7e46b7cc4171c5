//! `vesseld reduce --scene S`: the offline stage of a `[reduced]` scene
//! (the fine model's modes and static corrections, interpolated at the
//! coarse nodes), with a progress bar, kept in the on-disk cache keyed by
//! the scene's content; later builds of the scene (serve, run, sweep)
//! read it back. Prints what was built and where it is kept.

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::Path;
use std::process::ExitCode;

pub fn run(scene_path: &Path) -> Result<ExitCode> {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {percent:>3}% {msg}")
            .context("progress bar template")?
            .progress_chars("=> "),
    );
    let sim = vesselsim_io::load_scene_with_progress(scene_path, &mut |fraction, stage| {
        bar.set_position((fraction.clamp(0.0, 1.0) * 1000.0) as u64);
        bar.set_message(stage.to_string());
    });
    bar.finish_and_clear();
    let sim = sim?;
    anyhow::ensure!(
        sim.info.integrator == "modal-euler",
        "{}: no [reduced] section: nothing to build offline (expected a scene with [reduced] and [reduced.fine])",
        scene_path.display()
    );
    for w in &sim.info.warnings {
        println!("{w}");
    }
    Ok(ExitCode::SUCCESS)
}
