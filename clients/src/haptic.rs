//! `HapticRenderer`: the force a haptic device renders between physics
//! samples (multirate haptics). The physics publishes, every step, the
//! force `F₀` on the tool at position `x₀` and the stiffness `K = ∂F/∂x`
//! the tool felt through the vessel; a device loop running faster than the
//! physics (4 kHz or more) renders `F = F₀ + K (x − x₀)` at the device's
//! current position `x`, so the wall feels stiff and smooth rather than
//! stepped at 1 kHz.
//!
//! What keeps the device safe: the force is clamped to the device's
//! maximum (keeping its direction); the extrapolation may only push, never
//! pull the hand into the wall (a penalty contact cannot pull); no contact
//! renders exactly zero; a sample the server sent in fault renders zero;
//! and a sample older than `stale_after` renders zero, so a stopped or
//! paused server or a cut connection drops the force instead of freezing
//! it on the surgeon's hand.

use serde::Deserialize;
use std::path::Path;

/// The device section of a haptic loop's configuration
/// (`config/haptic.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceConfig {
    /// The most force the device may render (N).
    pub max_force_n: f64,
    /// The rendering loop's rate (Hz).
    pub rate_hz: f64,
    /// A contact sample older than this renders zero force (ms).
    #[serde(default = "default_stale_ms")]
    pub stale_after_ms: f64,
}

fn default_stale_ms() -> f64 {
    50.0
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HapticConfig {
    pub device: DeviceConfig,
}

impl HapticConfig {
    /// Reads and checks a configuration file; errors name the file, the
    /// field, the value and what was expected.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let cfg: HapticConfig = toml::from_str(&text)
            .map_err(|e| format!("{}: {}", path.display(), e.to_string().trim_end()))?;
        cfg.check()
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(cfg)
    }

    pub fn check(&self) -> Result<(), String> {
        let d = &self.device;
        if !(d.max_force_n > 0.0) || !d.max_force_n.is_finite() {
            return Err(format!(
                "device.max_force_n: {}: expected a force > 0 in newtons",
                d.max_force_n
            ));
        }
        if !(d.rate_hz >= 100.0 && d.rate_hz <= 100_000.0) {
            return Err(format!(
                "device.rate_hz: {}: expected 100 to 100000 Hz",
                d.rate_hz
            ));
        }
        if !(d.stale_after_ms > 0.0) || !d.stale_after_ms.is_finite() {
            return Err(format!(
                "device.stale_after_ms: {}: expected a time > 0 in ms",
                d.stale_after_ms
            ));
        }
        Ok(())
    }
}

/// The latest contact sample, as the renderer needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalModel {
    pub in_contact: bool,
    /// `F₀` (N).
    pub force: [f64; 3],
    /// `x₀` (m).
    pub tool_position: [f64; 3],
    /// `K` (N/m), row-major.
    pub stiffness: [f64; 9],
    /// The simulation tick it came from.
    pub tick: u64,
    /// The server was in fault when it sent the sample: render zero.
    pub fault: bool,
}

impl LocalModel {
    pub fn from_wire(s: &crate::proto::messages::ContactSample) -> Self {
        LocalModel {
            fault: s.state == crate::proto::messages::ServerState::Fault,
            in_contact: s.in_contact,
            force: s.force_n,
            tool_position: s.tool_position_m,
            stiffness: s.stiffness_n_per_m,
            tick: s.tick,
        }
    }
}

/// What one render produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rendered {
    pub force: [f64; 3],
    /// The force was cut to the device maximum.
    pub clamped: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HapticRenderer {
    pub max_force_n: f64,
    pub stale_after_s: f64,
}

impl HapticRenderer {
    pub fn new(device: &DeviceConfig) -> Self {
        HapticRenderer {
            max_force_n: device.max_force_n,
            stale_after_s: device.stale_after_ms * 1e-3,
        }
    }

    /// The force to render at device position `x`, from `model` received
    /// `age_s` seconds ago.
    pub fn render(&self, model: &LocalModel, x: [f64; 3], age_s: f64) -> Rendered {
        let zero = Rendered {
            force: [0.0; 3],
            clamped: false,
        };
        // A server in fault has rejected the step: whatever the sample
        // holds is not a force to put on a hand (the server sends zero
        // then; this makes sure even of a sample that says otherwise).
        if model.fault || !model.in_contact || !(age_s <= self.stale_after_s) {
            return zero;
        }
        let dx = [
            x[0] - model.tool_position[0],
            x[1] - model.tool_position[1],
            x[2] - model.tool_position[2],
        ];
        let k = &model.stiffness;
        let mut f = [0.0; 3];
        for r in 0..3 {
            f[r] = model.force[r] + k[3 * r] * dx[0] + k[3 * r + 1] * dx[1] + k[3 * r + 2] * dx[2];
        }
        // Unilateral: the extrapolated force may shrink to zero as the hand
        // withdraws, never turn into a pull.
        let along: f64 = (0..3).map(|i| f[i] * model.force[i]).sum();
        if along <= 0.0 || f.iter().any(|c| !c.is_finite()) {
            return zero;
        }
        let norm = f.iter().map(|c| c * c).sum::<f64>().sqrt();
        if norm > self.max_force_n {
            let s = self.max_force_n / norm;
            return Rendered {
                force: [f[0] * s, f[1] * s, f[2] * s],
                clamped: true,
            };
        }
        Rendered {
            force: f,
            clamped: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> LocalModel {
        // A wall along x: the tool at x₀ = 2.3 mm feels 0.1 N back along
        // −x and 200 N/m of stiffness along x.
        let mut k = [0.0; 9];
        k[0] = -200.0;
        LocalModel {
            in_contact: true,
            force: [-0.1, 0.0, 0.0],
            tool_position: [0.0023, 0.0, 0.015],
            stiffness: k,
            tick: 7,
            fault: false,
        }
    }

    fn renderer(max: f64) -> HapticRenderer {
        HapticRenderer {
            max_force_n: max,
            stale_after_s: 0.05,
        }
    }

    #[test]
    fn extrapolates_with_the_local_stiffness_between_samples() {
        let r = renderer(3.0);
        let m = model();
        // 0.1 mm further in: 0.1 + 200 × 1e-4 = 0.12 N.
        let f = r.render(&m, [0.0024, 0.0, 0.015], 0.0005);
        assert!((f.force[0] + 0.12).abs() < 1e-12 && !f.clamped, "{f:?}");
        // At the sample's position: exactly the sample.
        assert_eq!(r.render(&m, m.tool_position, 0.0).force, m.force);
        // A sideways motion does not change a force with no sideways K.
        assert_eq!(r.render(&m, [0.0023, 0.001, 0.015], 0.0).force, m.force);
    }

    #[test]
    fn clamps_to_the_device_maximum_keeping_the_direction() {
        let r = renderer(0.5);
        let f = r.render(&model(), [0.0053, 0.0, 0.015], 0.0);
        // Unclamped 0.1 + 200 × 3e-3 = 0.7 N; clamped to 0.5 N along −x.
        assert!(f.clamped);
        assert!((f.force[0] + 0.5).abs() < 1e-12 && f.force[1] == 0.0);
    }

    #[test]
    fn never_pulls_and_drops_out_of_contact_or_when_stale() {
        let r = renderer(3.0);
        let m = model();
        // Withdrawn 1 mm: 0.1 − 0.2 < 0 would pull; renders zero.
        assert_eq!(r.render(&m, [0.0013, 0.0, 0.015], 0.0).force, [0.0; 3]);
        // Out of contact: zero, wherever the device is.
        let free = LocalModel {
            in_contact: false,
            ..m
        };
        assert_eq!(r.render(&free, [0.01, 0.0, 0.0], 0.0).force, [0.0; 3]);
        // A sample older than 50 ms (server gone): zero.
        assert_eq!(r.render(&m, m.tool_position, 0.051).force, [0.0; 3]);
        // A sample sent in fault: zero, even one that carries a force.
        let fault = LocalModel { fault: true, ..m };
        assert_eq!(r.render(&fault, m.tool_position, 0.0).force, [0.0; 3]);
        assert_eq!(r.render(&m, m.tool_position, f64::NAN).force, [0.0; 3]);
    }

    #[test]
    fn config_errors_name_the_field_and_value() {
        let bad = HapticConfig {
            device: DeviceConfig {
                max_force_n: -1.0,
                rate_hz: 4000.0,
                stale_after_ms: 50.0,
            },
        };
        let e = bad.check().unwrap_err();
        assert!(e.contains("device.max_force_n") && e.contains("-1"), "{e}");
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/haptic.toml");
        let cfg = HapticConfig::load(&shipped).unwrap();
        assert!(cfg.device.rate_hz > 1000.0);
    }
}
