//! Chamber gas dynamics with a variable volume: an energy balance with heat transfer to the wall,
//! or the fixed polytropic exponents of Richer & Hurmuzlu (2000) as its limit cases.

use crate::lanes::Real;
use serde::{Deserialize, Serialize};

/// Ratio of specific heats of air, c_p/c_v.
pub const GAMMA_AIR: f64 = 1.4;

crate::param_enum! {
    /// How the chamber gas exchanges heat.
    pub enum ThermalModel {
        /// Energy balance with a gas temperature (T = p V / (m R)) and Newton cooling to the wall
        /// at ambient temperature with time constant `heat_time_constant_s`: pressure sags after a
        /// fill and recovers after a drain.
        HeatTransfer = "heat_transfer",
        /// Fixed polytropic exponents k_in, k_out, k_volume (Richer & Hurmuzlu 2000, Eq. 25): no
        /// temperature state, so a closed chamber never relaxes after a fill; k = 1.0 is the
        /// isothermal limit (τ → 0), k = 1.4 the adiabatic one (τ → ∞).
        Polytropic = "polytropic",
    }
}

crate::param_table! {
    /// The chambers (bellows) and their gas: count, dead volume and polytropic exponents.
    pub struct ChamberParams {
        /// Number of independently pressurised chambers.
        count: usize = 6, range = [1, 12];
        /// Dead volume of each chamber (fittings, end caps), excluding the tube.
        dead_volume_ml: f64 = 20.0, range = [0.0, 1e5], unit = "mL";
        /// Highest setpoint per chamber, gauge (BHA: 80, 100, 120 kPa by segment); empty: the supply.
        max_pressure_kpa: Vec<f64> = Vec::new(), range = [0.0, 1000.0], unit = "kPa";
        /// Pressure of every chamber at reset, gauge; within [exhaust, supply].
        initial_pressure_kpa: f64 = 0.0, range = [-100.0, 1000.0], unit = "kPa";
        /// Polytropic exponent of charging flow (adiabatic: 1.4).
        k_in: f64 = 1.4, range = [1.0, 1.4];
        /// Polytropic exponent of discharging flow (isothermal: 1.0).
        k_out: f64 = 1.0, range = [1.0, 1.4];
        /// Polytropic exponent of compression by a volume change; a closed chamber keeps P·V^k.
        k_volume: f64 = 1.2, range = [1.0, 1.4];
        /// Thermal model: `heat_transfer` (gas temperature with Newton cooling; the ExtenSA rig's) or `polytropic` (the fixed exponents above, the limit cases; the cheaper generic default).
        thermal_model: ThermalModel = ThermalModel::Polytropic;
        /// Thermal time constant of Newton cooling, Q̇ = m c_v (T_wall − T)/τ (order of the seconds-scale recovery of an ordinary vessel after a discharge, Kawashima et al. 2004, J. Fluids Eng. 126; not calibrated for the bellows).
        heat_time_constant_s: f64 = 1.0, range = [0.001, 1000.0], unit = "s";
        /// ISO 6358 sonic conductance of a leak from each chamber to atmosphere (critical ratio 0.5, a sharp-edged orifice); 0: sealed (the paper reports no leakage).
        leak_conductance_dm3_s_bar: f64 = 0.0, range = [0.0, 1.0], unit = "dm³/(s·bar)";
        /// Leak conductance of each chamber in turn, one value per chamber, in place of `leak_conductance_dm3_s_bar` (a worn or loosely fitted bellows leaks alone); empty: every chamber leaks through that one value.
        leak_per_chamber_dm3_s_bar: Vec<f64> = Vec::new(), range = [0.0, 1.0], unit = "dm³/(s·bar)";
    }
}

/// Critical pressure ratio of the leak orifice (ISO 6358: ≈ 0.5 for a sharp-edged orifice).
pub const LEAK_CRITICAL_RATIO: f64 = 0.5;

/// Chamber thermodynamics in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChamberGas {
    /// R·T of the gas, J/kg.
    pub rt: f64,
    /// k_in.
    pub k_in: f64,
    /// k_out.
    pub k_out: f64,
    /// k for the volume term.
    pub k_volume: f64,
    /// Thermal model.
    pub thermal: ThermalModel,
    /// Wall (ambient) temperature, K.
    pub t_wall: f64,
    /// 1/τ of Newton cooling, 1/s.
    pub inv_tau: f64,
}

impl ChamberGas {
    /// The gas law of a chamber from its parameters and the ambient temperature `t_wall` (K).
    pub fn new(p: &ChamberParams, t_wall: f64) -> Self {
        Self {
            rt: crate::consts::R_AIR * t_wall,
            k_in: p.k_in,
            k_out: p.k_out,
            k_volume: p.k_volume,
            thermal: p.thermal_model,
            t_wall,
            inv_tau: 1.0 / p.heat_time_constant_s,
        }
    }

    /// The largest exponent a flow or volume term is multiplied by (for the stability check).
    pub fn k_max(&self) -> f64 {
        match self.thermal {
            ThermalModel::HeatTransfer => GAMMA_AIR,
            ThermalModel::Polytropic => self.k_in.max(self.k_out).max(self.k_volume),
        }
    }

    /// dP/dt of a chamber at pressure `p`, volume `v`, rate `dv_dt`, air mass `m`, with `inflow`
    /// ≥ 0 (entering at wall temperature) and `outflow` ≥ 0 (leaving at the gas temperature), kg/s.
    ///
    /// Heat transfer: the energy balance of an ideal gas with constant specific heats,
    /// d(p V)/dt /(γ − 1) = c_p (T_w ṁ_in − T ṁ_out) − p dV/dt + Q̇, with T = p V/(m R) and
    /// Q̇ = m c_v (T_w − T)/τ, gives dP/dt = (γ R/V)(T_w ṁ_in − T ṁ_out) − γ P/V dV/dt
    /// + (m R T_w/V − P)/τ: a closed rigid chamber relaxes exponentially to its isothermal pressure.
    #[inline(always)]
    pub fn dp_dt_energy<R: Real>(&self, p: R, v: R, dv_dt: R, m: R, inflow: R, outflow: R) -> R {
        match self.thermal {
            ThermalModel::Polytropic => self.dp_dt(p, v, dv_dt, inflow, outflow),
            ThermalModel::HeatTransfer => {
                let r = crate::consts::R_AIR;
                let t_gas = p * v / (m * R::splat(r));
                let p_iso = m * R::splat(self.rt) / v;
                (R::splat(GAMMA_AIR * r) * (R::splat(self.t_wall) * inflow - t_gas * outflow) - R::splat(GAMMA_AIR) * p * dv_dt) / v
                    + (p_iso - p) * R::splat(self.inv_tau)
            }
        }
    }

    /// The exponent κ of the volume term −κ P/V · dV/dt in [`ChamberGas::dp_dt_energy`]: the
    /// gas spring −∂P/∂V = κ P/V of a compression faster than the heat exchange (γ with heat
    /// transfer, the polytropic k otherwise).
    #[inline]
    pub fn volume_exponent(&self) -> f64 {
        match self.thermal {
            ThermalModel::Polytropic => self.k_volume,
            ThermalModel::HeatTransfer => GAMMA_AIR,
        }
    }

    /// dP/dt = (R T / V)(k_in ṁ_in − k_out ṁ_out) − k P / V · dV/dt (Richer & Hurmuzlu 2000,
    /// Eq. 25), with `inflow` ≥ 0 and `outflow` ≥ 0 the summed mass flows in and out, kg/s.
    #[inline(always)]
    pub fn dp_dt<R: Real>(&self, p: R, v: R, dv_dt: R, inflow: R, outflow: R) -> R {
        (R::splat(self.rt) * (R::splat(self.k_in) * inflow - R::splat(self.k_out) * outflow) - R::splat(self.k_volume) * p * dv_dt) / v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed chamber compressed by 10 % follows P·V^k = const (Heun integration, 1 ms steps).
    #[test]
    fn closed_chamber_is_polytropic() {
        let gas = poly(1.4, 1.0, 1.2);
        let (v0, v1, t_end) = (200e-6, 180e-6, 0.5);
        let vol = |t: f64| v0 + (v1 - v0) * t / t_end;
        let dv = (v1 - v0) / t_end;
        let (mut p, h) = (250e3, 1e-3);
        let mut t = 0.0;
        while t < t_end - 1e-12 {
            let k1 = gas.dp_dt(p, vol(t), dv, 0.0, 0.0);
            let k2 = gas.dp_dt(p + h * k1, vol(t + h), dv, 0.0, 0.0);
            p += 0.5 * h * (k1 + k2);
            t += h;
        }
        let expect = 250e3 * (v0 / v1).powf(1.2);
        assert!((p - expect).abs() / expect < 0.005, "P = {p}, P0 (V0/V1)^k = {expect}");
        assert!((p - expect).abs() / expect < 1e-5, "Heun at 1 ms is far better than 0.5 %: {p} vs {expect}");
    }

    #[test]
    fn isothermal_filling_adds_rt_over_v_per_kg() {
        let gas = poly(1.0, 1.0, 1.0);
        let d = gas.dp_dt(1e5, 1e-3, 0.0, 1e-3, 0.0);
        assert!((d - 287.05 * 293.15).abs() < 1e-9);
    }

    fn poly(k_in: f64, k_out: f64, k_volume: f64) -> ChamberGas {
        let p = ChamberParams { k_in, k_out, k_volume, thermal_model: ThermalModel::Polytropic, ..Default::default() };
        ChamberGas::new(&p, 293.15)
    }

    fn heat(tau: f64) -> ChamberGas {
        ChamberGas::new(
            &ChamberParams { heat_time_constant_s: tau, thermal_model: ThermalModel::HeatTransfer, ..Default::default() },
            293.15,
        )
    }

    /// A closed rigid chamber left hot after a fill relaxes to its isothermal pressure as
    /// exp(−t/τ) with the stated time constant (integrated with Heun at 1 ms).
    #[test]
    fn closed_chamber_pressure_relaxes_with_the_thermal_time_constant() {
        let tau = 0.8;
        let gas = heat(tau);
        let v = 200e-6;
        let m = 150e3 * v / gas.rt; // isothermal pressure 150 kPa
        let (mut p, h) = (170e3, 1e-3);
        for k in 1..=2000 {
            let k1 = gas.dp_dt_energy(p, v, 0.0, m, 0.0, 0.0);
            let k2 = gas.dp_dt_energy(p + h * k1, v, 0.0, m, 0.0, 0.0);
            p += 0.5 * h * (k1 + k2);
            let t = k as f64 * h;
            let expect = 150e3 + 20e3 * (-t / tau).exp();
            assert!((p - expect).abs() < 1e-6 * 20e3, "t {t}: {p} vs {expect}");
        }
    }

    /// The heat-transfer model closes the first law: through a fill, a pause and a drain of a
    /// chamber whose volume swings by ±10 %, the change of internal energy U = p V/(γ − 1) equals
    /// the enthalpy carried in (c_p T_w ṁ_in) and out (c_p T ṁ_out), minus the work p dV, plus the
    /// heat from the wall m c_v (T_w − T)/τ, each integrated at Heun's stages (10 µs steps).
    #[test]
    fn heat_transfer_conserves_energy_through_fill_and_drain() {
        let tau = 0.5;
        let gas = heat(tau);
        let r = crate::consts::R_AIR;
        let (cp, cv) = (GAMMA_AIR * r / (GAMMA_AIR - 1.0), r / (GAMMA_AIR - 1.0));
        let (v0, w) = (200e-6, std::f64::consts::TAU * 2.0);
        let vol = |t: f64| v0 * (1.0 + 0.1 * (w * t).sin());
        let dvol = |t: f64| v0 * 0.1 * w * (w * t).cos();
        // Fill for 0.3 s, pause, drain from 0.5 s (switching on step boundaries).
        let flows = |t: f64| {
            if t < 0.3 {
                (2e-4, 0.0)
            } else if t >= 0.5 {
                (0.0, 1e-4)
            } else {
                (0.0, 0.0)
            }
        };
        // dU/dt by the first law, independent of how dp/dt is written.
        let first_law = |t: f64, p: f64, m: f64, (q_in, q_out): (f64, f64)| {
            let temp = p * vol(t) / (m * r);
            cp * gas.t_wall * q_in - cp * temp * q_out - p * dvol(t) + m * cv * (gas.t_wall - temp) / tau
        };
        let (mut p, mut m) = (150e3, 150e3 * v0 / gas.rt);
        let u0 = p * vol(0.0) / (GAMMA_AIR - 1.0);
        let (h, steps) = (1e-5, 100_000);
        let (mut budget, mut worst, mut moved) = (0.0, 0.0f64, 0.0f64);
        for k in 0..steps {
            let t = k as f64 * h;
            let q = flows(t + 0.5 * h);
            let k1 = gas.dp_dt_energy(p, vol(t), dvol(t), m, q.0, q.1);
            let (p2, m2) = (p + h * k1, m + h * (q.0 - q.1));
            let k2 = gas.dp_dt_energy(p2, vol(t + h), dvol(t + h), m2, q.0, q.1);
            budget += 0.5 * h * (first_law(t, p, m, q) + first_law(t + h, p2, m2, q));
            p += 0.5 * h * (k1 + k2);
            m = m2;
            let du = p * vol(t + h) / (GAMMA_AIR - 1.0) - u0;
            worst = worst.max((du - budget).abs());
            moved = moved.max(du.abs());
        }
        assert!(moved > 5.0, "the test moves energy: max |ΔU| = {moved} J of {u0} J");
        assert!(worst < 1e-6 * u0, "ΔU departs from the first law's budget by up to {worst:.3e} J");
    }

    /// The limits of the energy balance are the polytropic exponents: a fast fill of a rigid
    /// chamber is adiabatic (dP/dt = γ R T ṁ / V) when τ → ∞, and with τ → 0 the pressure
    /// stays on the isotherm m R T/V.
    #[test]
    fn heat_transfer_limits_are_adiabatic_and_isothermal() {
        let v = 200e-6;
        let slow = heat(1000.0);
        let m = 100e3 * v / slow.rt;
        let d = slow.dp_dt_energy(100e3, v, 0.0, m, 1e-3, 0.0);
        let adiabatic = poly(1.4, 1.0, 1.4).dp_dt(100e3, v, 0.0, 1e-3, 0.0);
        assert!((d - adiabatic).abs() < 1e-9 * adiabatic, "{d} vs {adiabatic}");
        // Fill for 50 ms with τ = 1 ms: the pressure ends within 1 % of m R T/V.
        let fast = heat(1e-3);
        let (mut p, mut m, h) = (100e3, m, 1e-5);
        for _ in 0..5000 {
            let k1 = fast.dp_dt_energy(p, v, 0.0, m, 1e-4, 0.0);
            let k2 = fast.dp_dt_energy(p + h * k1, v, 0.0, m + h * 1e-4, 1e-4, 0.0);
            p += 0.5 * h * (k1 + k2);
            m += h * 1e-4;
        }
        let iso = m * fast.rt / v;
        assert!((p / iso - 1.0).abs() < 0.01, "p {p} vs isothermal {iso}");
    }
}
