//! The renderer client against the real server over loopback TCP: it
//! writes the displacement stream as a `.vtu` series with a `.pvd` index
//! that our own reader (and ParaView) opens, and a PNG snapshot.

use crate::common;

use common::{Client, Server};
use vesselsim_clients::connection::Connection;
use vesselsim_clients::view::{record, ViewOptions};
use vesselsim_proto::messages::*;

#[test]
fn the_renderer_writes_a_series_paraview_can_open_and_a_snapshot() {
    let server = Server::start_with(&["--no-shm"]);
    // A master pushes the wall so the frames have something to show.
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    master.send(&Command::ServoCf(ServoCf {
        seq: 1,
        force_n: [0.05, 0.0, 0.0],
        target: ForceTarget::SurfacePoint([0.0036, 0.0, 0.015]),
    }));
    let dir = std::env::temp_dir().join(format!("vesselsim-view-{}", std::process::id()));
    let png = dir.join("last.png");
    let mut conn = Connection::connect(
        &format!("tcp://{}", server.addr),
        Role::Renderer,
        "test-view",
    )
    .unwrap();
    let report = record(
        &mut conn,
        &ViewOptions {
            out_dir: dir.clone(),
            visual: false,
            decimation: 50,
            duration_s: 5.0,
            max_frames: 8,
            png: Some(png.clone()),
        },
        |_| {},
    )
    .unwrap();
    assert_eq!(report.frames, 8);
    assert!(report.max_displacement_m > 1e-6, "{report:?}");
    assert!(report.faults.is_empty(), "{report:?}");
    // The index names every frame, and each frame reads back as a mesh
    // of the surface with its displacement array.
    let pvd = std::fs::read_to_string(&report.pvd).unwrap();
    let files: Vec<&str> = pvd
        .lines()
        .filter_map(|l| l.split("file=\"").nth(1))
        .map(|r| r.trim_end_matches("\"/>"))
        .collect();
    assert_eq!(files.len(), 8, "{pvd}");
    for f in &files {
        let path = dir.join(f);
        let mesh = vesselsim_io::mesh::read_mesh(&path).unwrap();
        assert_eq!(mesh.nodes().len(), report.vertices);
        assert_eq!(mesh.num_elements(), report.triangles);
        // Binary appended data follows the XML header: search the bytes.
        let raw = std::fs::read(&path).unwrap();
        let needle = b"Name=\"displacement\"";
        assert!(raw.windows(needle.len()).any(|w| w == needle));
    }
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_dir_all(&dir).ok();
    let status = server.terminate();
    assert!(status.success());
}

/// Issue 14: a renderer watching a server whose step diverged used to keep
/// writing frames of the frozen state without a word. It now reports every
/// FAULT with its reason (and `vessel-view` warns on stderr).
#[test]
fn the_renderer_reports_a_fault_of_the_server() {
    let server = Server::start_with(&["--no-shm"]);
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    let dir = std::env::temp_dir().join(format!("vesselsim-view-fault-{}", std::process::id()));
    let (url, out_dir) = (format!("tcp://{}", server.addr), dir.clone());
    let (watching, first_frame) = std::sync::mpsc::channel();
    let viewer = std::thread::spawn(move || {
        let mut conn = Connection::connect(&url, Role::Renderer, "test-view").unwrap();
        record(
            &mut conn,
            &ViewOptions {
                out_dir,
                visual: false,
                decimation: 50,
                duration_s: 2.0,
                max_frames: 1000,
                png: None,
            },
            |_| {
                let _ = watching.send(());
            },
        )
        .unwrap()
    });
    // Once the renderer is watching (it has written its first frame): a
    // force no wall survives, so every step is refused until the server
    // stops.
    first_frame
        .recv_timeout(std::time::Duration::from_secs(10))
        .expect("the renderer wrote no frame within 10 s");
    master.send(&Command::ServoCf(ServoCf {
        seq: 1,
        force_n: [99.0, 0.0, 0.0],
        target: ForceTarget::SurfacePoint([0.0036, 0.0, 0.015]),
    }));
    let report = viewer.join().unwrap();
    assert!(!report.faults.is_empty(), "{report:?}");
    assert!(
        report.faults.iter().any(|f| f.contains("rolled back")),
        "{report:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
    assert!(server.terminate().success());
}
