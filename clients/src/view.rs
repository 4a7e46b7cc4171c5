//! The renderer client's output: the subscribed displacement stream
//! written as a `.vtu` series (the deformed surface: rest positions,
//! triangles and point data `displacement`; ParaView's Warp By Vector shows
//! it deformed) indexed by a `.pvd` collection, and a PNG snapshot of the
//! deformed surface — an orthographic view, depth-buffered, shaded and
//! coloured by displacement magnitude — for a quick look without ParaView.

use crate::connection::{ClientError, Connection};
use crate::proto::messages::{
    Command, DisplacementStream, NodeSet, Output, SceneDescription, ServerState, Subscribe,
};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use vesselsim_core::Vec3;
use vesselsim_io::mesh::{write_pvd, write_vtu, CellsRef};

pub struct ViewOptions {
    pub out_dir: PathBuf,
    /// Stream the scene's visual model instead of the mechanical surface.
    pub visual: bool,
    /// Every `decimation`-th step.
    pub decimation: u32,
    pub duration_s: f64,
    /// Most frames to write.
    pub max_frames: usize,
    /// Also render the last frame to this PNG.
    pub png: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ViewReport {
    pub frames: usize,
    pub pvd: PathBuf,
    pub vertices: usize,
    pub triangles: usize,
    pub max_displacement_m: f64,
    pub dropped_frames: u64,
    /// Every FAULT the server reported while recording, with its reason:
    /// the frames after one show the last good state, not the physics.
    pub faults: Vec<String>,
}

/// The surface a renderer draws: positions at rest and triangles.
struct Surface {
    rest: Vec<Vec3>,
    tris: Vec<[usize; 3]>,
}

fn surface_of(desc: &SceneDescription, visual: bool) -> Result<Surface, String> {
    if visual {
        let v = desc
            .visual
            .as_ref()
            .ok_or("--visual: the scene has no [visual] model")?;
        return Ok(Surface {
            rest: v.rest_positions_m.iter().map(|p| Vec3::from(*p)).collect(),
            tris: v.triangles.iter().map(|t| t.map(|i| i as usize)).collect(),
        });
    }
    Ok(Surface {
        rest: desc
            .rest_positions_m
            .iter()
            .map(|p| Vec3::from(*p))
            .collect(),
        tris: desc
            .surface_triangles
            .iter()
            .map(|t| t.map(|i| i as usize))
            .collect(),
    })
}

/// Records frames from `conn` (TCP: the scene description comes from
/// `GetScene`) into `opts.out_dir`.
pub fn record(
    conn: &mut Connection,
    opts: &ViewOptions,
    mut progress: impl FnMut(usize),
) -> Result<ViewReport, String> {
    let e = |e: ClientError| e.to_string();
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|err| format!("{}: cannot create: {err}", opts.out_dir.display()))?;
    conn.send(&Command::GetScene).map_err(e)?;
    let desc = loop {
        match conn.recv_timeout(Duration::from_secs(5)).map_err(e)? {
            Some(Output::Scene(s)) => break s,
            Some(_) => continue,
            None => return Err("no scene description within 5 s (vessel-view needs tcp://)".into()),
        }
    };
    let surface = surface_of(&desc, opts.visual)?;
    conn.send(&Command::Subscribe(Subscribe {
        displacements: Some(DisplacementStream {
            decimation: opts.decimation.max(1),
            nodes: if opts.visual {
                NodeSet::Visual
            } else {
                NodeSet::All
            },
        }),
        contact: false,
        state: true,
        stats: false,
    }))
    .map_err(e)?;
    let start = Instant::now();
    let mut entries: Vec<(f64, PathBuf)> = Vec::new();
    let mut u = vec![Vec3::zeros(); surface.rest.len()];
    let mut report = ViewReport {
        frames: 0,
        pvd: opts.out_dir.join("series.pvd"),
        vertices: surface.rest.len(),
        triangles: surface.tris.len(),
        max_displacement_m: 0.0,
        dropped_frames: 0,
        faults: Vec::new(),
    };
    while start.elapsed().as_secs_f64() < opts.duration_s && report.frames < opts.max_frames {
        let Some(out) = conn.recv_timeout(Duration::from_millis(200)).map_err(e)? else {
            continue;
        };
        match out {
            Output::Displacements(f) => {
                report.dropped_frames += f.dropped_before;
                for (&i, d) in f.nodes.iter().zip(&f.displacements_m) {
                    if let Some(slot) = u.get_mut(i as usize) {
                        *slot = Vec3::new(d[0] as f64, d[1] as f64, d[2] as f64);
                    }
                }
                let name = format!("frame_{:08}.vtu", f.tick);
                let path = opts.out_dir.join(&name);
                write_vtu(
                    &path,
                    &surface.rest,
                    CellsRef::Tris(&surface.tris),
                    &[("displacement", &u)],
                )
                .map_err(|err| err.to_string())?;
                entries.push((f.sim_time_s, PathBuf::from(name)));
                report.frames += 1;
                for d in &u {
                    report.max_displacement_m = report.max_displacement_m.max(d.norm());
                }
                // Keep the index current so ParaView can reload mid-run.
                if report.frames % 10 == 1 {
                    write_index(&report.pvd, &entries)?;
                }
                progress(report.frames);
            }
            Output::State(st) if st.state == ServerState::Fault => {
                report
                    .faults
                    .push(format!("tick {}: {}", st.tick, st.reason));
            }
            Output::Error(err) => return Err(format!("server: {}", err.message)),
            Output::Bye => break,
            _ => {}
        }
    }
    write_index(&report.pvd, &entries)?;
    if let Some(png) = &opts.png {
        let deformed: Vec<Vec3> = surface.rest.iter().zip(&u).map(|(r, d)| r + d).collect();
        render_png(png, &deformed, &surface.tris, &u, 800, 600)?;
    }
    Ok(report)
}

fn write_index(pvd: &Path, entries: &[(f64, PathBuf)]) -> Result<(), String> {
    let refs: Vec<(f64, &Path)> = entries.iter().map(|(t, p)| (*t, p.as_path())).collect();
    write_pvd(pvd, &refs).map_err(|e| e.to_string())
}

/// Renders triangles at `points` seen along the bounding box's shortest
/// axis (orthographic, depth-buffered, Lambert-shaded, coloured from blue
/// at zero to red at the largest `|u|`) to a PNG.
pub fn render_png(
    path: &Path,
    points: &[Vec3],
    tris: &[[usize; 3]],
    u: &[Vec3],
    width: usize,
    height: usize,
) -> Result<(), String> {
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let ext = hi - lo;
    // View along the shortest extent; the longest runs across the image.
    let mut axes = [0usize, 1, 2];
    axes.sort_by(|&a, &b| ext[b].total_cmp(&ext[a]));
    let (ax, ay, az) = (axes[0], axes[1], axes[2]);
    let scale = 0.9 * (width as f64 / ext[ax].max(1e-12)).min(height as f64 / ext[ay].max(1e-12));
    let project = |p: &Vec3| {
        (
            (p[ax] - lo[ax]) * scale + 0.5 * (width as f64 - ext[ax] * scale),
            (hi[ay] - p[ay]) * scale + 0.5 * (height as f64 - ext[ay] * scale),
            p[az],
        )
    };
    let umax = u.iter().map(|d| d.norm()).fold(0.0, f64::max).max(1e-30);
    let mut depth = vec![f64::NEG_INFINITY; width * height];
    let mut rgb = vec![255u8; width * height * 3];
    let light = {
        let mut l = Vec3::zeros();
        l[az] = 1.0;
        l[ay] = 0.5;
        l.normalize()
    };
    for t in tris {
        let [a, b, c] = t.map(|i| points[i]);
        let n = (b - a).cross(&(c - a));
        if n.norm() == 0.0 {
            continue;
        }
        let shade = 0.35 + 0.65 * n.normalize().dot(&light).abs();
        let (pa, pb, pc) = (project(&a), project(&b), project(&c));
        let area = (pb.0 - pa.0) * (pc.1 - pa.1) - (pc.0 - pa.0) * (pb.1 - pa.1);
        if area.abs() < 1e-12 {
            continue;
        }
        let x0 = pa.0.min(pb.0).min(pc.0).floor().max(0.0) as usize;
        let x1 = (pa.0.max(pb.0).max(pc.0).ceil() as usize).min(width - 1);
        let y0 = pa.1.min(pb.1).min(pc.1).floor().max(0.0) as usize;
        let y1 = (pa.1.max(pb.1).max(pc.1).ceil() as usize).min(height - 1);
        let mag = (u[t[0]].norm() + u[t[1]].norm() + u[t[2]].norm()) / (3.0 * umax);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let w0 = ((pb.0 - px) * (pc.1 - py) - (pc.0 - px) * (pb.1 - py)) / area;
                let w1 = ((pc.0 - px) * (pa.1 - py) - (pa.0 - px) * (pc.1 - py)) / area;
                let w2 = 1.0 - w0 - w1;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                let z = w0 * pa.2 + w1 * pb.2 + w2 * pc.2;
                let k = y * width + x;
                if z <= depth[k] {
                    continue;
                }
                depth[k] = z;
                let (r, g, bl) = (mag, 0.25 * (1.0 - mag), 1.0 - mag);
                rgb[3 * k] = (255.0 * shade * (0.2 + 0.8 * r)) as u8;
                rgb[3 * k + 1] = (255.0 * shade * (0.2 + 0.8 * g)) as u8;
                rgb[3 * k + 2] = (255.0 * shade * (0.2 + 0.8 * bl)) as u8;
            }
        }
    }
    let file = std::fs::File::create(path)
        .map_err(|e| format!("{}: cannot create: {e}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc
        .write_header()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    w.write_image_data(&rgb)
        .map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_a_surface_into_a_png_that_decodes() {
        let m =
            vesselsim_core::mesh::generate::tube_tri(&vesselsim_core::mesh::generate::TubeSpec {
                inner_radius: 0.003,
                wall: 0.0006,
                length: 0.03,
                around: 16,
                along: 12,
                through: 1,
                bend_radius: None,
                order: 1,
            });
        let u: Vec<Vec3> = m
            .nodes
            .iter()
            .map(|p| Vec3::new(0.0, 0.0, p.z * 0.01))
            .collect();
        let path = std::env::temp_dir().join(format!("vesselsim-view-{}.png", std::process::id()));
        render_png(&path, &m.nodes, &m.tris, &u, 160, 120).unwrap();
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        std::fs::remove_file(&path).ok();
        assert_eq!((info.width, info.height), (160, 120));
        // The tube covers a good part of the picture (not all background).
        let drawn = buf.chunks(3).filter(|p| p != &[255, 255, 255]).count();
        assert!(drawn > 160 * 120 / 5, "{drawn} pixels drawn");
    }
}
