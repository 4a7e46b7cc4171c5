//! Commands as JSON text, for the clients that write JSON rather than the
//! wire's bincode: the browser's master page (`/?role=master`) and the
//! Zenoh bridge's `command` key. One object per command, named by `type`:
//!
//! - `{"type": "servo_cp", "position_m": [x, y, z], "orientation": [w, x, y, z]}`
//!   (orientation optional, identity when absent);
//! - `{"type": "servo_cf", "force_n": [fx, fy, fz], <target>}` with exactly
//!   one target: `"node": i`, `"nodes": [i, …]`, `"nearest_to": [x, y, z]`
//!   or `"surface_point": [x, y, z]` (a poke on the drawn wall);
//! - `{"type": "clear_forces"}`, `{"type": "pause"}`, `{"type": "resume"}`,
//!   `{"type": "reset"}`;
//! - `{"type": "ping"}`: nothing but the master's heartbeat (a master
//!   page sends one every 250 ms, so that its lease lasts while it is open
//!   and lapses when it freezes).
//!
//! Here they are only read into the wire's [`Command`]; whether the caller
//! may send them and whether the scene can take them is decided by the one
//! command path.

use serde::Deserialize;
use vesselsim_proto::messages::{Command, ForceTarget, ServoCf, ServoCp, ServoJoint};

/// A command as a JSON client writes it.
#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum JsonCommand {
    ServoCp {
        position_m: [f64; 3],
        #[serde(default = "identity")]
        orientation: [f64; 4],
    },
    ServoCf {
        force_n: [f64; 3],
        node: Option<u32>,
        nodes: Option<Vec<u32>>,
        nearest_to: Option<[f64; 3]>,
        surface_point: Option<[f64; 3]>,
    },
    ClearForces,
    Ping,
    Pause,
    Resume,
    Reset,
    /// An instrument's joints: insertion (m), rotation (rad).
    ServoJp {
        instrument: u32,
        insertion: f64,
        rotation: f64,
    },
    /// An instrument's joint rates (m/s, rad/s).
    ServoJv {
        instrument: u32,
        insertion: f64,
        rotation: f64,
    },
}

fn identity() -> [f64; 4] {
    [1.0, 0.0, 0.0, 0.0]
}

impl JsonCommand {
    /// The wire's command, numbered `seq` and stamped `now_s`; an error
    /// says what is missing.
    pub fn into_command(self, seq: u64, now_s: f64) -> Result<Command, String> {
        Ok(match self {
            JsonCommand::ServoCp {
                position_m,
                orientation,
            } => Command::ServoCp(ServoCp {
                seq,
                client_time_s: now_s,
                position_m,
                orientation,
            }),
            JsonCommand::ServoCf {
                force_n,
                node,
                nodes,
                nearest_to,
                surface_point,
            } => {
                let target = ForceTarget::exactly_one(node, nodes, nearest_to, surface_point)?;
                Command::ServoCf(ServoCf {
                    seq,
                    force_n,
                    target,
                })
            }
            JsonCommand::ClearForces => Command::ClearForces,
            JsonCommand::Pause => Command::Pause,
            JsonCommand::Resume => Command::Resume,
            JsonCommand::Reset => Command::Reset,
            JsonCommand::Ping => Command::Ping { seq },
            JsonCommand::ServoJp {
                instrument,
                insertion,
                rotation,
            } => Command::ServoJp(ServoJoint {
                seq,
                client_time_s: now_s,
                instrument,
                insertion,
                rotation,
            }),
            JsonCommand::ServoJv {
                instrument,
                insertion,
                rotation,
            } => Command::ServoJv(ServoJoint {
                seq,
                client_time_s: now_s,
                instrument,
                insertion,
                rotation,
            }),
        })
    }
}

/// The command a text message asks for, numbered `seq`; an error names
/// what could not be read.
pub fn parse(text: &str, seq: u64, now_s: f64) -> Result<Command, String> {
    let cmd: JsonCommand =
        serde_json::from_str(text).map_err(|e| format!("cannot read the command: {e}"))?;
    cmd.into_command(seq, now_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_and_what_is_not_one() {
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
        let c = parse(
            r#"{"type":"servo_cf","force_n":[0,0,1],"nodes":[1,2]}"#,
            9,
            1.0,
        )
        .unwrap();
        assert!(matches!(c, Command::ServoCf(f) if f.target == ForceTarget::Nodes(vec![1, 2])));
        let c = parse(
            r#"{"type":"servo_jp","instrument":1,"insertion":0.03,"rotation":-1.5}"#,
            10,
            2.0,
        )
        .unwrap();
        assert_eq!(
            c,
            Command::ServoJp(ServoJoint {
                seq: 10,
                client_time_s: 2.0,
                instrument: 1,
                insertion: 0.03,
                rotation: -1.5
            })
        );
        let c = parse(
            r#"{"type":"servo_jv","instrument":0,"insertion":-0.01,"rotation":0}"#,
            11,
            2.0,
        )
        .unwrap();
        assert!(matches!(c, Command::ServoJv(j) if j.insertion == -0.01 && j.seq == 11));
        for (text, want) in [
            (r#"{"type":"clear_forces"}"#, Command::ClearForces),
            (r#"{"type":"pause"}"#, Command::Pause),
            (r#"{"type":"resume"}"#, Command::Resume),
            (r#"{"type":"reset"}"#, Command::Reset),
            (r#"{"type":"ping"}"#, Command::Ping { seq: 1 }),
        ] {
            assert_eq!(parse(text, 1, 1.0), Ok(want));
        }
        for bad in [
            r#"{"type":"servo_cp","position_m":[0,0]}"#,
            r#"{"type":"servo_cp","position_m":[0,0,0],"speed":1}"#,
            r#"{"type":"teleport"}"#,
            "not json",
        ] {
            let e = parse(bad, 1, 1.0).unwrap_err();
            assert!(e.starts_with("cannot read the command"), "{bad}: {e}");
        }
        for targets in [r#""#, r#","node":1,"nodes":[2]"#] {
            let text = format!(r#"{{"type":"servo_cf","force_n":[0,0,1]{targets}}}"#);
            let e = parse(&text, 1, 1.0).unwrap_err();
            assert!(e.contains("exactly one of node"), "{text}: {e}");
        }
    }
}
