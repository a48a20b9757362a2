//! The ExtenSA paper's simplified static model (Eq. 1–8) as the baselines use it.

use crate::error::{ArgumentError, Error, Result};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

crate::param_table! {
    /// The paper's simplified model as identified on the rig: the parameters the model-based
    /// controller and the load estimators believe in (not the simulator's truth). A, R and l0
    /// are the rig's geometry; the default k is a hand-set value, which `softpneu reproduce`
    /// replaces by the k it identifies on the twin ([`crate::experiments::identify`]).
    pub struct PaperModelParams {
        /// Bellows effective area A in Eq. 1.
        area_cm2: f64 = 16.6, range = [0.1, 500.0], unit = "cm²";
        /// Bellows spring coefficient k in Eq. 1 (one linear spring per bellows).
        stiffness_n_m: f64 = 660.0, range = [1.0, 1e6], unit = "N/m";
        /// Bellows radius R in Eq. 2–3.
        radius_m: f64 = 0.07, range = [0.005, 0.5], unit = "m";
        /// Free length l0 in Eq. 1.
        free_length_m: f64 = 0.40, range = [0.02, 3.0], unit = "m";
    }
}

/// The model of Eq. 4–8 with N bellows at θ_i = 2π i / N.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperModel {
    /// A, m².
    pub area: f64,
    /// k, N/m.
    pub k: f64,
    /// R, m.
    pub radius: f64,
    /// l0, m.
    pub l0: f64,
    /// N.
    pub n: usize,
}

impl PaperModel {
    /// From parameters, for `n` bellows.
    pub fn new(p: &PaperModelParams, n: usize) -> Self {
        Self { area: p.area_cm2 * 1e-4, k: p.stiffness_n_m, radius: p.radius_m, l0: p.free_length_m, n }
    }

    /// [`PaperModel::new`] for parameters and a bellows count from a caller: every parameter
    /// finite and within its table's range, at least one bellows and no more than the memory of
    /// the per-call pressure vectors (`n` values) allows. `function` names the caller in the error.
    pub fn checked(function: &str, p: &PaperModelParams, n: usize) -> Result<Self> {
        let values = [p.area_cm2, p.stiffness_n_m, p.radius_m, p.free_length_m];
        for (meta, v) in PaperModelParams::FIELDS.iter().zip(values) {
            let (min, max) = (meta.min.unwrap_or(f64::MIN), meta.max.unwrap_or(f64::MAX));
            if !(v >= min && v <= max) {
                return Err(Error::Argument(ArgumentError::OutOfRange {
                    function: function.into(),
                    argument: meta.name.into(),
                    value: v,
                    min,
                    max,
                    unit: meta.unit.into(),
                }));
            }
        }
        // Eq. 8's closed form takes AAᵀ = diag(N, N/2, N/2), which equally spaced bellows give
        // from three on (with one or two, a bending direction has no bellows to act on).
        if n < 3 {
            return Err(Error::Argument(ArgumentError::Invalid {
                function: function.into(),
                argument: "bellows".into(),
                reason: format!("{n} bellows: the model needs at least three, equally spaced"),
            }));
        }
        crate::resources::check_fits("bellows", n as f64, "bellows", n as u64, 4 * 8)?;
        Ok(Self::new(p, n))
    }

    /// C1 = N k R / (2 A).
    pub fn c1(&self) -> f64 {
        self.n as f64 * self.k * self.radius / (2.0 * self.area)
    }

    /// Φc, Φs, Φp of gauge pressures (Pa).
    pub fn phis(&self, p: &[f64]) -> (f64, f64, f64) {
        let (mut c, mut s, mut t) = (0.0, 0.0, 0.0);
        for (i, pi) in p.iter().enumerate().take(self.n) {
            let th = 2.0 * PI * i as f64 / self.n as f64;
            c += pi * th.cos();
            s += pi * th.sin();
            t += pi;
        }
        (c, s, t)
    }

    /// Eq. 5: the unloaded configuration (α, β, L) the model predicts for gauge pressures (Pa).
    pub fn configuration(&self, p: &[f64]) -> (f64, f64, f64) {
        let (c, s, t) = self.phis(p);
        let c1 = self.c1();
        let mut beta = s.atan2(c) - PI;
        if beta <= -PI {
            beta += 2.0 * PI;
        }
        ((c * c + s * s).sqrt() / c1, beta, self.radius * t / (2.0 * c1) + self.l0)
    }

    /// Eq. 6–8: the minimum-norm gauge pressures (Pa) for a configuration command,
    /// X = Aᵀ(AAᵀ)⁻¹ b. With equally spaced bellows AAᵀ = diag(N, N/2, N/2), so
    /// P_i = b1/N + 2 (b2 cos θ_i + b3 sin θ_i)/N.
    pub fn pressures(&self, alpha: f64, beta: f64, length: f64, out: &mut [f64]) {
        let c1 = self.c1();
        let n = self.n as f64;
        let b1 = 2.0 * c1 * (length - self.l0) / self.radius;
        let (b2, b3) = (-c1 * alpha * beta.cos(), -c1 * alpha * beta.sin());
        for (i, o) in out.iter_mut().enumerate().take(self.n) {
            let th = 2.0 * PI * i as f64 / n;
            *o = b1 / n + 2.0 * (b2 * th.cos() + b3 * th.sin()) / n;
        }
    }
}

/// The paper's model-based feed-forward controller (§2.3, Eq. 6–8): a configuration command
/// (α, β, L) → the minimum-norm pressures of Eq. 8, each then clipped to the action range
/// [exhaust, supply] (a command that needs more is answered with the nearest feasible pressure
/// per bellows, so the achieved configuration falls short of it; [`FeedForward::saturated`] says so).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeedForward {
    /// The model it believes in.
    pub model: PaperModel,
    /// Lowest setpoint, kPa gauge.
    pub min_kpa: f64,
    /// Highest setpoint, kPa gauge.
    pub max_kpa: f64,
}

impl FeedForward {
    /// The paper model of `params` for `chambers` bellows, its setpoints clipped to
    /// `setpoint_range_kpa` (exhaust, supply; kPa gauge). `FeedForward::for_scenario` (in
    /// [`crate::policy::extensa`]) takes all three from a scenario.
    pub fn new(params: &PaperModelParams, chambers: usize, (min_kpa, max_kpa): (f64, f64)) -> Self {
        Self { model: PaperModel::new(params, chambers), min_kpa, max_kpa }
    }

    /// Setpoints (kPa gauge) for a command; returns whether any was clipped.
    pub fn setpoints(&self, alpha: f64, beta: f64, length: f64, out_kpa: &mut [f64]) -> bool {
        self.model.pressures(alpha, beta, length, out_kpa);
        let mut clipped = false;
        for p in out_kpa.iter_mut().take(self.model.n) {
            let kpa = *p / 1e3;
            *p = kpa.clamp(self.min_kpa, self.max_kpa);
            clipped |= *p != kpa;
        }
        clipped
    }

    /// Whether a command needs pressures outside the setpoint range.
    pub fn saturated(&self, alpha: f64, beta: f64, length: f64) -> bool {
        let mut buf = [0.0; 12];
        self.setpoints(alpha, beta, length, &mut buf[..self.model.n])
    }
}

impl PaperModel {
    /// Eq. 11, the direct estimator: m = A R α_L (√(Φc² + Φs²) − C1 α_L) / (g L_L (1 − cos α_L))
    /// from the loaded pose and the measured gauge pressures (Pa). It inherits the model's whole
    /// error and can go negative; it is kept so.
    pub fn direct_mass(&self, p: &[f64], alpha: f64, length: f64, g: f64) -> f64 {
        let (c, s, _) = self.phis(p);
        let c1 = self.c1();
        self.area * self.radius * alpha * ((c * c + s * s).sqrt() - c1 * alpha) / (g * length * (1.0 - alpha.cos()))
    }

    /// Eq. 16, the state-change estimator: m = 2 A R C1 / (g L0) · (α0 − α_L) / α_L, from the
    /// change of the bending angle between the free state α0 and the loaded state α_L.
    pub fn state_change_mass(&self, alpha0: f64, alpha_l: f64, length0: f64, g: f64) -> f64 {
        2.0 * self.area * self.radius * self.c1() / (g * length0) * (alpha0 - alpha_l) / alpha_l
    }
}

/// Estimates of the payload from the three methods of the paper, kg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoadEstimates {
    /// Eq. 11 on the (mean) loaded state.
    pub direct_kg: f64,
    /// Eq. 16 with Δα = ΔA, the change of the measured angle (§3.2).
    pub delta_a_kg: f64,
    /// Eq. 16 with Δα = ΔE, the change of the error between measured and modelled angle (§3.3.3).
    pub delta_e_kg: f64,
}

/// The paper's load estimators on a stream of measurements. Each quantity is averaged over a
/// moving window (one motion period for cyclic motion, §3.2; a single sample for a static
/// posture); the free-state reference is the window mean at the moment [`LoadEstimator::mark_free`]
/// is called (the paper: the first period).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoadEstimator {
    model: PaperModel,
    g: f64,
    window: usize,
    ring: Vec<[f64; 4]>, // α measured, α modelled (Eq. 5), L measured, √(Φc²+Φs²)
    next: usize,
    filled: usize,
    free: Option<[f64; 4]>,
}

impl LoadEstimator {
    /// An estimator over a moving window of `window` samples (≥ 1).
    pub fn new(model: PaperModel, g: f64, window: usize) -> Self {
        let window = window.max(1);
        Self { model, g, window, ring: vec![[0.0; 4]; window], next: 0, filled: 0, free: None }
    }

    /// [`LoadEstimator::new`] for a window and gravity from a caller: a window of at least one
    /// sample whose ring fits in memory, and a finite, positive `g`. `function` names the caller.
    pub fn checked(function: &str, model: PaperModel, g: f64, window: usize) -> Result<Self> {
        if window == 0 {
            return Err(Error::Argument(ArgumentError::Invalid {
                function: function.into(),
                argument: "window".into(),
                reason: "needs at least one sample".into(),
            }));
        }
        if !(g.is_finite() && g > 0.0) {
            return Err(Error::Argument(ArgumentError::OutOfRange {
                function: function.into(),
                argument: "g".into(),
                value: g,
                min: f64::MIN_POSITIVE,
                max: f64::MAX,
                unit: "m/s²".into(),
            }));
        }
        crate::resources::check_fits("window", window as f64, "samples", window as u64, std::mem::size_of::<[f64; 4]>() as u64)?;
        Ok(Self::new(model, g, window))
    }

    /// Whether its window's bookkeeping fits together (a deserialised estimator is checked with
    /// it before use: a ring of another length would index out of bounds).
    pub fn is_consistent(&self) -> bool {
        self.window >= 1 && self.ring.len() == self.window && self.next < self.window && self.filled <= self.window
    }

    /// Adds one measurement: bending angle (rad), length (m), gauge pressures (Pa).
    pub fn push(&mut self, alpha: f64, length: f64, p: &[f64]) {
        let (a_model, _, _) = self.model.configuration(p);
        let (c, s, _) = self.model.phis(p);
        self.ring[self.next] = [alpha, a_model, length, (c * c + s * s).sqrt()];
        self.next = (self.next + 1) % self.window;
        self.filled = (self.filled + 1).min(self.window);
    }

    /// The window means (α, α_model, L, |Φ|).
    pub fn mean(&self) -> [f64; 4] {
        let mut m = [0.0; 4];
        for r in &self.ring[..self.filled] {
            for k in 0..4 {
                m[k] += r[k] / self.filled.max(1) as f64;
            }
        }
        m
    }

    /// Takes the current window mean as the free (unloaded) state.
    pub fn mark_free(&mut self) {
        self.free = Some(self.mean());
    }

    /// The model it estimates with.
    pub fn model(&self) -> &PaperModel {
        &self.model
    }

    /// The window's length in samples.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Measurements in the window (at most its length).
    pub fn measurements(&self) -> usize {
        self.filled
    }

    /// Whether a free state has been marked.
    pub fn has_free_state(&self) -> bool {
        self.free.is_some()
    }

    /// The three estimates for the current window against the free state (None before it is marked).
    pub fn estimates(&self) -> Option<LoadEstimates> {
        let f = self.free?;
        let m = self.mean();
        let (alpha_l, model_l, length_l, phi_l) = (m[0], m[1], m[2], m[3]);
        let c1 = self.model.c1();
        let direct = self.model.area * self.model.radius * alpha_l * (phi_l - c1 * alpha_l) / (self.g * length_l * (1.0 - alpha_l.cos()));
        let delta_a = alpha_l - f[0];
        let delta_e = (alpha_l - model_l) - (f[0] - f[1]);
        // Eq. 16 with Δα^T = ΔA or ΔE: m = −2ARC1/(g L0 α_L) Δα.
        let k = -2.0 * self.model.area * self.model.radius * c1 / (self.g * f[2] * alpha_l);
        Some(LoadEstimates { direct_kg: direct, delta_a_kg: k * delta_a, delta_e_kg: k * delta_e })
    }
}

#[cfg(test)]
mod estimator_tests {
    use super::*;

    fn model() -> PaperModel {
        PaperModel::new(&PaperModelParams::default(), 6)
    }

    /// On the paper model's own world (Eq. 12–16 exact under their approximations), ΔA
    /// recovers the mass that produced the change of α of Eq. 13.
    #[test]
    fn state_change_estimator_inverts_eq13() {
        let m = model();
        let (alpha0, l0, g, mass) = (1.0, 0.35, 9.80665, 0.92);
        let k = 2.0 * m.area * m.radius * m.c1();
        let alpha_l = k / (k + mass * g * l0) * alpha0; // Eq. 13
        assert!((m.state_change_mass(alpha0, alpha_l, l0, g) - mass).abs() < 1e-12);
    }

    /// The direct estimator is the solution of Eq. 10 and goes negative when the model
    /// over-predicts the bending (a model error), as the paper warns.
    #[test]
    fn direct_estimator_solves_eq10_and_can_go_negative() {
        let m = model();
        let mut p = [0.0; 6];
        m.pressures(1.0, 0.0, 0.35, &mut p);
        let (g, length) = (9.80665, 0.35);
        let alpha_l = 0.9;
        let mass = m.direct_mass(&p, alpha_l, length, g);
        let (c, s, _) = m.phis(&p);
        let lhs = -mass * g * length * (1.0 - alpha_l.cos()) / alpha_l;
        let rhs = m.area * m.radius * (m.c1() * alpha_l - (c * c + s * s).sqrt());
        assert!(mass > 0.0 && (lhs - rhs).abs() < 1e-9);
        assert!(m.direct_mass(&p, 1.1, length, g) < 0.0, "bending more than the model predicts gives a negative mass");
    }

    /// With a constant model error ΔE = ΔA; when the loaded pressures move (deadzone) ΔE
    /// corrects by the modelled change.
    #[test]
    fn delta_e_equals_delta_a_without_pressure_change_and_corrects_with_it() {
        let m = model();
        let mut p0 = [0.0; 6];
        m.pressures(1.0, 0.0, 0.35, &mut p0);
        let mut est = LoadEstimator::new(m, 9.80665, 1);
        est.push(1.05, 0.35, &p0);
        est.mark_free();
        est.push(0.95, 0.35, &p0);
        let e = est.estimates().unwrap();
        assert!((e.delta_a_kg - e.delta_e_kg).abs() < 1e-12 && e.delta_a_kg > 0.0);
        let p1: Vec<f64> = p0.iter().map(|x| x * 1.03).collect();
        est.push(0.95, 0.35, &p1);
        let e2 = est.estimates().unwrap();
        assert!(e2.delta_e_kg > e2.delta_a_kg, "a repelling pressure change raises the modelled α, and ΔE sees more load");
    }

    #[test]
    fn moving_mean_over_a_period() {
        let m = model();
        let p = [0.0; 6];
        let mut est = LoadEstimator::new(m, 9.80665, 4);
        for a in [1.0, 2.0, 3.0, 4.0, 5.0] {
            est.push(a, 0.35, &p);
        }
        assert_eq!(est.mean()[0], 3.5);
        assert!(est.estimates().is_none());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq8_inverts_eq5() {
        let m = PaperModel::new(&PaperModelParams::default(), 6);
        let mut p = [0.0; 6];
        m.pressures(57f64.to_radians(), 0.4, 0.35, &mut p);
        let (a, b, l) = m.configuration(&p);
        assert!((a - 57f64.to_radians()).abs() < 1e-12 && (b - 0.4).abs() < 1e-12 && (l - 0.35).abs() < 1e-12);
        // Minimum norm: adding any null-space vector of A (e.g. cos 2θ) increases ‖X‖.
        let norm: f64 = p.iter().map(|x| x * x).sum();
        let q: Vec<f64> = (0..6).map(|i| p[i] + 100.0 * (2.0 * 2.0 * PI * i as f64 / 6.0).cos()).collect();
        assert_eq!(m.configuration(&q).2, l);
        assert!(q.iter().map(|x| x * x).sum::<f64>() > norm);
    }
}
