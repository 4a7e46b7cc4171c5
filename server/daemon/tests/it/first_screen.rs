//! What a newcomer reads in the first seconds of `cargo run --release`
//! (issue 36): the console holds vesseld's own lines only (iceoryx2's
//! missing-config warning, in its own format, came first), and every
//! number in them is rounded for a person (`p99_us=474.86899999999997`
//! was the step statistics' before).

use crate::common;

use common::{unique_instance, Server};
use std::time::{Duration, Instant};

/// Significant digits of a number as written (`474.869` → 6, `475` → 3,
/// `1.23e-5` → 3, `0.00123` → 3, `1000` → 1).
fn significant_digits(text: &str) -> usize {
    let mantissa = text
        .trim_start_matches('-')
        .split(['e', 'E'])
        .next()
        .unwrap_or("");
    let has_point = mantissa.contains('.');
    let digits: String = mantissa.chars().filter(|c| c.is_ascii_digit()).collect();
    let digits = digits.trim_start_matches('0');
    let digits = if has_point {
        digits
    } else {
        digits.trim_end_matches('0')
    };
    digits.len().max(1)
}

#[test]
fn significant_digits_are_counted_as_written() {
    for (text, n) in [
        ("474.86899999999997", 17),
        ("475", 3),
        ("1000", 1),
        ("1.23e-5", 3),
        ("0.00123", 3),
        ("-2.5", 2),
    ] {
        assert_eq!(significant_digits(text), n, "{text}");
    }
}

#[test]
fn a_default_start_prints_vesselds_own_lines_with_rounded_numbers() {
    let dir = std::env::temp_dir().join(format!("vesselsim-first-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("stderr.log");
    // As `cargo run --release` starts it: shared memory on, default scene.
    let server = Server::start_logged(&["--instance", &unique_instance()], &log);
    let deadline = Instant::now() + Duration::from_secs(20);
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("step statistics")
    {
        assert!(Instant::now() < deadline, "no step statistics within 20 s");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(server.terminate().success());
    let text = std::fs::read_to_string(&log).unwrap();
    // Every console line is one of ours: a timestamp, a level, a target.
    for line in text.lines().filter(|l| !l.trim().is_empty()) {
        let ours = line.len() > 20
            && line.as_bytes()[4] == b'-'
            && line.as_bytes()[10] == b'T'
            && line.contains(" vesseld");
        assert!(
            ours,
            "a line that is not vesseld's on the console: {line:?}\n{text}"
        );
    }
    // The first statistics line, and every line up to the shutdown: no
    // number with a fraction of more than four significant digits.
    let first = text
        .lines()
        .find(|l| l.contains("step statistics"))
        .unwrap();
    for line in text.lines() {
        for (key, value) in line
            .split_whitespace()
            .filter_map(|w| w.split_once('='))
            .filter(|(_, v)| v.parse::<f64>().is_ok())
        {
            // Counters (ticks, steps, clients) are whole and exact.
            if [
                "tick", "steps", "overruns", "clients", "missed", "of", "nodes",
            ]
            .contains(&key)
            {
                assert!(value.parse::<u64>().is_ok(), "{key}={value} in {line:?}");
                continue;
            }
            // A whole number (12657 µs on a loaded machine) carries no
            // float noise; one with a fraction or an exponent is rounded.
            let whole = value.parse::<u64>().is_ok() && value.len() <= 7;
            assert!(
                whole || significant_digits(value) <= 4,
                "{key}={value}: more digits than a person reads, in {line:?}"
            );
        }
    }
    for key in ["p50_us=", "p99_us=", "max_us=", "cg="] {
        assert!(first.contains(key), "{key} missing from {first:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A client's first screen too: the Python package (the client library
/// underneath, as every tool's) connecting over shared memory prints no
/// line of iceoryx2's.
#[test]
fn a_shared_memory_client_prints_nothing_of_iceoryx2s() {
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    let script = format!(
        "import vesselsim\nc = vesselsim.connect('shm://{instance}', role='observer')\nprint('connected')\n"
    );
    let run = std::process::Command::new("python3")
        .args(["-c", &script])
        .output()
        .expect("python3 runs");
    let (out, err) = (
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr),
    );
    assert!(
        run.status.success() && out.contains("connected"),
        "{out}\n{err}"
    );
    assert!(
        !err.contains("[W]") && !err.contains("global_config") && !out.contains("[W]"),
        "iceoryx2 spoke on the client's console:\n{out}\n{err}"
    );
    assert!(server.terminate().success());
}
