//! The dissipative laminar line in closed form: the small-signal theory a segmented line is
//! tested against, and from which its frequency-dependent friction and heat exchange are built.
//!
//! A gas column in a rigid circular tube of radius r0, small oscillations about a mean pressure
//! p̄ with no mean flow, viscous and thermal boundary layers resolved exactly (Nichols 1962,
//! "Effect of a load capacitance on the dynamic response of pneumatic lines", Proc. 18th ISA;
//! Brown 1962, "The transient response of fluid lines", J. Basic Eng. 84(4):547; the form used
//! here is Stecki & Davis 1986, "Fluid transmission lines — distributed parameter models",
//! Proc. IMechE 200(A4):215). In the Laplace variable s, with ν = μ/ρ̄ and the Prandtl number Pr,
//! the mass flow q and the pressure p obey −∂p/∂x = Z q and −∂q/∂x = Y p with
//!
//! - Z(s) = μ/(A r0² ρ̄) · ζ(s r0²/ν), ζ(x) = x / (1 − F(−x)): the series impedance per length,
//!   8 (Poiseuille) + 4x/3 (the parabolic profile's inertance) at low frequency and
//!   x + 2√x (at x = iω̂: iω̂ + √(2ω̂)(1 + i), a viscous boundary layer) at high frequency;
//! - Y(s) = s A/(R T) · (1 − (γ − 1)/γ · φ(s r0² Pr/ν)), φ(x) = 1 − F(−x): the shunt admittance
//!   per length, isothermal (polytropic exponent 1) at low frequency and adiabatic (γ) at high;
//!
//! where F(w) = 2 J1(z)/(z J0(z)) with z² = w. The line's propagation is Γ = L √(Z Y) and its
//! characteristic impedance Zc = √(Z/Y); a line ending in a closed volume of admittance Y_e
//! passes p_end/p_in = 1/(cosh Γ + Zc Y_e sinh Γ) (1/cosh Γ for a blocked end).
//!
//! Both ζ and φ have exact expansions in the radial diffusion modes of the bore (Mittag-Leffler:
//! J1(z)/J0(z) = Σ_k 2z/(j_{0,k}² − z²)): φ(x) = Σ_k (4/j_{0,k}²) x/(x + j_{0,k}²), the heat
//! conduction modes, and ζ(x) = 8 + x + 4 Σ_k x/(x + j_{2,k}²), the shear modes (Zielke 1968,
//! "Frequency-dependent friction in transient pipe flow", J. Basic Eng. 90(1):109, whose
//! weighting function is the same sum in the time domain). The segmented line's frequency-dependent
//! losses keep the first shear mode and lump the rest into four fitted ones
//! ([`super::tube::FRICTION_MODES`]); its nodes' heat exchange is a fit of the compliance in six
//! modes driven by the density ([`super::tube::THERMAL_MODES`]).

use nalgebra::Complex;

/// A complex number.
pub type C64 = Complex<f64>;

/// The continued fraction of the Bessel ratio: t_1(w) and t_2(w), where
/// J1(z)/J0(z) = z / t_1, t_k = 2k − w / t_{k+1}, z² = w (Lentz-free bottom-up evaluation from a
/// depth past |z|, where the tail's terms are dominated by 2k and the fraction has converged to
/// rounding). F(w) = 2/t_1, 1 − F(w) = −w/(t_1 t_2).
fn fraction(w: C64) -> (C64, C64) {
    let depth = 40 + (3.0 * w.norm().sqrt()) as usize;
    let mut t = C64::new(2.0 * depth as f64, 0.0);
    let mut t2 = t;
    for k in (1..depth).rev() {
        t2 = t;
        t = C64::new(2.0 * k as f64, 0.0) - w / t;
    }
    (t, t2)
}

/// F(w) = 2 J1(z)/(z J0(z)) with z² = w (it depends on z² only), for any complex w.
pub fn bessel_ratio(w: C64) -> C64 {
    2.0 / fraction(w).0
}

/// ζ(x) = x/(1 − F(−x)): the series impedance relative to μ/(A r0² ρ̄), at x = s r0²/ν.
/// Evaluated as t_1 t_2 of the continued fraction, which has no cancellation at small x.
pub fn shear_ratio(x: C64) -> C64 {
    let (t1, t2) = fraction(-x);
    t1 * t2
}

/// φ(x) = 1 − F(−x): the fraction of the adiabatic limit that the heat exchange with the wall
/// lets the gas reach, at x = s r0²/α (α = ν/Pr the thermal diffusivity).
pub fn thermal_ratio(x: C64) -> C64 {
    x / shear_ratio(x)
}

/// A line of the small-signal theory: a rigid tube of one bore, air about a mean state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DissipativeLine {
    /// Length, m.
    pub length_m: f64,
    /// Bore radius, m.
    pub radius_m: f64,
    /// Mean absolute pressure, Pa.
    pub p_mean_pa: f64,
    /// R·T of the gas (and the wall), J/kg.
    pub rt: f64,
    /// Dynamic viscosity, Pa·s.
    pub mu_pa_s: f64,
    /// Ratio of specific heats γ.
    pub gamma: f64,
    /// Prandtl number.
    pub prandtl: f64,
}

impl DissipativeLine {
    /// Bore area, m².
    pub fn area_m2(&self) -> f64 {
        std::f64::consts::PI * self.radius_m * self.radius_m
    }

    /// Kinematic viscosity at the mean state, m²/s.
    pub fn nu(&self) -> f64 {
        self.mu_pa_s * self.rt / self.p_mean_pa
    }

    /// Series impedance per length, −∂p/∂x per unit mass flow, Pa·s/(kg·m).
    pub fn series_impedance(&self, s: C64) -> C64 {
        let r2 = self.radius_m * self.radius_m;
        let rho = self.p_mean_pa / self.rt;
        shear_ratio(s * r2 / self.nu()) * (self.mu_pa_s / (self.area_m2() * r2 * rho))
    }

    /// Shunt admittance per length, −∂q/∂x per unit pressure, kg/(s·Pa·m).
    pub fn shunt_admittance(&self, s: C64) -> C64 {
        let x = s * (self.radius_m * self.radius_m * self.prandtl / self.nu());
        let beta = (self.gamma - 1.0) / self.gamma;
        s * (self.area_m2() / self.rt) * (C64::new(1.0, 0.0) - thermal_ratio(x) * beta)
    }

    /// p_end/p_in of the line ending in a closed volume `end_volume_m3` whose gas is polytropic
    /// with exponent `end_exponent` (1 isothermal, γ adiabatic; a volume of 0 blocks the end).
    pub fn end_response(&self, s: C64, end_volume_m3: f64, end_exponent: f64) -> C64 {
        let (z, y) = (self.series_impedance(s), self.shunt_admittance(s));
        let g = (z * y).sqrt() * self.length_m;
        let zc = (z / y).sqrt();
        let ye = s * (end_volume_m3 / (end_exponent * self.rt));
        C64::new(1.0, 0.0) / (g.cosh() + zc * ye * g.sinh())
    }

    /// The end pressure's response to a unit step of the inlet pressure at t = 0 (the inlet held
    /// there), at `times` (s, in (0, `horizon_s`]), by the damped Fourier series of the inverse
    /// Laplace transform of [`DissipativeLine::end_response`]/s (Crump 1976, J. ACM 23(1):89):
    /// f(t) ≈ e^{σt}/T [½ F(σ) + Σ_k Re F(σ + ikπ/T) e^{ikπt/T}] with T = 2·horizon, σT = 18
    /// (the aliased copies add e^{−2σT} f(t + 2T) ≈ e^{−36} f), Lanczos σ-factors on the terms,
    /// and terms up to `f_max_hz`.
    pub fn step_response(&self, end_volume_m3: f64, end_exponent: f64, times: &[f64], horizon_s: f64, f_max_hz: f64) -> Vec<f64> {
        let period = 2.0 * horizon_s;
        let sigma = 18.0 / period;
        let dw = std::f64::consts::PI / period;
        let k_max = (std::f64::consts::TAU * f_max_hz / dw).ceil() as usize;
        let at = |s: C64| self.end_response(s, end_volume_m3, end_exponent) / s;
        let terms: Vec<C64> = (1..=k_max)
            .map(|k| {
                let x = std::f64::consts::PI * k as f64 / (k_max + 1) as f64;
                at(C64::new(sigma, dw * k as f64)) * (x.sin() / x)
            })
            .collect();
        let f0 = 0.5 * at(C64::new(sigma, 0.0)).re;
        times
            .iter()
            .map(|&t| {
                let (c, s) = ((dw * t).cos(), (dw * t).sin());
                // e^{ikπt/T} by rotation (recomputed every 256 terms against drift).
                let mut rot = C64::new(1.0, 0.0);
                let step = C64::new(c, s);
                let mut sum = f0;
                for (k, f) in terms.iter().enumerate() {
                    if k % 256 == 0 {
                        let a = dw * (k + 1) as f64 * t;
                        rot = C64::new(a.cos(), a.sin());
                    } else {
                        rot *= step;
                    }
                    sum += (f * rot).re;
                }
                (sigma * t).exp() / period * sum
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// F by its power series, Σ (−w/4)^k / (k! (k+1)!) over Σ (−w/4)^k / (k!)², for small |w|.
    fn ratio_by_series(w: C64) -> C64 {
        let (mut j1, mut j0) = (C64::new(0.0, 0.0), C64::new(0.0, 0.0));
        let mut term = C64::new(1.0, 0.0);
        for k in 0..200 {
            j0 += term;
            j1 += term / (k as f64 + 1.0);
            term *= -w / (4.0 * (k as f64 + 1.0) * (k as f64 + 1.0));
        }
        j1 / j0 // 2 J1/(z J0) = [Σ (−w/4)^k/(k!(k+1)!)] / [Σ (−w/4)^k/(k!)²]
    }

    #[test]
    fn bessel_ratio_matches_its_power_series_and_its_limits() {
        for &(re, im) in &[(0.3, 0.0), (-2.0, 1.0), (0.0, -10.0), (5.0, 30.0), (-40.0, -40.0), (0.0, 150.0)] {
            let w = C64::new(re, im);
            let (a, b) = (bessel_ratio(w), ratio_by_series(w));
            assert!((a - b).norm() < 1e-11 * b.norm().max(1.0), "w = {w}: {a} vs {b}");
        }
        // F(w) = 1 + w/8 + w²/48 + … near 0.
        let w = C64::new(1e-3, 2e-3);
        let f = bessel_ratio(w);
        assert!((f - (1.0 + w / 8.0 + w * w / 48.0)).norm() < 1e-9);
        // A large Womersley number: the boundary layer, 1 − F(−x) → 1 − 2/√x·… (x = i ω̂).
        let x = C64::new(0.0, 1e6);
        let phi = thermal_ratio(x);
        let expect = C64::new(1.0, 0.0) - 2.0 / x.sqrt();
        assert!((phi - expect).norm() < 1e-5, "{phi} vs {expect}");
    }

    /// ζ and φ are the sums over the bore's radial modes (the zeros of J2 and J0).
    #[test]
    fn the_ratios_are_their_modal_sums() {
        // Zeros of J0 and J2: the first from tables (Abramowitz & Stegun 9.5), the rest by
        // McMahon's expansion (A&S 9.5.12), which is within 1e-4 of them from the second on.
        let zero = |nu: f64, k: usize| {
            if k == 1 {
                return if nu == 0.0 { 2.404_825_557_695_773 } else { 5.135_622_301_840_683 };
            }
            let (m, b) = (4.0 * nu * nu, (k as f64 + nu / 2.0 - 0.25) * std::f64::consts::PI);
            b - (m - 1.0) / (8.0 * b) - 4.0 * (m - 1.0) * (7.0 * m - 31.0) / (3.0 * (8.0 * b).powi(3))
        };
        assert!((zero(0.0, 2) - 5.520_078_110_286_311).abs() < 1e-4);
        assert!((zero(2.0, 2) - 8.417_244_140_399_865).abs() < 1e-3);
        let (j0, j2): (Vec<f64>, Vec<f64>) = (1..=15).map(|k| (zero(0.0, k).powi(2), zero(2.0, k).powi(2))).unzip();
        for &w in &[0.5, 5.0, 40.0] {
            let x = C64::new(0.0, w);
            let phi: C64 = j0.iter().map(|&b| x / (x + b) * (4.0 / b)).sum();
            let zeta: C64 = C64::new(8.0, 0.0) + x + j2.iter().map(|&n| x / (x + n) * 4.0).sum::<C64>();
            // 15 modes: the tails are below 2 % at these frequencies and shrink with ω̂/j².
            assert!((phi - thermal_ratio(x)).norm() < 0.02 * thermal_ratio(x).norm(), "φ({w})");
            assert!((zeta - shear_ratio(x)).norm() < 0.02 * shear_ratio(x).norm(), "ζ({w})");
        }
    }

    fn line(length_m: f64) -> DissipativeLine {
        DissipativeLine {
            length_m,
            radius_m: 2e-3,
            p_mean_pa: 201_325.0,
            rt: 287.05 * 293.15,
            mu_pa_s: 1.813e-5,
            gamma: 1.4,
            prandtl: 0.71,
        }
    }

    /// Low frequency: Poiseuille's resistance 8 μ/(π r0⁴ ρ) per mass flow and the isothermal
    /// compliance A/(R T); high frequency: the inertance 1/A and the adiabatic compliance.
    #[test]
    fn impedance_and_admittance_have_their_limits() {
        let l = line(2.0);
        let rho = l.p_mean_pa / l.rt;
        let z0 = l.series_impedance(C64::new(0.0, 1e-6));
        let poiseuille = 8.0 * l.mu_pa_s / (std::f64::consts::PI * l.radius_m.powi(4) * rho);
        assert!((z0.re / poiseuille - 1.0).abs() < 1e-9);
        let w = 1e7;
        let zi = l.series_impedance(C64::new(0.0, w));
        assert!((zi.im / (w / l.area_m2()) - 1.0).abs() < 0.01);
        let y0 = l.shunt_admittance(C64::new(0.0, 1e-3));
        assert!((y0.im / (1e-3 * l.area_m2() / l.rt) - 1.0).abs() < 1e-6);
        let yi = l.shunt_admittance(C64::new(0.0, w));
        assert!((yi.im / (w * l.area_m2() / (l.gamma * l.rt)) - 1.0).abs() < 0.01);
    }

    /// A blocked 2 m tube of 4 mm bore at 2 bar rings first at about c/(4L) with c between the
    /// isothermal and the adiabatic speeds, and its step response settles to 1.
    #[test]
    fn a_blocked_line_resonates_near_a_quarter_wave_and_settles() {
        let l = line(2.0);
        let (mut best, mut f_best) = (0.0, 0.0);
        for i in 1..2000 {
            let f = 0.05 * i as f64;
            let g = l.end_response(C64::new(0.0, std::f64::consts::TAU * f), 0.0, 1.0).norm();
            if g > best {
                (best, f_best) = (g, f);
            }
        }
        let (c_iso, c_ad) = (l.rt.sqrt(), (l.gamma * l.rt).sqrt());
        assert!(f_best > c_iso / 8.0 * 0.95 && f_best < c_ad / 8.0, "first resonance at {f_best} Hz");
        assert!(best > 3.0 && best < 20.0, "peak gain {best}");
        let y = l.step_response(0.0, 1.0, &[0.001, 0.3, 0.5], 0.5, 20_000.0);
        assert!(y[0].abs() < 0.02, "nothing has arrived after 1 ms: {}", y[0]);
        assert!((y[1] - 1.0).abs() < 0.01 && (y[2] - 1.0).abs() < 0.01, "settled: {y:?}");
    }
}
