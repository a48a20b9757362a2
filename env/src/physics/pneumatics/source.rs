//! Pressure sources: atmosphere, the supply pump and the vacuum pump, ideal or with a finite reservoir.

use crate::consts::kpa;
use crate::lanes::{clamp, Real};
use serde::{Deserialize, Serialize};

crate::param_table! {
    /// The ambient air, which is also the gas temperature of the isothermal reference.
    pub struct AtmosphereParams {
        /// Absolute ambient pressure; every gauge pressure is relative to it.
        pressure_kpa_abs: f64 = 101.325, range = [50.0, 120.0], unit = "kPa";
        /// Ambient and gas temperature.
        temperature_k: f64 = 293.15, range = [250.0, 350.0], unit = "K";
    }
}

crate::param_table! {
    /// A pump-fed pressure source: the supply (positive gauge) or the vacuum (negative gauge).
    pub struct SourceParams {
        /// Regulated source pressure, gauge.
        pressure_kpa: f64 = 200.0, range = [-100.0, 1000.0], unit = "kPa";
        /// Reservoir volume between pump and valves; 0 makes the source ideal (constant pressure).
        reservoir_volume_l: f64 = 0.0, range = [0.0, 1000.0], unit = "L";
        /// Pump displacement (free-air delivery of the supply pump; swept volume of the vacuum pump).
        pump_flow_l_min: f64 = 30.0, range = [0.0, 10000.0], unit = "L/min";
        /// Width of the pump's pressure-switch band: full flow below setpoint − band, none at the setpoint.
        switch_band_kpa: f64 = 2.0, range = [0.01, 100.0], unit = "kPa";
    }
}

impl SourceParams {
    /// ExtenSA rig default vacuum: −90 kPa gauge.
    pub fn default_vacuum() -> Self {
        Self { pressure_kpa: -90.0, ..Self::default() }
    }
}

/// Which way a pump moves air.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PumpKind {
    /// Compressor: takes ambient air in, raises the reservoir to its setpoint.
    Supply,
    /// Vacuum pump: takes reservoir air out, lowers it to its setpoint.
    Vacuum,
}

/// A source in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Source {
    /// Setpoint, absolute Pa.
    pub p_set: f64,
    /// Reservoir volume, m³ (0 = ideal).
    pub volume_m3: f64,
    /// Pump displacement, m³/s.
    pub displacement_m3_s: f64,
    /// Pressure-switch band, Pa.
    pub band_pa: f64,
    /// Pump direction.
    pub kind: PumpKind,
}

/// The reservoir's state: pressure and the air it holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReservoirState {
    /// Absolute pressure, Pa.
    pub p: f64,
}

impl Source {
    /// Builds a source from its parameters and the ambient absolute pressure (Pa).
    pub fn new(p: &SourceParams, p_atm: f64, kind: PumpKind) -> Self {
        Self {
            p_set: p_atm + kpa(p.pressure_kpa),
            volume_m3: p.reservoir_volume_l * 1e-3,
            displacement_m3_s: p.pump_flow_l_min * 1e-3 / 60.0,
            band_pa: kpa(p.switch_band_kpa),
            kind,
        }
    }

    /// Whether the source holds its pressure regardless of demand.
    #[inline]
    pub fn is_ideal(&self) -> bool {
        self.volume_m3 <= 0.0
    }

    /// Pump mass flow into the reservoir, kg/s (negative for a vacuum pump), at reservoir
    /// pressure `p`. The compressor draws ambient air (density p_atm / RT) at its displacement;
    /// the vacuum pump draws reservoir air (density p / RT). Both taper linearly to zero across
    /// the switch band below their setpoint, the continuous stand-in for a pressure switch.
    #[inline(always)]
    pub fn pump_mass_flow<R: Real>(&self, p: R, p_atm: f64, rt: f64) -> R {
        let unit = |x: R| clamp(x, 0.0, 1.0);
        match self.kind {
            PumpKind::Supply => {
                let on = unit((R::splat(self.p_set) - p) / R::splat(self.band_pa));
                on * R::splat(self.displacement_m3_s) * R::splat(p_atm) / R::splat(rt)
            }
            PumpKind::Vacuum => {
                let on = unit((p - R::splat(self.p_set)) / R::splat(self.band_pa));
                -on * R::splat(self.displacement_m3_s) * p / R::splat(rt)
            }
        }
    }

    /// dp/dt of the (isothermal) reservoir with `demand` kg/s drawn by the valves.
    #[inline(always)]
    pub fn dp_dt<R: Real>(&self, p: R, demand: R, p_atm: f64, rt: f64) -> R {
        if self.is_ideal() {
            R::splat(0.0)
        } else {
            R::splat(rt / self.volume_m3) * (self.pump_mass_flow(p, p_atm, rt) - demand)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pumps_stop_at_setpoint() {
        let rt = 287.05 * 293.15;
        let s = Source::new(&SourceParams { reservoir_volume_l: 1.0, ..Default::default() }, 101_325.0, PumpKind::Supply);
        assert_eq!(s.pump_mass_flow(s.p_set, 101_325.0, rt), 0.0);
        assert!(s.pump_mass_flow(s.p_set - 10e3, 101_325.0, rt) > 0.0);
        let v = Source::new(&SourceParams { reservoir_volume_l: 1.0, ..SourceParams::default_vacuum() }, 101_325.0, PumpKind::Vacuum);
        assert_eq!(v.pump_mass_flow(v.p_set, 101_325.0, rt), 0.0);
        assert!(v.pump_mass_flow(v.p_set + 10e3, 101_325.0, rt) < 0.0);
    }

    /// 30 L/min of free air into a sealed 1 L reservoir raises it by p_atm per 2 s (isothermal).
    #[test]
    fn reservoir_fills_at_pump_rate() {
        let rt = 287.05 * 293.15;
        let s =
            Source::new(&SourceParams { reservoir_volume_l: 1.0, pressure_kpa: 800.0, ..Default::default() }, 101_325.0, PumpKind::Supply);
        let dp = s.dp_dt(150e3, 0.0, 101_325.0, rt);
        assert!((dp - 101_325.0 * 0.5).abs() < 1e-6, "{dp}");
    }
}
