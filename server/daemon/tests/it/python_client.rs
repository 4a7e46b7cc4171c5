//! The Python package (`clients/python`, PyO3 + maturin, installed by
//! `sh tests/install`) under pytest against this build's vesseld: numpy
//! frames over TCP and shared memory, a master pressing the wall, the
//! server's refusals, the context manager's clean-up, the example
//! script that plots the force, a guidewire pushed and turned with
//! its joints and drive effort read back, and the error estimate of a
//! reduced scene and of a full one (clients/python/tests).

use std::path::Path;
use std::process::Command;

#[test]
fn the_python_package_passes_its_pytest_suite_against_a_real_server() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let run = Command::new("python3")
        .args([
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "clients/python/tests",
        ])
        // From the root: the package's source folder must not shadow the
        // installed extension.
        .current_dir(&root)
        .env("VESSELD", env!("CARGO_BIN_EXE_vesseld"))
        .output()
        .expect("python3 runs");
    let out = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "pytest failed (install the package and pytest: sh tests/install):\n{out}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(out.contains("10 passed"), "{out}");
}
