//! What a page opened as the master (`/?role=master&token=…`) may send
//! over its WebSocket, as JSON text: `{"type": "servo_cp", "position_m":
//! [x, y, z], "orientation": [w, x, y, z]}`, `{"type": "servo_cf",
//! "force_n": [fx, fy, fz], "surface_point": [x, y, z]}` (a poke on the
//! drawn wall) and `{"type": "clear_forces"}`. Here they are only parsed
//! into the wire's [`Command`]; whether the page may send them and whether
//! the scene can take them is decided by the one command path.

use serde::Deserialize;
use vesselsim_proto::messages::{Command, ForceTarget, ServoCf, ServoCp};

#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum PageCommand {
    ServoCp {
        position_m: [f64; 3],
        #[serde(default = "identity")]
        orientation: [f64; 4],
    },
    ServoCf {
        force_n: [f64; 3],
        surface_point: [f64; 3],
    },
    ClearForces,
}

fn identity() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}

/// The command a page's text message asks for, numbered `seq`; an error
/// names what could not be read.
pub fn parse(text: &str, seq: u64, now_s: f64) -> Result<Command, String> {
    let cmd: PageCommand =
        serde_json::from_str(text).map_err(|e| format!("cannot read the page's command: {e}"))?;
    Ok(match cmd {
        PageCommand::ServoCp {
            position_m,
            orientation,
        } => Command::ServoCp(ServoCp {
            seq,
            client_time_s: now_s,
            position_m,
            orientation,
        }),
        PageCommand::ServoCf {
            force_n,
            surface_point,
        } => Command::ServoCf(ServoCf {
            seq,
            force_n,
            target: ForceTarget::SurfacePoint(surface_point),
        }),
        PageCommand::ClearForces => Command::ClearForces,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_page_commands_and_what_is_not_one() {
        let c = parse(r#"{"type":"servo_cp","position_m":[0,0,0.015]}"#, 7, 1.0).unwrap();
        assert!(
            matches!(c, Command::ServoCp(p) if p.seq == 7 && p.orientation == [1.0, 0.0, 0.0, 0.0])
        );
        let c = parse(
            r#"{"type":"servo_cf","force_n":[0,0,-0.1],"surface_point":[0.003,0,0.015]}"#,
            8,
            1.0,
        )
        .unwrap();
        assert!(
            matches!(c, Command::ServoCf(f) if matches!(f.target, ForceTarget::SurfacePoint(_)))
        );
        assert!(matches!(
            parse(r#"{"type":"clear_forces"}"#, 9, 1.0),
            Ok(Command::ClearForces)
        ));
        for bad in [
            r#"{"type":"reset"}"#,
            r#"{"type":"servo_cp","position_m":[0,0]}"#,
            r#"{"type":"servo_cp","position_m":[0,0,0],"speed":1}"#,
            "not json",
        ] {
            let e = parse(bad, 1, 1.0).unwrap_err();
            assert!(
                e.starts_with("cannot read the page's command"),
                "{bad}: {e}"
            );
        }
    }
}
