//! Bellows material laws: a nonlinear spring with hard limits, visco-elastic creep
//! (generalised Maxwell branches) and rate-independent hysteresis (Maxwell-slip elements).
//! The laws the step evaluates are generic over the lane type ([`Real`]): one segment of one arm
//! or the same segment of a pack of arms.

use crate::lanes::{clamp, when, Real};

/// A C¹ ramp: 0 for x ≤ 0, x²/(2w) on [0, w], x − w/2 beyond. Its slope goes from 0 to 1 over
/// the width w, so stiffness changes smoothly and stays bounded (which bounds the stiffest
/// mode the explicit integrator has to resolve).
#[inline(always)]
pub fn ramp<R: Real>(x: R, w: f64) -> R {
    when!(x.le(R::zero()), R::zero(), when!(x.lt(R::splat(w)), x * x / (2.0 * w), x - 0.5 * w))
}

/// Slope of [`ramp`].
#[inline(always)]
pub fn ramp_slope<R: Real>(x: R, w: f64) -> R {
    clamp(x / w, 0.0, 1.0)
}

/// Integral of [`ramp`] from 0 to x (for the spring's potential energy).
#[inline]
pub fn ramp_integral(x: f64, w: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x < w {
        x * x * x / (6.0 * w)
    } else {
        0.5 * x * x - 0.5 * w * x + w * w / 6.0
    }
}

/// The elastic (equilibrium) force of one bellows segment as a function of its extension
/// x = λ − λ0 beyond its free length, N (tension positive):
/// F = k_c x + (k_e − k_c) ramp(x − x_k, w_t) + k_le ramp(x − x_max, w_l) − k_lc ramp(x_min − x, w_l).
/// Soft (k_c) in compression and small extension, stiffening smoothly to k_e from the onset x_k
/// across w_t as the convolutions straighten out, with
/// hard limits (extra stiffness k_lc, k_le) below x_min (near the solid length) and above x_max.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SpringLaw {
    /// Compression stiffness, N/m.
    pub k_c: f64,
    /// Extension stiffness, N/m.
    pub k_e: f64,
    /// Extension at which the stiffening starts, m.
    pub x_k: f64,
    /// Width of the stiffening transition, m.
    pub w_t: f64,
    /// Extension at the compression limit (negative), m.
    pub x_min: f64,
    /// Extension at the extension limit, m.
    pub x_max: f64,
    /// Extra stiffness past the compression limit, N/m.
    pub k_lc: f64,
    /// Extra stiffness past the extension limit, N/m.
    pub k_le: f64,
    /// Width over which the limits engage, m.
    pub w_l: f64,
}

impl SpringLaw {
    /// Force at extension x, N.
    #[inline(always)]
    pub fn force<R: Real>(&self, x: R) -> R {
        x * self.k_c + ramp(x - self.x_k, self.w_t) * (self.k_e - self.k_c) + ramp(x - self.x_max, self.w_l) * self.k_le
            - ramp(R::splat(self.x_min) - x, self.w_l) * self.k_lc
    }

    /// Tangent stiffness dF/dx, N/m.
    #[inline(always)]
    pub fn stiffness<R: Real>(&self, x: R) -> R {
        R::splat(self.k_c)
            + ramp_slope(x - self.x_k, self.w_t) * (self.k_e - self.k_c)
            + ramp_slope(x - self.x_max, self.w_l) * self.k_le
            + ramp_slope(R::splat(self.x_min) - x, self.w_l) * self.k_lc
    }

    /// The largest tangent stiffness anywhere, N/m.
    pub fn max_stiffness(&self) -> f64 {
        (self.k_e + self.k_le).max(self.k_c + self.k_lc)
    }

    /// Stored energy ∫₀ˣ F, J.
    #[inline]
    pub fn energy(&self, x: f64) -> f64 {
        // ∫₀ˣ ramp(x_min − y) dy = R(x_min) − R(x_min − x), with R the ramp's integral.
        0.5 * self.k_c * x * x
            + (self.k_e - self.k_c) * (ramp_integral(x - self.x_k, self.w_t) - ramp_integral(-self.x_k, self.w_t))
            + self.k_le * (ramp_integral(x - self.x_max, self.w_l) - ramp_integral(-self.x_max, self.w_l))
            + self.k_lc * (ramp_integral(self.x_min - x, self.w_l) - ramp_integral(self.x_min, self.w_l))
    }
}

/// Exact update of a Maxwell branch's internal length ξ, dξ/dt = (λ − ξ)/τ, over a step h with
/// λ moving linearly from `l0` to `l1` (exponential integrator: unconditionally stable).
#[inline(always)]
pub fn creep_update<R: Real>(xi: R, l0: R, l1: R, decay: f64, tau: f64, h: f64) -> R {
    // ξ(h) = λ1 − (λ1 − ξ0)e^{−h/τ} − (λ1 − λ0)(τ/h)(1 − e^{−h/τ}) + (λ1 − λ0)e^{−h/τ}… written
    // for linear λ(t) = λ0 + (λ1 − λ0) t/h: ξ(h) = λ1 − r τ + (ξ0 − λ0 + r τ) e^{−h/τ}, r = (λ1 − λ0)/h.
    let r = (l1 - l0) / h;
    l1 - r * tau + (xi - l0 + r * tau) * decay
}

/// A Maxwell-slip (elasto-plastic) element: spring k in series with Coulomb slip at force f.
/// Its anchor z moves only when |k (λ − z)| would exceed f; the force is rate independent.
#[inline(always)]
pub fn slip_force<R: Real>(k: f64, f: f64, lambda: R, z: R) -> R {
    clamp((lambda - z) * k, -f, f)
}

/// The anchor after the element has followed λ: projected so that |k (λ − z)| ≤ f.
#[inline]
pub fn slip_update(k: f64, f: f64, lambda: f64, z: f64) -> f64 {
    slip_project(f / k, lambda, z)
}

/// [`slip_update`] with the half-width d = f/k given: z projected into [λ − d, λ + d].
#[inline]
pub fn slip_project(d: f64, lambda: f64, z: f64) -> f64 {
    z.clamp(lambda - d, lambda + d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> SpringLaw {
        SpringLaw { k_c: 540.0, k_e: 2700.0, x_k: 0.0, w_t: 0.01, x_min: -0.29, x_max: 0.15, k_lc: 5400.0, k_le: 5400.0, w_l: 0.005 }
    }

    #[test]
    fn stiffer_in_extension_than_compression_and_limits_engage() {
        let s = law();
        assert!((s.stiffness(-0.1) - 540.0).abs() < 1e-9);
        assert!((s.stiffness(0.05) - 2700.0).abs() < 1e-9);
        assert!((s.stiffness(-0.30) - 5940.0).abs() < 1e-9);
        assert!((s.stiffness(0.16) - 8100.0).abs() < 1e-9);
        assert!(s.force(0.05) > -s.force(-0.05) * 4.0);
        assert_eq!(s.force(0.0), 0.0);
    }

    #[test]
    fn force_is_the_derivative_of_energy_and_stiffness_of_force() {
        let s = law();
        let h = 1e-7;
        for i in 0..=400 {
            let x = -0.32 + 0.5 * i as f64 / 400.0;
            let fd = (s.energy(x + h) - s.energy(x - h)) / (2.0 * h);
            assert!((fd - s.force(x)).abs() < 1e-5 * (1.0 + s.force(x).abs()), "x = {x}");
            let kd = (s.force(x + h) - s.force(x - h)) / (2.0 * h);
            assert!((kd - s.stiffness(x)).abs() < 1e-3 * s.stiffness(x), "x = {x}");
        }
    }

    #[test]
    fn creep_update_matches_the_ode() {
        // λ ramps; compare with a fine explicit integration of dξ/dt = (λ − ξ)/τ.
        let (tau, h) = (2.0_f64, 0.01_f64);
        let (l0, l1) = (0.1, 0.12);
        let exact = creep_update(0.05, l0, l1, (-h / tau).exp(), tau, h);
        let mut xi = 0.05;
        let n = 100_000;
        for k in 0..n {
            let t = (k as f64 + 0.5) / n as f64;
            xi += h / n as f64 * (l0 + (l1 - l0) * t - xi) / tau;
        }
        assert!((exact - xi).abs() < 1e-10, "{exact} vs {xi}");
    }

    #[test]
    fn slip_element_is_rate_independent_with_a_loop() {
        let (k, f) = (200.0, 1.0);
        let mut z = 0.0;
        let mut forces = Vec::new();
        for i in 0..=200 {
            let x = 0.02 * ((i as f64) / 200.0 * std::f64::consts::TAU).sin();
            forces.push(slip_force(k, f, x, z));
            z = slip_update(k, f, x, z);
        }
        assert!(forces.iter().all(|x| x.abs() <= f + 1e-12));
        // At x = 0 going up vs going down the force differs: a hysteresis loop of width 2f.
        assert!((forces[0] - 0.0).abs() < 1e-12);
        assert!((forces[100] + 1.0).abs() < 1e-9, "coming down through x = 0: {}", forces[100]);
        assert!((forces[200] - 1.0).abs() < 1e-9, "going up through x = 0: {}", forces[200]);
    }
}
