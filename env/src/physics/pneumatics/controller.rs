//! The embedded pressure controller: per-chamber on-off PWM regulation with a deadzone.

use serde::{Deserialize, Serialize};

crate::param_enum! {
    /// Who drives the valves.
    pub enum ActionMode {
        /// The caller gives pressure setpoints; the embedded controller drives the valves.
        Pressure = "pressure",
        /// The caller gives PWM duties per valve (inlet then outlet per chamber), bypassing the controller.
        Valve = "valve",
    }
}

crate::param_enum! {
    /// Where a chamber's outlet valve vents.
    pub enum Exhaust {
        /// To the vacuum source (ExtenSA: −100…0 kPa reachable).
        Vacuum = "vacuum",
        /// To the atmosphere (gauge pressures ≥ 0 only).
        Atmosphere = "atmosphere",
    }
}

crate::param_enum! {
    /// What `deadzone_kpa` measures.
    pub enum DeadzoneWidth {
        /// The half-width: valves stay shut while |p_ref − p_meas| ≤ deadzone (the band is twice as wide).
        HalfWidth = "half_width",
        /// The full width of the band: valves stay shut while |p_ref − p_meas| ≤ deadzone / 2.
        FullWidth = "full_width",
    }
}

crate::param_table! {
    /// The embedded controller (ExtenSA rig: STM32 at 1 kHz driving 12 valves).
    pub struct ControllerParams {
        /// Action interface: pressure setpoints to this controller, or valve duties directly.
        action_mode: ActionMode = ActionMode::Pressure;
        /// Where outlet valves vent.
        exhaust: Exhaust = Exhaust::Vacuum;
        /// Control loop rate.
        rate_hz: f64 = 1000.0, range = [1.0, 100_000.0], unit = "Hz";
        /// Inside the deadzone every valve is shut; outside, regulation stops at the deadzone's edge (ExtenSA: 2 kPa, the paper's §3.3.1 and §4).
        deadzone_kpa: f64 = 2.0, range = [0.0, 50.0], unit = "kPa";
        /// Whether `deadzone_kpa` is the band's half-width (|e| ≤ deadzone, the reading kept by the earlier versions) or its full width (|e| ≤ deadzone/2); the paper does not say.
        deadzone_width: DeadzoneWidth = DeadzoneWidth::HalfWidth;
        /// Duty added per kPa of error beyond the deadzone.
        gain_duty_per_kpa: f64 = 0.05, range = [0.0, 10.0], unit = "1/kPa";
        /// Duty commanded just outside the deadzone (so that the first pulse clears the valve's dead times); 1 with max_duty 1 is the on-off (relay) law, a valve fully open whenever the error leaves the band, which the ExtenSA rig ships (docs/pneumatics.md, "Embedded controller"); the generic default 0.3 + 0.05/kPa is the saturated proportional law, not from a source.
        min_duty: f64 = 0.3, range = [0.0, 1.0];
        /// Saturation of the duty.
        max_duty: f64 = 1.0, range = [0.0, 1.0];
    }
}

/// The controller law in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PressureController {
    /// Tick period, s.
    pub period_s: f64,
    /// Deadzone half-width, Pa.
    pub deadzone_pa: f64,
    /// Duty per Pa beyond the deadzone.
    pub gain_per_pa: f64,
    /// Duty at the deadzone edge.
    pub min_duty: f64,
    /// Duty saturation.
    pub max_duty: f64,
}

impl PressureController {
    /// From parameters.
    pub fn new(p: &ControllerParams) -> Self {
        let half = match p.deadzone_width {
            DeadzoneWidth::HalfWidth => p.deadzone_kpa,
            DeadzoneWidth::FullWidth => 0.5 * p.deadzone_kpa,
        };
        Self {
            period_s: 1.0 / p.rate_hz,
            deadzone_pa: half * 1e3,
            gain_per_pa: p.gain_duty_per_kpa * 1e-3,
            min_duty: p.min_duty,
            max_duty: p.max_duty,
        }
    }

    /// (inlet duty, outlet duty) for a reference and a measured pressure (both Pa). Inside the
    /// deadzone (|e| ≤ deadzone) both valves shut; outside, the valve that moves the pressure
    /// toward the reference opens with duty min_duty + gain·(|e| − deadzone), saturated.
    #[inline]
    pub fn duties(&self, p_ref: f64, p_meas: f64) -> (f64, f64) {
        let e = p_ref - p_meas;
        let excess = e.abs() - self.deadzone_pa;
        if excess <= 0.0 {
            return (0.0, 0.0);
        }
        let d = (self.min_duty + self.gain_per_pa * excess).min(self.max_duty);
        if e > 0.0 {
            (d, 0.0)
        } else {
            (0.0, d)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadzone_shuts_valves_and_saturates_outside() {
        let c = PressureController::new(&ControllerParams::default());
        assert_eq!(c.duties(100e3, 101.9e3), (0.0, 0.0));
        assert_eq!(c.duties(100e3, 98.1e3), (0.0, 0.0));
        let (i, o) = c.duties(100e3, 97e3);
        assert!((i - (0.3 + 0.05)).abs() < 1e-12 && o == 0.0);
        let (i, o) = c.duties(100e3, 200e3);
        assert!(i == 0.0 && o == 1.0);
    }

    /// `min_duty = max_duty = 1` is the relay law: every valve shut inside the band, the one that
    /// moves the pressure toward the reference fully open just outside it and at any larger error.
    #[test]
    fn unit_min_and_max_duty_are_the_relay_law() {
        let c = PressureController::new(&ControllerParams { min_duty: 1.0, max_duty: 1.0, ..Default::default() });
        assert_eq!(c.duties(100e3, 101.9e3), (0.0, 0.0));
        for e in [2.001e3, 3e3, 50e3] {
            assert_eq!(c.duties(100e3, 100e3 - e), (1.0, 0.0), "error {e} Pa");
            assert_eq!(c.duties(100e3, 100e3 + e), (0.0, 1.0), "error −{e} Pa");
        }
    }

    /// Read as the full width, a 2 kPa deadzone shuts the valves only within ±1 kPa.
    #[test]
    fn full_width_deadzone_is_half_as_wide_each_side() {
        let c = PressureController::new(&ControllerParams { deadzone_width: DeadzoneWidth::FullWidth, ..Default::default() });
        assert_eq!(c.deadzone_pa, 1e3);
        assert_eq!(c.duties(100e3, 100.9e3), (0.0, 0.0));
        assert!(c.duties(100e3, 98.5e3).0 > 0.0);
    }
}
