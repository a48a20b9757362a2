//! The deadzone trade-off of the ExtenSA paper (§3.3.1): oscillation, valve activity and steady
//! error of the embedded pressure loop against the controller's deadzone width, on the default
//! ExtenSA rig holding one setpoint in every chamber.

use super::{builtin, Rig};
use crate::error::{ArgumentError, Error, Progress, Result};
use crate::sim::{advance, Action};

/// What one deadzone width gives over the steady window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeadzonePoint {
    /// Deadzone, kPa (`controller.deadzone_kpa`, in the scenario's width convention).
    pub deadzone_kpa: f64,
    /// Peak-to-peak of the TRUE chamber pressure over the window, mean over the chambers, kPa.
    pub oscillation_kpa: f64,
    /// Valve openings (rising edges of inlet and outlet) per second per chamber.
    pub openings_per_s: f64,
    /// Mean |p − setpoint| of the true chamber pressure over the window, mean over chambers, kPa.
    pub steady_error_kpa: f64,
    /// Mean true chamber pressure over the window and the chambers, gauge kPa.
    pub mean_pressure_kpa: f64,
}

/// The run behind [`tradeoff`]: how long to hold, and which part is the steady window.
#[derive(Debug, Clone, PartialEq)]
pub struct DeadzoneSpec {
    /// Setpoint held in every chamber, gauge kPa (the 80 kPa).
    pub setpoint_kpa: f64,
    /// Time to settle before the window, s.
    pub settle_s: f64,
    /// Length of the steady window, s.
    pub window_s: f64,
    /// Deadzone widths to run, kPa.
    pub deadzones_kpa: Vec<f64>,
}

impl Default for DeadzoneSpec {
    fn default() -> Self {
        Self { setpoint_kpa: 80.0, settle_s: 5.0, window_s: 2.0, deadzones_kpa: vec![0.0, 0.5, 1.0, 1.5, 2.0, 3.0] }
    }
}

/// Runs the ExtenSA rig (`extensa` built-in as shipped: segmented line, heat transfer, 1 kPa
/// sensor quantum, on-off law; on `rig`, e.g. with [`PROPORTIONAL_LAW`] or
/// [`EARLIER_CHAIN`]) holding `spec.setpoint_kpa` in every
/// chamber once per deadzone width and measures the loop over the steady window. The true
/// pressure is sampled every 1 ms (the control period is set to 1 ms so that limit cycles faster
/// than the rig's 10 ms action period are seen; the controller and valves run as always).
pub fn tradeoff(spec: &DeadzoneSpec, seed: u64, rig: &Rig, progress: Progress) -> Result<Vec<DeadzonePoint>> {
    if spec.window_s <= 0.0 || spec.settle_s < 0.0 {
        return Err(Error::Argument(ArgumentError::invalid("deadzone::tradeoff", "spec", "settle_s must be ≥ 0 and window_s > 0")));
    }
    spec.deadzones_kpa.iter().map(|&dz| point(dz, spec, seed, rig, progress)).collect()
}

/// The earlier, cheaper pneumatic chain, as overrides of the ExtenSA rig: the tube as a pure
/// delay plus a series conductance, the gas with fixed polytropic exponents, a 0.1 kPa sensor
/// quantum (what the rig shipped with until the line and the gas temperature were built).
pub const EARLIER_CHAIN: &[&str] = &["tube.model=delay", "chamber.thermal_model=polytropic", "pressure_sensor.quantum_kpa=0.1"];

/// The on-off law the ExtenSA rig ships (`min_duty = max_duty = 1`): every valve shut inside the
/// deadzone, the valve that moves the pressure toward the reference fully open outside it,
/// latched at the PWM period. Written out so that other rigs can be run under it.
pub const ON_OFF_LAW: &[&str] = &["controller.min_duty=1.0", "controller.max_duty=1.0"];

/// The alternative reading of "on-off PWM pressure control": the saturated proportional duty law
/// at the controller's generic defaults (0.3 just outside the band, + 0.05 per kPa, saturating
/// at 1). Not from the paper, which gives no duty law.
pub const PROPORTIONAL_LAW: &[&str] = &["controller.min_duty=0.3", "controller.max_duty=1.0", "controller.gain_duty_per_kpa=0.05"];

fn point(dz: f64, spec: &DeadzoneSpec, seed: u64, rig: &Rig, progress: Progress) -> Result<DeadzonePoint> {
    let m = builtin("extensa", &rig.with(["sim.control_period_s=0.001".into(), format!("controller.deadzone_kpa={dz}")]))?;
    let mut st = m.reset(seed, 0)?;
    let n = m.chambers();
    let dt = m.control_period_s();
    let sp = vec![spec.setpoint_kpa; n];
    let action = Action::Pressure(&sp);
    let settle = (spec.settle_s / dt).round() as usize;
    let window = (spec.window_s / dt).round() as usize;
    let p_atm = m.plant.pneu.p_atm;
    let (mut lo, mut hi, mut err, mut sum) = (vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n], 0.0, 0.0);
    let mut switches0 = 0u64;
    for k in 0..settle + window {
        advance(&m, &mut st, &action)?;
        if k + 1 == settle {
            switches0 = st.pneu.valves.iter().map(|v| v.switches).sum();
        }
        if k >= settle {
            for i in 0..n {
                let p = (st.pneu.gas.p[i] - p_atm) * 1e-3;
                lo[i] = lo[i].min(p);
                hi[i] = hi[i].max(p);
                err += (p - spec.setpoint_kpa).abs();
                sum += p;
            }
        }
        if (k + 1) % 1000 == 0 {
            progress(1000)?;
        }
    }
    let switches: u64 = st.pneu.valves.iter().map(|v| v.switches).sum::<u64>() - switches0;
    let samples = (window * n) as f64;
    Ok(DeadzonePoint {
        deadzone_kpa: dz,
        oscillation_kpa: (0..n).map(|i| hi[i] - lo[i]).sum::<f64>() / n as f64,
        openings_per_s: switches as f64 / (window as f64 * dt) / n as f64,
        steady_error_kpa: err / samples,
        mean_pressure_kpa: sum / samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::no_progress;

    #[test]
    fn rejects_an_empty_window() {
        let spec = DeadzoneSpec { window_s: 0.0, ..Default::default() };
        assert!(matches!(tradeoff(&spec, 0, &Rig::default(), &no_progress), Err(Error::Argument(_))));
    }
}
