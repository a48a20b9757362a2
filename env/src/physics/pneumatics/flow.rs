//! ISO 6358 mass flow through a restriction (valve, fitting, or a tube's equivalent).

use serde::{Deserialize, Serialize};

use crate::consts::{RHO0_ANR, T0_ANR};
use crate::lanes::{when, when2, Real};

/// ISO 6358-1 flow-rate characteristics of a restriction, in SI units.
///
/// With r = p_down / p_up (absolute pressures):
/// - choked, r ≤ b: ṁ = C ρ0 p_up √(T0/T_up)
/// - subsonic, b < r ≤ r_lin: ṁ = C ρ0 p_up √(T0/T_up) √(1 − ((r − b)/(1 − b))²)
/// - linearised, r_lin < r ≤ 1: the subsonic value at r_lin scaled by (1 − r)/(1 − r_lin), so
///   that dṁ/dp stays finite as r → 1 (the square root's slope is infinite there, which would
///   make the chamber ODE stiff without bound).
///
/// Flow reverses when the pressures do: the formula is applied with the roles swapped.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Iso6358 {
    /// Sonic conductance C, m³/(s·Pa).
    pub c_m3_s_pa: f64,
    /// Critical pressure ratio b.
    pub b: f64,
    /// Pressure ratio above which the linear branch is used.
    pub r_lin: f64,
    /// Flow factor at r_lin, √(1 − ((r_lin − b)/(1 − b))²), cached.
    phi_lin: f64,
}

impl Iso6358 {
    /// A restriction with sonic conductance `c_m3_s_pa`, critical ratio `b` and linear-branch
    /// ratio `r_lin` (b < r_lin < 1).
    pub fn new(c_m3_s_pa: f64, b: f64, r_lin: f64) -> Self {
        let x = (r_lin - b) / (1.0 - b);
        Self { c_m3_s_pa, b, r_lin, phi_lin: (1.0 - x * x).max(0.0).sqrt() }
    }

    /// The flow factor φ(r) ∈ [0, 1] for a pressure ratio r ∈ [0, 1].
    #[inline(always)]
    pub fn phi<R: Real>(&self, r: R) -> R {
        when!(r.le(R::splat(self.b)), R::splat(1.0), {
            when!(
                r.le(R::splat(self.r_lin)),
                {
                    let x = (r - R::splat(self.b)) / R::splat(1.0 - self.b);
                    (R::splat(1.0) - x * x).sqrt()
                },
                R::splat(self.phi_lin) * (R::splat(1.0) - r) / R::splat(1.0 - self.r_lin)
            )
        })
    }

    /// Mass flow from node a to node b, kg/s (negative when it runs from b to a). Pressures are
    /// absolute (Pa), temperatures in K.
    #[inline(always)]
    pub fn mass_flow<R: Real>(&self, p_a: R, t_a: f64, p_b: R, t_b: f64) -> R {
        when!(p_a.ge(p_b), self.forward(p_a, t_a, p_b), -self.forward(p_b, t_b, p_a))
    }

    #[inline(always)]
    fn forward<R: Real>(&self, p_up: R, t_up: f64, p_down: R) -> R {
        when!(p_up.le(R::splat(0.0)), R::splat(0.0), {
            let r = p_down / p_up;
            R::splat(self.c_m3_s_pa * RHO0_ANR) * p_up * R::splat((T0_ANR / t_up).sqrt()) * self.phi(r)
        })
    }

    /// dφ/dr for a pressure ratio r ∈ [0, 1] (0 when choked).
    #[inline(always)]
    pub fn dphi_dr<R: Real>(&self, r: R) -> R {
        when!(r.le(R::splat(self.b)), R::splat(0.0), {
            when!(
                r.le(R::splat(self.r_lin)),
                {
                    let x = (r - R::splat(self.b)) / R::splat(1.0 - self.b);
                    -x / (R::splat(1.0 - self.b) * (R::splat(1.0) - x * x).max(R::splat(1e-300)).sqrt())
                },
                R::splat(-self.phi_lin / (1.0 - self.r_lin))
            )
        })
    }

    /// Mass flow from node a to node b (as [`Iso6358::mass_flow`]) and its derivative with
    /// respect to p_b, kg/(s·Pa) (≤ 0): what a linearly implicit update of node b needs.
    #[inline(always)]
    pub fn mass_flow_and_slope<R: Real>(&self, p_a: R, t_a: f64, p_b: R, t_b: f64) -> (R, R) {
        let zero = R::splat(0.0);
        when2!(
            p_a.ge(p_b),
            {
                when2!(p_a.le(zero), (zero, zero), {
                    let r = p_b / p_a;
                    let k = R::splat(self.c_m3_s_pa * RHO0_ANR * (T0_ANR / t_a).sqrt());
                    (k * p_a * self.phi(r), k * self.dphi_dr(r))
                })
            },
            {
                // Reverse flow: ṁ = −k p_b φ(p_a/p_b); d/dp_b = −k (φ − r φ').
                let r = p_a / p_b;
                let k = R::splat(self.c_m3_s_pa * RHO0_ANR * (T0_ANR / t_b).sqrt());
                (-k * p_b * self.phi(r), -k * (self.phi(r) - r * self.dphi_dr(r)))
            }
        )
    }

    /// The largest |∂ṁ/∂p_down| over all operating points, kg/(s·Pa) at T_up = T0: the slope of
    /// the linear branch, ≥ the subsonic slope everywhere below r_lin for the default ratios.
    /// Used to check the substep against the fastest chamber time constant.
    pub fn max_slope(&self) -> f64 {
        let lin = self.phi_lin / (1.0 - self.r_lin);
        let x = (self.r_lin - self.b) / (1.0 - self.b);
        let sub = if self.phi_lin > 0.0 { x / ((1.0 - self.b) * self.phi_lin) } else { f64::INFINITY };
        self.c_m3_s_pa * RHO0_ANR * lin.max(sub)
    }
}

/// Series combination of restrictions, 1/C² = Σ 1/C_i² (exact in the orifice-law limit where
/// Δp ∝ (ṁ/C)²; used as the standard approximation for all regimes). The critical ratio of the
/// combination is taken from the dominant (smallest-C) element.
pub fn series_conductance(c: &[f64]) -> f64 {
    let s: f64 = c.iter().map(|c| 1.0 / (c * c)).sum();
    1.0 / s.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::consts::{dm3_s_bar, kg_s_to_l_min_anr, kpa};

    const P_ATM: f64 = 101_325.0;

    fn valve() -> Iso6358 {
        Iso6358::new(dm3_s_bar(0.25), 0.25, 0.999)
    }

    /// DESIGN.md §3 sanity figure: C = 0.25 dm³/(s·bar), b = 0.25, 0.2 MPa gauge → atmosphere.
    #[test]
    fn iso6358_sanity_45_l_min() {
        let m = valve().mass_flow(P_ATM + kpa(200.0), T0_ANR, P_ATM, T0_ANR);
        let q = kg_s_to_l_min_anr(m);
        assert!((q - 45.0).abs() / 45.0 < 0.02, "flow {q} L/min ANR, expected ≈ 45 ± 2 %");
    }

    #[test]
    fn choked_and_subsonic_meet_at_b() {
        let v = valve();
        let p_up = 300e3;
        let below = v.mass_flow(p_up, T0_ANR, p_up * (v.b - 1e-9), T0_ANR);
        let above = v.mass_flow(p_up, T0_ANR, p_up * (v.b + 1e-9), T0_ANR);
        assert!((below - above).abs() / below < 1e-6);
        // Choked: independent of downstream pressure.
        let m1 = v.mass_flow(p_up, T0_ANR, 0.1 * p_up, T0_ANR);
        let m2 = v.mass_flow(p_up, T0_ANR, 0.2 * p_up, T0_ANR);
        assert_eq!(m1, m2);
    }

    #[test]
    fn linear_branch_is_continuous_and_goes_to_zero() {
        let v = valve();
        let p_up = 300e3;
        let a = v.mass_flow(p_up, T0_ANR, p_up * (v.r_lin - 1e-10), T0_ANR);
        let b = v.mass_flow(p_up, T0_ANR, p_up * (v.r_lin + 1e-10), T0_ANR);
        assert!((a - b).abs() / a < 1e-5, "{a} vs {b}");
        assert_eq!(v.mass_flow(p_up, T0_ANR, p_up, T0_ANR), 0.0);
        // Smoothly: flow is monotone in p_down and proportional to Δp in the last 0.1 %.
        let mut prev = f64::INFINITY;
        for i in 0..=1000 {
            let r = 0.2 + 0.8 * i as f64 / 1000.0;
            let m = v.mass_flow(p_up, T0_ANR, r * p_up, T0_ANR);
            assert!(m <= prev);
            prev = m;
        }
        let m1 = v.mass_flow(p_up, T0_ANR, p_up - 10.0, T0_ANR);
        let m2 = v.mass_flow(p_up, T0_ANR, p_up - 20.0, T0_ANR);
        assert!((m2 / m1 - 2.0).abs() < 1e-9);
    }

    #[test]
    fn flow_reverses_with_pressures() {
        let v = valve();
        let f = v.mass_flow(250e3, T0_ANR, 150e3, T0_ANR);
        let r = v.mass_flow(150e3, T0_ANR, 250e3, T0_ANR);
        assert!(f > 0.0);
        assert_eq!(f, -r);
    }

    #[test]
    fn max_slope_bounds_numerical_slope() {
        let v = valve();
        let p_up = 300e3;
        let s = v.max_slope();
        for i in 1..2000 {
            let p = p_up * (0.25 + 0.75 * i as f64 / 2000.0);
            let d = 1.0;
            let slope = (v.mass_flow(p_up, T0_ANR, p - d, T0_ANR) - v.mass_flow(p_up, T0_ANR, p, T0_ANR)) / d;
            assert!(slope <= s * 1.001, "slope {slope} > bound {s} at p_down {p}");
        }
    }

    /// The analytic slope used by the line's implicit valve node matches a central difference in
    /// every regime (choked, subsonic, linear branch, reverse flow).
    #[test]
    fn mass_flow_slope_matches_finite_difference() {
        let v = valve();
        let p_a = 300e3;
        for r in [0.1, 0.5, 0.8, 0.99, 0.9995, 1.0005, 1.2, 2.0, 5.0] {
            let p_b = r * p_a;
            let (q, s) = v.mass_flow_and_slope(p_a, T0_ANR, p_b, T0_ANR);
            assert_eq!(q, v.mass_flow(p_a, T0_ANR, p_b, T0_ANR));
            let d = 1e-3;
            let fd = (v.mass_flow(p_a, T0_ANR, p_b + d, T0_ANR) - v.mass_flow(p_a, T0_ANR, p_b - d, T0_ANR)) / (2.0 * d);
            assert!((s - fd).abs() <= 1e-6 * fd.abs().max(1e-12), "r {r}: slope {s:e} vs finite difference {fd:e}");
            assert!(s <= 0.0);
        }
    }

    #[test]
    fn series_of_equal_conductances() {
        let c = series_conductance(&[1.0, 1.0]);
        assert!((c - 1.0 / 2f64.sqrt()).abs() < 1e-12);
        assert!(series_conductance(&[0.3, 1e9]) > 0.2999);
    }
}
