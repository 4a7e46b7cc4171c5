//! The engine reads no file and no environment variable and writes
//! nothing (issue 32): the code of `vesselsim` and `vesselsim-core` (tests
//! apart) names none of the standard library's file, environment, console
//! or process calls; their dependencies are computation crates only; and
//! the clients' and the Python package's dependency trees hold no solver
//! (they read and write files through `vesselsim-io` over the engine's
//! data, `vesselsim-core`).

use crate::sources::{code, root, rust_files};
use std::process::Command;

/// What opening a file, reading the environment, printing or running a
/// process is written as.
const FORBIDDEN: [&str; 14] = [
    "std::fs",
    "fs::",
    "File::",
    "OpenOptions",
    "std::env",
    "env::var",
    "env!(",
    "println!",
    "eprintln!",
    "print!(",
    "io::stdout",
    "io::stderr",
    "std::process",
    "std::net",
];

#[test]
fn the_engine_and_its_data_crate_name_no_file_environment_or_console_call() {
    let mut found = Vec::new();
    for dir in ["server/src", "server/core/src"] {
        let mut files = Vec::new();
        rust_files(&root().join(dir), &mut files);
        assert!(files.len() > 10, "{dir}: only {} files found", files.len());
        for f in files {
            let c = code(&std::fs::read_to_string(&f).unwrap());
            for (n, line) in c.lines().enumerate() {
                for bad in FORBIDDEN.iter().filter(|b| line.contains(**b)) {
                    found.push(format!("{}:{}: {bad}: {}", f.display(), n + 1, line.trim()));
                }
            }
        }
    }
    assert!(found.is_empty(), "I/O in the engine:\n{}", found.join("\n"));
}

/// A manifest's `[dependencies]` names.
fn dependencies(manifest: &str) -> Vec<String> {
    let text = std::fs::read_to_string(root().join(manifest)).unwrap();
    let mut in_deps = false;
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.trim();
        if line.starts_with('[') {
            in_deps = line == "[dependencies]";
        } else if in_deps && !line.starts_with('#') && !line.is_empty() {
            let name = line.split(['=', '.']).next().unwrap().trim();
            out.push(name.to_string());
        }
    }
    out
}

#[test]
fn the_engine_depends_on_computation_crates_only() {
    // Linear algebra, the sparse solver, serialisation of scenes as data,
    // errors, logging, latency percentiles, hashing of a model's content.
    let allowed = [
        "vesselsim-core",
        "nalgebra",
        "faer",
        "serde",
        "serde_json",
        "toml",
        "thiserror",
        "tracing",
        "hdrhistogram",
        "sha2",
    ];
    for manifest in ["server/Cargo.toml", "server/core/Cargo.toml"] {
        let deps = dependencies(manifest);
        assert!(
            deps.contains(&"nalgebra".to_string()),
            "{manifest}: {deps:?}"
        );
        let extra: Vec<_> = deps
            .iter()
            .filter(|d| !allowed.contains(&d.as_str()))
            .collect();
        assert!(
            extra.is_empty(),
            "{manifest}: {extra:?} is not a computation crate; files and formats belong in vesselsim-io"
        );
    }
}

/// The crates in a package's normal dependency tree (`cargo tree`).
fn tree(args: &[&str]) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(root())
        .args(["tree", "--locked", "-e", "normal", "--prefix", "none"])
        .args(args)
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn the_clients_and_the_python_package_build_no_solver() {
    for args in [
        &["-p", "vesselsim-clients"][..],
        &["--manifest-path", "clients/python/Cargo.toml"][..],
    ] {
        let crates = tree(args);
        assert!(
            crates.iter().any(|c| c == "vesselsim-io"),
            "{args:?}: {crates:?}"
        );
        let solver: Vec<_> = crates
            .iter()
            .filter(|c| *c == "vesselsim-server" || c.starts_with("faer"))
            .collect();
        assert!(solver.is_empty(), "{args:?} builds the solver: {solver:?}");
    }
}
