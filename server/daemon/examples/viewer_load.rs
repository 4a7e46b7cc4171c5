//! A load tool for issue 31's measurement: `N` browser viewers connected
//! to `vesseld serve --http` and reading every frame, beside one TCP
//! haptic client counting contact samples for `S` seconds; prints the
//! haptic samples received, the ticks the server skipped meanwhile (its
//! step statistics) and how many viewers it admitted, as JSON.
//! Loopback only, bounded in time.
//!
//! `cargo run -p vesselsim-daemon --example viewer_load -- 127.0.0.1:7878 127.0.0.1:8080 150 10`

use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use vesselsim_clients::connection::Connection;
use vesselsim_proto::messages::{Command, Output, Role, Subscribe};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [tcp, http, n, secs] = args.as_slice() else {
        return Err("usage: viewer_load TCP_ADDR HTTP_ADDR VIEWERS SECONDS".into());
    };
    for a in [tcp, http] {
        if !a.starts_with("127.0.0.1:") {
            return Err(format!(
                "{a}: a load test stays on loopback (127.0.0.1:PORT)"
            ));
        }
    }
    let n: usize = n.parse().map_err(|e| format!("VIEWERS {n}: {e}"))?;
    let secs: f64 = secs.parse().map_err(|e| format!("SECONDS {secs}: {e}"))?;
    let stop = Arc::new(AtomicBool::new(false));
    let (admitted, frames) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    let viewers: Vec<_> = (0..n)
        .map(|_| {
            let (stop, admitted, frames, http) =
                (stop.clone(), admitted.clone(), frames.clone(), http.clone());
            std::thread::spawn(move || watch(&http, &stop, &admitted, &frames))
        })
        .collect();
    // Let the viewers connect and the stream settle before counting.
    std::thread::sleep(Duration::from_secs(2));
    let url = format!("tcp://{tcp}");
    let mut haptic =
        Connection::connect(&url, Role::Haptic, "viewer-load-haptic").map_err(|e| e.to_string())?;
    haptic
        .send(&Command::Subscribe(Subscribe {
            displacements: None,
            contact: true,
            state: false,
            stats: true,
        }))
        .map_err(|e| e.to_string())?;
    let (mut samples, mut first, mut last) = (0u64, None, None);
    let started = Instant::now();
    while started.elapsed().as_secs_f64() < secs {
        match haptic.recv_timeout(Duration::from_millis(100)) {
            Ok(Some(Output::MeasuredCf(_))) => samples += 1,
            Ok(Some(Output::Stats(s))) => {
                first.get_or_insert((s.tick, s.overruns));
                last = Some((s.tick, s.overruns));
            }
            Ok(_) => {}
            Err(e) => return Err(e.to_string()),
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    for v in viewers {
        let _ = v.join();
    }
    let (ticks, skipped) = match (first, last) {
        (Some((t0, o0)), Some((t1, o1))) => (t1 - t0, o1 - o0),
        _ => (0, 0),
    };
    println!(
        "{}",
        serde_json::json!({
            "viewers_asked": n,
            "viewers_admitted": admitted.load(Ordering::Relaxed),
            "viewer_frames": frames.load(Ordering::Relaxed),
            "seconds": elapsed,
            "haptic_samples": samples,
            "haptic_samples_per_s": samples as f64 / elapsed,
            "ticks": ticks,
            "skipped_ticks": skipped,
            "skipped_percent": if ticks > 0 { 100.0 * skipped as f64 / (ticks + skipped) as f64 } else { 0.0 },
        })
    );
    Ok(())
}

/// One viewer: the WebSocket, as the viewer's own page opens it, read
/// until `stop`.
fn watch(http: &str, stop: &AtomicBool, admitted: &AtomicU64, frames: &AtomicU64) {
    let Ok(mut request) = format!("ws://{http}/ws").into_client_request() else {
        return;
    };
    if let Ok(origin) = format!("http://{http}").parse() {
        request.headers_mut().insert("Origin", origin);
    }
    let Ok((mut ws, _)) = tungstenite::connect(request) else {
        return;
    };
    admitted.fetch_add(1, Ordering::Relaxed);
    if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_ref() {
        let _ = TcpStream::set_read_timeout(s, Some(Duration::from_millis(200)));
    }
    while !stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(tungstenite::Message::Binary(_)) => {
                frames.fetch_add(1, Ordering::Relaxed);
            }
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return,
        }
    }
    let _ = ws.close(None);
}
