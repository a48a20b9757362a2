//! Identification of the ExtenSA paper model on the twin, as the paper's authors would do it on
//! the rig: pressurise the arm in a loading–unloading loop of differential pressures, hold each
//! step until creep has settled, record the measured pose (IMU α) and the measured pressures,
//! and fit the bending row of the paper's Eq. 5, α = √(Φc² + Φs²) / C1 with C1 = N k R / (2A),
//! by least squares in k. A, R and l0 are the rig's geometry (datasheet and ruler); k is the one
//! parameter of the paper model that has to be identified.
//!
//! The same loop measures the rig's hysteresis: the angle on the unloading branch minus the angle
//! on the loading branch at the same commanded pressures. The paper model has no hysteresis term,
//! so this number is not fed into it; it characterises the rig (and is what an experimenter would
//! compare between the twin and their own rig, see docs/extensa.md).
//!
//! Nothing here reads the twin's parameters: the protocol sees only setpoints and sensor readings.

use super::{builtin, report, report_rest, Rig};
use crate::error::{ArgumentError, Error, Progress, Result};
use crate::paper_models::extensa::{PaperModel, PaperModelParams};
use crate::physics::pneumatics::MAX_CHAMBERS;
use crate::sim::{step, Action, Body, Model};
use std::f64::consts::TAU;

/// The identification protocol: for each bending direction, the differential pressure amplitude
/// goes up through `amplitudes_kpa` and back down (every amplitude but the largest is visited on
/// both branches); each step is held `hold_s` and recorded over its last `window_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifySpec {
    /// Common gauge pressure of all bellows, kPa (sets the working length).
    pub mean_kpa: f64,
    /// Differential amplitudes Δp of p_i = p̄ + Δp cos(θ_i − β), increasing, kPa.
    pub amplitudes_kpa: Vec<f64>,
    /// Bending directions β of the pressure pattern, deg.
    pub directions_deg: Vec<f64>,
    /// Hold of each step, s.
    pub hold_s: f64,
    /// Recording window at the end of each hold, s.
    pub window_s: f64,
}

impl IdentifySpec {
    /// The protocol `softpneu reproduce` runs: p̄ = −15 kPa (L ≈ 0.35 m, the experiments'
    /// working length), Δp = 8, 16, 24 kPa (α up to ≈ 60°) loading and unloading, in three
    /// directions 120° apart, 20 s holds (past the slow creep's 15 s), 2 s windows: 15 holds, 300 s.
    pub fn standard() -> Self {
        Self {
            mean_kpa: -15.0,
            amplitudes_kpa: vec![8.0, 16.0, 24.0],
            directions_deg: vec![0.0, 120.0, 240.0],
            hold_s: 20.0,
            window_s: 2.0,
        }
    }

    /// The reduced protocol of `softpneu reproduce --quick`: one direction, 12 s holds.
    pub fn quick() -> Self {
        Self { directions_deg: vec![0.0], hold_s: 12.0, ..Self::standard() }
    }

    /// The pressure pattern of every hold in order, with its direction index and amplitude index.
    pub fn holds(&self) -> Vec<(usize, usize)> {
        let n = self.amplitudes_kpa.len();
        let order: Vec<usize> = (0..n).chain((0..n.saturating_sub(1)).rev()).collect();
        (0..self.directions_deg.len()).flat_map(|d| order.iter().map(move |&a| (d, a))).collect()
    }

    /// Gauge setpoints (kPa) of direction `d`, amplitude `a` for `n` bellows at θ_i = 2π i / n.
    pub fn setpoints(&self, d: usize, a: usize, n: usize, out: &mut [f64]) {
        let beta = self.directions_deg[d].to_radians();
        for (i, o) in out.iter_mut().enumerate().take(n) {
            *o = self.mean_kpa + self.amplitudes_kpa[a] * (TAU * i as f64 / n as f64 - beta).cos();
        }
    }

    fn validate(&self, range: (f64, f64)) -> Result<()> {
        let bad = |reason: String| {
            Err(Error::Argument(ArgumentError::Invalid {
                function: "experiments::identify::paper_stiffness".into(),
                argument: "spec".into(),
                reason,
            }))
        };
        let inc = self.amplitudes_kpa.windows(2).all(|w| w[0] < w[1]);
        if self.amplitudes_kpa.is_empty() || !inc || self.amplitudes_kpa[0] <= 0.0 || self.directions_deg.is_empty() {
            return bad(format!(
                "amplitudes_kpa {:?} must be > 0 and increasing, directions_deg {:?} not empty",
                self.amplitudes_kpa, self.directions_deg
            ));
        }
        let top = self.amplitudes_kpa[self.amplitudes_kpa.len() - 1];
        if self.mean_kpa - top < range.0 || self.mean_kpa + top > range.1 {
            return bad(format!("mean_kpa {} ± {} kPa leaves the setpoint range [{}, {}] kPa", self.mean_kpa, top, range.0, range.1));
        }
        if !(self.window_s > 0.0 && self.hold_s > self.window_s && self.hold_s.is_finite()) {
            return bad(format!("need hold_s ({}) > window_s ({}) > 0", self.hold_s, self.window_s));
        }
        Ok(())
    }
}

/// One recorded hold: window means of the measurements.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    /// Index into [`IdentifySpec::directions_deg`].
    pub direction: usize,
    /// Index into [`IdentifySpec::amplitudes_kpa`].
    pub amplitude: usize,
    /// Whether the hold is on the unloading branch.
    pub unloading: bool,
    /// Mean IMU α, rad.
    pub alpha_rad: f64,
    /// Mean wire length, m.
    pub length_m: f64,
    /// Mean √(Φc² + Φs²) of the measured gauge pressures, Pa.
    pub phi_pa: f64,
}

/// The identified paper-model stiffness and the loop's hysteresis.
#[derive(Debug, Clone, PartialEq)]
pub struct Identification {
    /// Least-squares k of Eq. 5's bending row, N/m.
    pub stiffness_n_m: f64,
    /// 95 % confidence interval of k (from the residuals' standard error), N/m.
    pub stiffness_ci95_n_m: [f64; 2],
    /// RMS residual of the fitted α, deg.
    pub residual_rms_deg: f64,
    /// Mean of (unloading − loading) model error E = α − α_model (Eq. 5 with the identified k on
    /// the measured pressures) at the amplitudes visited on both branches, deg.
    pub hysteresis_band_deg: f64,
    /// The Coulomb force per bellows that would open that band on the paper model's arm,
    /// f = band · N k R / 16 (six bellows, Σ|cos θ_i| = 4), N.
    pub friction_equivalent_n: f64,
    /// The recorded holds, in protocol order.
    pub holds: Vec<Hold>,
    /// The identified paper model: the scenario's `[paper_model]` A, R, l0 with the fitted k.
    pub model: PaperModel,
}

impl Identification {
    /// The paper-model override for this identification, `paper_model.stiffness_n_m=<k>`.
    pub fn override_string(&self) -> String {
        format!("paper_model.stiffness_n_m={}", self.stiffness_n_m)
    }
}

/// Least squares of α = s / k over the holds (s = 2A|Φ| / (N R)): 1/k = Σ s α / Σ s².
/// Returns (k, ci95, rms residual in rad).
pub fn fit_bending_stiffness(pm: &PaperModelParams, n: usize, points: &[(f64, f64)]) -> (f64, [f64; 2], f64) {
    let model = PaperModel::new(&PaperModelParams { stiffness_n_m: 1.0, ..*pm }, n);
    let s_of = |phi: f64| phi / model.c1(); // α of the model with k = 1
    let (mut sa, mut ss) = (0.0, 0.0);
    for &(phi, alpha) in points {
        let s = s_of(phi);
        sa += s * alpha;
        ss += s * s;
    }
    let x = sa / ss;
    let rss: f64 = points.iter().map(|&(phi, alpha)| (alpha - x * s_of(phi)).powi(2)).sum();
    let dof = points.len().saturating_sub(1).max(1) as f64;
    let se = (rss / dof / ss).sqrt();
    let k = 1.0 / x;
    let ci = [1.0 / (x + 1.96 * se), if x > 1.96 * se { 1.0 / (x - 1.96 * se) } else { f64::INFINITY }];
    (k, ci, (rss / points.len().max(1) as f64).sqrt())
}

/// Runs [`IdentifySpec`] on the built-in `extensa` scenario on `rig` and fits
/// the paper model's k. The paper model's A, R and l0 are those of the scenario's `[paper_model]`.
pub fn paper_stiffness(spec: &IdentifySpec, seed: u64, rig: &Rig, progress: Progress) -> Result<Identification> {
    paper_stiffness_of(&builtin("extensa", rig)?, spec, seed, progress)
}

/// [`paper_stiffness`] on an ExtenSA model of the caller's: the rig a scenario describes,
/// without its own protocol (payload changes, pulses or a hand would disturb the holds).
pub fn paper_stiffness_of(m: &Model, spec: &IdentifySpec, seed: u64, progress: Progress) -> Result<Identification> {
    let n = m.chambers();
    let params = &m.scenario.params;
    spec.validate(params.setpoint_range_kpa())?;
    let dt = m.control_period_s();
    let hold = (spec.hold_s / dt).round() as usize;
    let window = ((spec.window_s / dt).round() as usize).clamp(1, hold);
    let pm_model = PaperModel::new(&params.paper_model, n);
    let mut st = m.reset(seed, 0)?;
    let mut sp = [0.0; MAX_CHAMBERS];
    let mut holds = Vec::new();
    let order = spec.holds();
    let mut steps = 0usize;
    for (h, &(d, a)) in order.iter().enumerate() {
        spec.setpoints(d, a, n, &mut sp[..n]);
        let unloading = h > 0 && order[h - 1].0 == d && order[h - 1].1 > a;
        let (mut alpha, mut length, mut phi) = (0.0, 0.0, 0.0);
        for k in 0..hold {
            let out = step(m, &mut st, &Action::Pressure(&sp[..n]))?;
            steps += 1;
            report(steps, progress)?;
            if k >= hold - window {
                let arm = out.arm.ok_or_else(|| {
                    Error::Argument(ArgumentError::invalid("experiments::identify::paper_stiffness", "scenario", "needs an arm"))
                })?;
                let mut p = [0.0; MAX_CHAMBERS];
                for (pi, kpa) in p.iter_mut().zip(&out.pressure_meas_kpa[..n]) {
                    *pi = kpa * 1e3;
                }
                let (c, s, _) = pm_model.phis(&p[..n]);
                alpha += arm.imu_alpha_rad / window as f64;
                length += arm.wire_length_m / window as f64;
                phi += (c * c + s * s).sqrt() / window as f64;
            }
        }
        holds.push(Hold { direction: d, amplitude: a, unloading, alpha_rad: alpha, length_m: length, phi_pa: phi });
    }
    report_rest(steps, progress)?;
    let points: Vec<(f64, f64)> = holds.iter().map(|h| (h.phi_pa, h.alpha_rad)).collect();
    let (k, ci, rms) = fit_bending_stiffness(&params.paper_model, n, &points);
    // The model error E = α − α_model(measured pressures) on each branch: the deadzone leaves
    // the pressures of the two branches apart, the error difference is the arm's own hysteresis.
    let model = PaperModel::new(&PaperModelParams { stiffness_n_m: k, ..params.paper_model }, n);
    let err = |h: &Hold| h.alpha_rad - h.phi_pa / model.c1();
    let mut bands = Vec::new();
    for down in holds.iter().filter(|h| h.unloading) {
        if let Some(up) = holds.iter().find(|h| !h.unloading && h.direction == down.direction && h.amplitude == down.amplitude) {
            bands.push(err(down) - err(up));
        }
    }
    let band = if bands.is_empty() { f64::NAN } else { bands.iter().sum::<f64>() / bands.len() as f64 };
    let friction = band * n as f64 * k * params.paper_model.radius_m / 16.0;
    Ok(Identification {
        stiffness_n_m: k,
        stiffness_ci95_n_m: ci,
        residual_rms_deg: rms.to_degrees(),
        hysteresis_band_deg: band.to_degrees(),
        friction_equivalent_n: friction,
        holds,
        model,
    })
}

/// The twin's effective bending stiffness, measured without the protocol: the arm's exact static
/// equilibrium (Newton, creep relaxed, slip elements unloaded, pressures held ideally, no payload,
/// no sensors) under each pressure pattern of `spec`, and the k of Eq. 5 that gives the same α,
/// by the same least squares. This reads the simulator's internals, so an experimenter cannot
/// run it; it is the reference the identification is tested against.
pub fn equilibrium_bending_stiffness(spec: &IdentifySpec, rig: &Rig) -> Result<f64> {
    let m = builtin("extensa", rig)?;
    let n = m.chambers();
    let Body::Arm(ap) = &m.plant.body else {
        return Err(Error::Argument(ArgumentError::invalid(
            "experiments::identify::equilibrium_bending_stiffness",
            "scenario",
            "needs an arm",
        )));
    };
    let pm_model = PaperModel::new(&m.scenario.params.paper_model, n);
    let mut points = Vec::new();
    let mut sp = [0.0; MAX_CHAMBERS];
    for d in 0..spec.directions_deg.len() {
        for a in 0..spec.amplitudes_kpa.len() {
            spec.setpoints(d, a, n, &mut sp[..n]);
            let pa: Vec<f64> = sp[..n].iter().map(|k| k * 1e3).collect();
            let st = ap.arm.init_state(&pa, Some(0.0));
            let (c, s, _) = pm_model.phis(&pa);
            points.push(((c * c + s * s).sqrt(), ap.arm.pose(&st).alpha));
        }
    }
    Ok(fit_bending_stiffness(&m.scenario.params.paper_model, n, &points).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_k_from_eq5_data_exactly() {
        let pm = PaperModelParams::default();
        let truth = PaperModel::new(&PaperModelParams { stiffness_n_m: 612.0, ..pm }, 6);
        let points: Vec<(f64, f64)> = [10e3, 30e3, 60e3, 75e3].iter().map(|&phi| (phi, phi / truth.c1())).collect();
        let (k, ci, rms) = fit_bending_stiffness(&pm, 6, &points);
        assert!((k - 612.0).abs() < 1e-9 && rms < 1e-12 && ci[0] <= k && k <= ci[1], "{k} {ci:?} {rms}");
    }

    #[test]
    fn the_loop_visits_each_amplitude_up_and_down() {
        let s = IdentifySpec::standard();
        let h = s.holds();
        assert_eq!(h.len(), 15);
        assert_eq!(&h[..5], &[(0, 0), (0, 1), (0, 2), (0, 1), (0, 0)]);
        let mut p = [0.0; 6];
        s.setpoints(0, 2, 6, &mut p);
        assert!((p[0] + 15.0 - 24.0).abs() < 1e-12 && (p[3] + 15.0 + 24.0).abs() < 1e-12);
        let bad = IdentifySpec { amplitudes_kpa: vec![16.0, 8.0], ..IdentifySpec::standard() };
        assert!(paper_stiffness(&bad, 0, &Rig::default(), &crate::error::no_progress).is_err());
    }
}
