//! The browser viewer end to end: `vesseld serve --http` serves its page
//! and script, and a WebSocket whose frames decode by the documented
//! layout (server/daemon/src/http/frame.rs) into the surface where it is;
//! only the viewer's own pages open it, a token, when configured, keeps
//! it closed without it, and the master role always needs one. Then the
//! page itself in headless Chromium (tests/python/viewer_browser.py): the
//! vessel drawn, and redrawn when a tracked tool presses the wall.

use crate::common;

use common::{unique_instance, Server};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::Command;
use std::time::Duration;
use tungstenite::Message;

/// The address on the first of `lines` that holds `marker`.
pub(crate) fn address(lines: &[String], marker: &str) -> String {
    let line = lines
        .iter()
        .find(|l| l.contains(marker))
        .unwrap_or_else(|| panic!("vesseld did not print {marker:?}: {lines:?}"));
    line.split_whitespace()
        .find(|w| w.contains("127.0.0.1:"))
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string()
}

/// vesseld with the viewer on, the lines it printed up to the viewer's,
/// and the master page's token it printed (none when a token is
/// configured: then that is the master's).
fn serve(extra: &[&str]) -> (Server, Vec<String>, Option<String>) {
    let instance = unique_instance();
    let mut args = vec!["--instance", &instance, "--no-shm", "--http", "127.0.0.1:0"];
    args.extend_from_slice(extra);
    let mut server = Server::start_with(&args);
    let lines = server.lines_until("browser viewer", 4);
    let token = (!extra.contains(&"--token-file")).then(|| {
        let line = server.read_line();
        assert!(line.contains("master page"), "{line}");
        let url = line.split_whitespace().last().unwrap().to_string();
        assert!(
            url.starts_with("http://127.0.0.1:") && url.contains("/?role=master&token="),
            "{line}"
        );
        url.rsplit("token=").next().unwrap().to_string()
    });
    (server, lines, token)
}

type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

/// Opens the viewer's WebSocket (`/ws` then `query`) with this `Origin`
/// header, or none.
fn open_from(addr: &str, query: &str, origin: Option<&str>) -> tungstenite::Result<Ws> {
    use tungstenite::client::IntoClientRequest;
    let mut request = format!("ws://{addr}/ws{query}").into_client_request()?;
    if let Some(o) = origin {
        request.headers_mut().insert("Origin", o.parse().unwrap());
    }
    tungstenite::connect(request).map(|(ws, _)| ws)
}

/// Opens it as the viewer's own page does: from the viewer's origin.
fn open(addr: &str, query: &str) -> tungstenite::Result<Ws> {
    open_from(addr, query, Some(&format!("http://{addr}")))
}

/// The HTTP status a refused upgrade got.
fn refused_with(r: tungstenite::Result<Ws>) -> u16 {
    match r {
        Err(tungstenite::Error::Http(r)) => r.status().as_u16(),
        Err(e) => panic!("expected an HTTP refusal, got {e}"),
        Ok(_) => panic!("expected an HTTP refusal, the WebSocket opened"),
    }
}

fn http_get(addr: &str, path: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let code = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    (code, text)
}

struct Frame {
    tick: u64,
    state: u32,
    positions: Vec<[f32; 3]>,
}

/// A binary frame by the documented layout (little-endian, 168-byte header).
fn decode(b: &[u8]) -> Frame {
    assert_eq!(&b[0..4], b"VSF1", "magic");
    let n = u32::from_le_bytes(b[4..8].try_into().unwrap()) as usize;
    assert_eq!(b.len(), 168 + 12 * n, "length of a frame of {n} vertices");
    let f32_at = |i: usize| f32::from_le_bytes(b[i..i + 4].try_into().unwrap());
    Frame {
        tick: u64::from_le_bytes(b[8..16].try_into().unwrap()),
        state: u32::from_le_bytes(b[24..28].try_into().unwrap()),
        positions: (0..n)
            .map(|v| [0, 1, 2].map(|k| f32_at(168 + 12 * v + 4 * k)))
            .collect(),
    }
}

#[test]
fn the_page_and_a_stream_of_frames_that_decode() {
    let (server, lines, _) = serve(&[]);
    let addr = address(&lines, "browser viewer");
    let (code, page) = http_get(&addr, "/");
    assert_eq!(code, 200, "{page}");
    assert!(page.contains("<canvas id=\"scene\"") && page.contains("viewer.js"));
    let (code, js) = http_get(&addr, "/viewer.js");
    assert_eq!(code, 200);
    assert!(
        js.contains("VSF1"),
        "the script reads the frames it is sent"
    );

    let mut ws = open(&addr, "").unwrap();
    let scene: serde_json::Value = match ws.read().unwrap() {
        Message::Text(t) => serde_json::from_str(&t).unwrap(),
        other => panic!("expected the scene as text first, got {other:?}"),
    };
    assert_eq!(scene["type"], "scene");
    let n = scene["vertices"].as_u64().unwrap() as usize;
    let rest: Vec<f64> = serde_json::from_value(scene["rest_m"].clone()).unwrap();
    let tris: Vec<u32> = serde_json::from_value(scene["triangles"].clone()).unwrap();
    assert_eq!(rest.len(), 3 * n);
    assert!(tris.len().is_multiple_of(3) && !tris.is_empty());
    assert!(
        tris.iter().all(|&i| (i as usize) < n),
        "a triangle names a vertex it was not sent"
    );
    // The default tube's outer surface: every rest vertex within its radius.
    assert!(rest.chunks(3).all(|p| p[0].hypot(p[1]) <= 0.0036 + 1e-9));

    let mut frames = Vec::new();
    let mut states = Vec::new();
    while frames.len() < 6 {
        match ws.read().unwrap() {
            Message::Binary(b) => frames.push(decode(&b)),
            Message::Text(t) => states.push(serde_json::from_str::<serde_json::Value>(&t).unwrap()),
            _ => {}
        }
    }
    assert_eq!(
        states.first().map(|s| s["state"].clone()),
        Some("enabled".into())
    );
    for f in &frames {
        assert_eq!(f.positions.len(), n);
        assert_eq!(f.state, 1, "enabled");
        // Under 2 kPa the wall moves tens of µm: each vertex within 1 mm of
        // where it rests, and finite.
        for (p, r) in f.positions.iter().zip(rest.chunks(3)) {
            let d = (0..3)
                .map(|k| (p[k] as f64 - r[k]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(d.is_finite() && d < 1e-3, "a vertex {d} m from rest");
        }
    }
    // 30 frames a second from a 1 kHz loop: a frame every 33 ticks (a
    // viewer that was slow gets the newest, so gaps are whole multiples).
    for w in frames.windows(2).skip(1) {
        let gap = w[1].tick - w[0].tick;
        assert!(
            gap >= 33 && gap % 33 == 0,
            "ticks {} then {}",
            w[0].tick,
            w[1].tick
        );
    }
    let _ = ws.close(None);
    assert!(server.terminate().success());
}

/// Issue 31: the WebSocket never read `Origin`, so any page the operator
/// opened could watch the anatomy and, as `/?role=master`, take the tool
/// (and oust a TCP master under take-over). Now a foreign or missing
/// Origin gets 403 whatever it asks, and the master role needs a token
/// even when none is configured: the one vesseld drew and printed.
#[test]
fn only_the_viewers_own_pages_open_the_stream_and_only_with_a_token_the_tool() {
    let (server, lines, token) = serve(&[]);
    let addr = address(&lines, "browser viewer");
    let token = token.expect("no master page URL printed");
    let as_master = format!("?role=master&token={token}");
    for origin in [
        Some("http://evil.example"),
        Some("http://127.0.0.1:1"),
        None,
    ] {
        for query in ["", &as_master] {
            let r = open_from(&addr, query, origin);
            assert_eq!(refused_with(r), 403, "Origin {origin:?}, {query}");
        }
    }
    // The viewer's own page: an observer needs no token on loopback; the
    // master needs the printed one.
    let port = addr.rsplit(':').next().unwrap();
    let mut observer = open_from(&addr, "", Some(&format!("http://localhost:{port}"))).unwrap();
    assert!(matches!(observer.read().unwrap(), Message::Text(t) if t.contains("\"scene\"")));
    for query in [
        "?role=master",
        "?role=master&token=0123456789abcdef0123456789abcdef",
    ] {
        assert_eq!(refused_with(open(&addr, query)), 401, "{query}");
    }
    // None of the refused masters holds the tool: the printed token's does.
    let mut master = open(&addr, &as_master).unwrap();
    assert!(matches!(master.read().unwrap(), Message::Text(t) if t.contains("\"scene\"")));
    let _ = master.close(None);
    let _ = observer.close(None);
    assert!(server.terminate().success());
}

#[test]
fn with_a_token_the_stream_opens_only_with_it() {
    let dir = std::env::temp_dir().join(format!("vesselsim-http-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("token.txt");
    std::fs::write(&file, "browser-test-token-0123456789\n").unwrap();
    let (server, lines, drawn) = serve(&["--token-file", file.to_str().unwrap()]);
    assert_eq!(drawn, None, "a token was drawn although one is configured");
    let addr = address(&lines, "browser viewer");
    for query in [
        "",
        "?token=wrong-token-000000000",
        "?role=master",
        "?role=master&token=wrong-token-000000000",
    ] {
        assert_eq!(refused_with(open(&addr, query)), 401, "{query}");
    }
    let mut ws = open(&addr, "?token=browser-test-token-0123456789").unwrap();
    assert!(matches!(ws.read().unwrap(), Message::Text(t) if t.contains("\"scene\"")));
    let _ = ws.close(None);
    assert!(server.terminate().success());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn in_chromium_the_vessel_is_drawn_and_redrawn_when_the_tool_presses() {
    if !Path::new("/usr/bin/chromium").exists() {
        panic!("/usr/bin/chromium is missing: sh tests/install installs Debian's chromium");
    }
    let (server, lines, _) = serve(&["--igtl", "127.0.0.1:0"]);
    let http = address(&lines, "browser viewer");
    let igtl = address(&lines, "OpenIGTLink");
    let (host, port) = igtl.split_once(':').unwrap();
    let out_dir = std::env::temp_dir().join(format!("vesselsim-browser-{}", unique_instance()));
    std::fs::create_dir_all(&out_dir).unwrap();
    let run = Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/viewer_browser.py"))
        .arg(format!("http://{http}/"))
        .args([host, port])
        .arg(&out_dir)
        .output()
        .expect("python3 runs");
    assert!(
        run.status.success(),
        "the browser check failed (sh tests/install; screenshots in {}):\n{}\n{}",
        out_dir.display(),
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(server.terminate().success());
}

/// Issue 34: a reduced scene's page shows how far off the model is,
/// beside the force, once its fine model has checked it.
#[test]
fn in_chromium_a_reduced_scene_shows_its_error_estimate() {
    let (server, lines, _) = serve(&[
        "--scene",
        "../../config/scenes/tet_reduced_p2_468_tool.toml",
    ]);
    let http = address(&lines, "browser viewer");
    let run = Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/viewer_browser.py"))
        .args(["--estimate", &format!("http://{http}/")])
        .output()
        .expect("python3 runs");
    assert!(
        run.status.success(),
        "the browser check failed:\n{}\n{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(server.terminate().success());
}

#[test]
fn a_fault_reaches_the_viewer_with_its_reason_and_no_force() {
    // The recovery test's scene, which diverges and is caught.
    let dir = std::env::temp_dir().join(format!("vesselsim-http-fault-{}", unique_instance()));
    let scene = common::unstable_scene(&dir);
    let (server, lines, _) = serve(&["--scene", scene.to_str().unwrap()]);
    let addr = address(&lines, "browser viewer");
    let mut ws = open(&addr, "").unwrap();
    let mut reason = None;
    let mut fault_frames = 0;
    for _ in 0..2000 {
        match ws.read().unwrap() {
            Message::Text(t) => {
                let m: serde_json::Value = serde_json::from_str(&t).unwrap();
                if m["state"] == "fault" {
                    reason = m["reason"].as_str().map(str::to_string);
                }
            }
            Message::Binary(b) if reason.is_some() => {
                let f = decode(&b);
                if f.state == 3 {
                    let force = f64::from_le_bytes(b[32..40].try_into().unwrap()).abs()
                        + f64::from_le_bytes(b[40..48].try_into().unwrap()).abs()
                        + f64::from_le_bytes(b[48..56].try_into().unwrap()).abs();
                    assert_eq!(force, 0.0, "a force sent in FAULT");
                    // What is drawn is the last good state: finite.
                    assert!(f.positions.iter().flatten().all(|v| v.is_finite()));
                    fault_frames += 1;
                }
                if fault_frames >= 2 {
                    break;
                }
            }
            _ => {}
        }
    }
    let reason = reason.expect("no FAULT state message reached the viewer");
    assert!(!reason.is_empty(), "a FAULT without its reason");
    assert!(
        fault_frames >= 1,
        "no frame in FAULT after the state message"
    );
    let _ = ws.close(None);
    assert!(server.terminate().success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The next JSON text message that is an `error`, skipping frames.
fn next_error(ws: &mut Ws) -> serde_json::Value {
    for _ in 0..500 {
        if let Message::Text(t) = ws.read().unwrap() {
            let m: serde_json::Value = serde_json::from_str(&t).unwrap();
            if m["type"] == "error" {
                return m;
            }
        }
    }
    panic!("no error message within 500 messages");
}

#[test]
fn a_master_page_moves_the_tool_and_an_observer_page_may_not() {
    let (server, lines, token) = serve(&[]);
    let addr = address(&lines, "browser viewer");
    let as_master = format!("?role=master&token={}", token.unwrap());
    let cp = |p: [f64; 3]| {
        Message::Text(
            serde_json::json!({"type": "servo_cp", "position_m": p})
                .to_string()
                .into(),
        )
    };
    // An observer page's command is refused, with the command path's reason.
    let mut observer = open(&addr, "").unwrap();
    observer.send(cp([0.0, 0.0, 0.015])).unwrap();
    let e = next_error(&mut observer);
    assert_eq!(e["code"], "NotAllowed", "{e}");

    let mut master = open(&addr, &as_master).unwrap();
    // One master at a time (master_policy = "refuse").
    assert_eq!(
        refused_with(open(&addr, &as_master)),
        409,
        "a second master page"
    );
    master.send(cp([0.0, 0.001, 0.015])).unwrap();
    // The frames carry the pose the simulation applied.
    let mut seen = None;
    for _ in 0..500 {
        if let Message::Binary(b) = master.read().unwrap() {
            let flags = u32::from_le_bytes(b[28..32].try_into().unwrap());
            let y = f64::from_le_bytes(b[64..72].try_into().unwrap());
            if flags & 1 == 1 && y == 0.001 {
                seen = Some(y);
                break;
            }
        }
    }
    assert!(seen.is_some(), "the page's pose never reached the frames");
    master.send(cp([1.0, 0.0, 0.0])).unwrap();
    let e = next_error(&mut master);
    assert!(
        e["code"] == "InvalidCommand" && e["message"].as_str().unwrap().contains("workspace"),
        "{e}"
    );
    master
        .send(Message::Text("{\"type\":\"launch\"}".into()))
        .unwrap();
    let e = next_error(&mut master);
    assert!(
        e["code"] == "BadFrame" && e["message"].as_str().unwrap().contains("cannot read"),
        "{e}"
    );
    // A poke on the wall moves it; its release lets it come back.
    let latest = |ws: &mut Ws, frames: usize| {
        let mut last = None;
        let mut n = 0;
        while n < frames {
            if let Message::Binary(b) = ws.read().unwrap() {
                last = Some(decode(&b));
                n += 1;
            }
        }
        last.unwrap()
    };
    let before = latest(&mut master, 3);
    let poke = serde_json::json!({"type": "servo_cf", "force_n": [0.2, 0.0, 0.0], "surface_point": [0.003, 0.0, 0.015]});
    master.send(Message::Text(poke.to_string().into())).unwrap();
    let pushed = latest(&mut master, 15);
    master
        .send(Message::Text("{\"type\":\"clear_forces\"}".into()))
        .unwrap();
    let released = latest(&mut master, 30);
    let moved = |a: &Frame, b: &Frame| {
        a.positions
            .iter()
            .zip(&b.positions)
            .map(|(p, q)| {
                (0..3)
                    .map(|k| (p[k] - q[k]) as f64)
                    .map(|d| d * d)
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max)
    };
    let dent = moved(&pushed, &before);
    // 0.2 N on a 0.6 mm wall of 0.5 MPa: tens of µm at least; 5 µm is
    // far above the frames' f32 rounding (~1e-10 m at 3 mm).
    assert!(dent > 5e-6, "the poke moved the wall by {dent} m");
    assert!(
        moved(&released, &before) < 0.5 * dent,
        "the wall did not come back once the force was cleared"
    );
    let _ = master.close(None);
    drop(master);
    // The tool is released with the page: the next master page is taken.
    let mut taken = false;
    for _ in 0..50 {
        if open(&addr, &as_master).is_ok() {
            taken = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        taken,
        "the master page's lease was not released when it closed"
    );
    assert!(server.terminate().success());
}

/// Issue 31: the viewer accepted 200 idle connections, kept 50 slowloris
/// ones open past 40 s (axum set no header timer), and buffered frames up
/// to tungstenite's 16 MiB before its 4 KiB message cap. Now connections
/// past `max_clients` are closed unserved, headers must arrive within
/// 5 s, and a frame over 4 KiB ends its WebSocket from its header.
#[test]
fn the_viewer_caps_connections_times_out_slow_headers_and_refuses_large_frames() {
    let dir = std::env::temp_dir().join(format!("vesselsim-http-limits-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("vesseld.toml");
    let seats = 4;
    std::fs::write(&config, format!("max_clients = {seats}\n")).unwrap();
    let (server, lines, _) = serve(&["--config", config.to_str().unwrap()]);
    let addr = address(&lines, "browser viewer");
    let opened = std::time::Instant::now();
    // Slowloris: a request line and part of the headers, never finished.
    let mut slow: Vec<TcpStream> = (0..seats)
        .map(|_| {
            let mut s = TcpStream::connect(&addr).unwrap();
            s.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n")
                .unwrap();
            s
        })
        .collect();
    let closed = |s: &mut TcpStream, within: Duration| -> bool {
        s.set_read_timeout(Some(within)).unwrap();
        let mut buf = [0u8; 256];
        match s.read(&mut buf) {
            Ok(0) => true,
            // Told why, then closed.
            Ok(n) => String::from_utf8_lossy(&buf[..n]).starts_with("HTTP/1.1 408"),
            Err(e) => !matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ),
        }
    };
    // One more than the seats: closed unserved, though its request is whole.
    let mut extra = TcpStream::connect(&addr).unwrap();
    let _ = extra.write_all(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
    assert!(
        closed(&mut extra, Duration::from_secs(3)),
        "a connection past max_clients was served"
    );
    // The slow ones are closed by the header timeout, not before it.
    for s in &mut slow {
        assert!(
            closed(s, Duration::from_secs(10)),
            "a slowloris connection still open"
        );
    }
    let after = opened.elapsed();
    assert!(
        after >= Duration::from_secs(4) && after < Duration::from_secs(12),
        "slow headers closed after {after:?}; expected the 5 s header timeout"
    );
    // The seats are free again; a frame over 4 KiB ends the WebSocket.
    let mut ws = open(&addr, "").unwrap();
    assert!(matches!(ws.read().unwrap(), Message::Text(t) if t.contains("\"scene\"")));
    ws.send(Message::Text("x".repeat(64 * 1024).into()))
        .unwrap();
    let mut ended = false;
    for _ in 0..10_000 {
        match ws.read() {
            Ok(Message::Close(_)) | Err(_) => {
                ended = true;
                break;
            }
            Ok(_) => {}
        }
    }
    assert!(ended, "a 64 KiB frame did not end the WebSocket");
    assert!(server.terminate().success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 31: a master page's lease is its heartbeat, as every master's
/// is. Before, its open WebSocket held the tool for as long as it lived,
/// so a frozen tab kept it. Now a page that pings (the viewer's page does,
/// every 250 ms) keeps the tool past the lease, and one that falls silent
/// loses it after `master_silence_s` with its socket still open.
#[test]
fn a_master_page_keeps_the_tool_by_its_heartbeat_and_loses_it_when_silent() {
    use crate::lease::{lease_config, second_master, SILENCE_S};
    let toml = lease_config("browser");
    let (server, lines, token) = serve(&["--config", toml.to_str().unwrap()]);
    let http = address(&lines, "browser viewer");
    let mut ws = open(&http, &format!("?role=master&token={}", token.unwrap())).unwrap();
    let ping = || Message::Text(r#"{"type":"ping"}"#.into());
    let (t0, mut pinged) = (std::time::Instant::now(), std::time::Instant::now());
    while t0.elapsed().as_secs_f64() < 2.0 * SILENCE_S {
        // Reading keeps the socket drained (frames come at display_hz).
        ws.read().unwrap();
        if pinged.elapsed() >= Duration::from_millis(100) {
            ws.send(ping()).unwrap();
            pinged = std::time::Instant::now();
        }
    }
    assert!(
        second_master(&server.addr).is_err_and(|e| e.contains("holds the tool")),
        "the page that kept its heartbeat lost the tool"
    );
    // Silent since its last ping (the loop may have ended up to 100 ms
    // after it).
    let silent = pinged;
    let _taken = loop {
        ws.read().unwrap();
        match second_master(&server.addr) {
            Ok(c) => break c,
            Err(e) if silent.elapsed() < Duration::from_secs(10) => {
                assert!(e.contains("holds the tool"), "{e}")
            }
            Err(e) => panic!("the silent page kept the tool: {e}"),
        }
    };
    let after = silent.elapsed().as_secs_f64();
    assert!(
        after > 0.95 * SILENCE_S,
        "released after {after:.2} s of silence; the lease is {SILENCE_S} s"
    );
    drop(ws);
    assert!(server.terminate().success());
}
