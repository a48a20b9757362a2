//! The BHA paper's inverse equilibrium models, controllers and metrics (Queißer et al.).
//!
//! Per segment, an inverse equilibrium model p̂(l) maps the three chamber lengths (m) to the
//! three pressures (mbar) that hold them: the linear model of Eq. 5 and the constrained extreme
//! learning machine (CELM) of Eq. 3–4, whose ridge-regularised readout is found by a quadratic
//! program with monotonicity (∂p̂_i/∂l_i > 0) and pressure bounds at sampled constraint points,
//! solved by Clarabel.

use crate::error::{ArgumentError, NumericalError};
use crate::error::{Error, Result};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// One equilibrium sample of a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Trial it was recorded in (the folds of the cross-validation).
    pub trial: usize,
    /// Chamber lengths, m.
    pub length_m: [f64; 3],
    /// Pressures, mbar.
    pub pressure_mbar: [f64; 3],
}

/// An inverse equilibrium model of one segment.
pub trait InverseModel {
    /// Pressures (mbar) predicted to hold the lengths `l` (m).
    fn predict(&self, l: &[f64; 3]) -> [f64; 3];
}

/// Eq. 5: p̂(l) = Wᵀ l + b, fitted by least squares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearModel {
    /// Rows: per output, [w1, w2, w3, b].
    pub coef: [[f64; 4]; 3],
}

impl LinearModel {
    /// Least-squares fit.
    pub fn fit(samples: &[Sample]) -> Result<Self> {
        let n = samples.len();
        if n < 4 {
            return Err(Error::Argument(ArgumentError::invalid(
                "LinearModel::fit",
                "samples",
                format!("{n} samples cannot fit 4 coefficients"),
            )));
        }
        let x = DMatrix::from_fn(n, 4, |r, c| if c < 3 { samples[r].length_m[c] } else { 1.0 });
        let mut coef = [[0.0; 4]; 3];
        for (o, row) in coef.iter_mut().enumerate() {
            let y = DVector::from_fn(n, |r, _| samples[r].pressure_mbar[o]);
            let sol = x.clone().svd(true, true).solve(&y, 1e-12).map_err(|e| {
                Error::Numerical(NumericalError::NonFinite { time_s: 0.0, what: format!("least squares: {e}"), value: f64::NAN })
            })?;
            for c in 0..4 {
                row[c] = sol[c];
            }
        }
        Ok(Self { coef })
    }
}

impl InverseModel for LinearModel {
    fn predict(&self, l: &[f64; 3]) -> [f64; 3] {
        let mut p = [0.0; 3];
        for (o, row) in self.coef.iter().enumerate() {
            p[o] = row[0] * l[0] + row[1] * l[1] + row[2] * l[2] + row[3];
        }
        p
    }
}

/// CELM hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CelmParams {
    /// Hidden neurons R.
    pub hidden: usize,
    /// Ridge regularisation α of Eq. 4.
    pub ridge: f64,
    /// Constraint points sampled in Ω (the data's bounding box, widened by `margin`).
    pub constraint_points: usize,
    /// Relative widening of Ω beyond the data, for well-behaved extrapolation.
    pub margin: f64,
    /// Smallest admissible ∂p̂_i/∂l_i, mbar/m (strictly positive: "> 0").
    pub min_slope: f64,
    /// Pressure bounds (mbar) enforced at the constraint points.
    pub p_min: f64,
    /// Upper pressure bound, mbar.
    pub p_max: f64,
    /// Seed of the random input layer and constraint points.
    pub seed: u64,
}

impl CelmParams {
    /// The defaults with the pressure bounds `p_min_mbar ..= p_max_mbar` (a segment's setpoint
    /// range), the one way the baselines and the experiments set the CELM up.
    pub fn with_bounds(p_min_mbar: f64, p_max_mbar: f64) -> Self {
        Self { p_min: p_min_mbar, p_max: p_max_mbar, ..Self::default() }
    }
}

impl Default for CelmParams {
    fn default() -> Self {
        Self { hidden: 40, ridge: 1e-3, constraint_points: 300, margin: 0.1, min_slope: 1.0, p_min: 0.0, p_max: 1200.0, seed: 0 }
    }
}

/// The constrained extreme learning machine of Eq. 3–4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Celm {
    w_inp: Vec<[f64; 3]>,
    bias: Vec<f64>,
    w_out: [Vec<f64>; 3],
    lo: [f64; 3],
    scale: [f64; 3],
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

impl Celm {
    /// Whether its layers' sizes fit together (a deserialised model is checked with it before
    /// use).
    pub fn is_consistent(&self) -> bool {
        let r = self.w_inp.len();
        self.bias.len() == r && self.w_out.iter().all(|w| w.len() == r)
    }

    fn normalise(&self, l: &[f64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|k| 2.0 * (l[k] - self.lo[k]) * self.scale[k] - 1.0)
    }

    fn hidden(&self, l: &[f64; 3]) -> Vec<f64> {
        let x = self.normalise(l);
        self.w_inp.iter().zip(&self.bias).map(|(w, b)| sigmoid(w[0] * x[0] + w[1] * x[1] + w[2] * x[2] + b)).collect()
    }

    /// ∂h_j/∂l_i for every hidden neuron.
    fn hidden_slope(&self, l: &[f64; 3], i: usize) -> Vec<f64> {
        let x = self.normalise(l);
        self.w_inp
            .iter()
            .zip(&self.bias)
            .map(|(w, b)| {
                let s = sigmoid(w[0] * x[0] + w[1] * x[1] + w[2] * x[2] + b);
                s * (1.0 - s) * w[i] * 2.0 * self.scale[i]
            })
            .collect()
    }

    /// Fits the readout by the QP of Eq. 4, one output at a time:
    /// min ‖H w − P_i‖² + α ‖w‖² s.t. ∂p̂_i/∂l_i ≥ min_slope and p_min ≤ p̂_i ≤ p_max at the
    /// constraint points.
    pub fn fit(samples: &[Sample], p: &CelmParams) -> Result<Self> {
        if samples.is_empty() {
            return Err(Error::Argument(ArgumentError::invalid("Celm::fit", "samples", "no samples")));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for s in samples {
            for k in 0..3 {
                lo[k] = lo[k].min(s.length_m[k]);
                hi[k] = hi[k].max(s.length_m[k]);
            }
        }
        let scale = [0, 1, 2].map(|k| 1.0 / (hi[k] - lo[k]).max(1e-6));
        // Every size a caller passes is checked against the memory before it is allocated: the
        // hidden layer's weights and activations for every sample, and the readout's normal matrix.
        crate::resources::check_fits(
            "hidden",
            p.hidden as f64,
            "hidden units",
            p.hidden as u64,
            8 * (p.hidden as u64 + samples.len() as u64 + 8),
        )?;
        let w_inp: Vec<[f64; 3]> = (0..p.hidden).map(|_| [0, 1, 2].map(|_| rng.random_range(-3.0..3.0))).collect();
        let bias: Vec<f64> = (0..p.hidden).map(|_| rng.random_range(-2.0..2.0)).collect();
        let mut model = Self { w_inp, bias, w_out: [vec![0.0; p.hidden], vec![0.0; p.hidden], vec![0.0; p.hidden]], lo, scale };
        let r = p.hidden;
        let h: Vec<Vec<f64>> = samples.iter().map(|s| model.hidden(&s.length_m)).collect();
        // Ω: the data's box widened by the margin; constraint points uniform in it.
        let points: Vec<[f64; 3]> = (0..p.constraint_points)
            .map(|_| {
                [0, 1, 2].map(|k| {
                    let w = hi[k] - lo[k];
                    rng.random_range((lo[k] - p.margin * w)..=(hi[k] + p.margin * w))
                })
            })
            .collect();
        // P = 2 (HᵀH + α I) (upper triangle), q = −2 Hᵀ P_i.
        let mut hth = vec![vec![0.0; r]; r];
        for row in &h {
            for a in 0..r {
                for b in a..r {
                    hth[a][b] += row[a] * row[b];
                }
            }
        }
        let (mut colptr, mut rowval, mut nzval) = (vec![0usize], vec![], vec![]);
        for b in 0..r {
            for a in 0..=b {
                rowval.push(a);
                nzval.push(2.0 * (hth[a][b] + if a == b { p.ridge } else { 0.0 }));
            }
            colptr.push(rowval.len());
        }
        let pmat = CscMatrix::new(r, r, colptr, rowval, nzval);
        let hp: Vec<Vec<f64>> = points.iter().map(|l| model.hidden(l)).collect();
        for o in 0..3 {
            let q: Vec<f64> =
                (0..r).map(|a| -2.0 * h.iter().zip(samples).map(|(row, s)| row[a] * s.pressure_mbar[o]).sum::<f64>()).collect();
            // Rows of A x ≤ b (Clarabel: A x + s = b, s ≥ 0):
            //   −∂p̂/∂l_o ≤ −min_slope,  p̂ ≤ p_max,  −p̂ ≤ −p_min   at every constraint point.
            let mut dense: Vec<Vec<f64>> = Vec::with_capacity(3 * points.len());
            let mut bvec = Vec::with_capacity(3 * points.len());
            for (l, hrow) in points.iter().zip(&hp) {
                dense.push(model.hidden_slope(l, o).iter().map(|x| -x).collect());
                bvec.push(-p.min_slope);
                dense.push(hrow.clone());
                bvec.push(p.p_max);
                dense.push(hrow.iter().map(|x| -x).collect());
                bvec.push(-p.p_min);
            }
            let m = dense.len();
            let (mut cp, mut rv, mut nz) = (vec![0usize], vec![], vec![]);
            for c in 0..r {
                for (row, d) in dense.iter().enumerate() {
                    if d[c] != 0.0 {
                        rv.push(row);
                        nz.push(d[c]);
                    }
                }
                cp.push(rv.len());
            }
            let amat = CscMatrix::new(m, r, cp, rv, nz);
            let settings = DefaultSettingsBuilder::default().verbose(false).max_iter(200).build().expect("valid settings");
            let cones = [NonnegativeConeT(m)];
            let mut solver = DefaultSolver::new(&pmat, &q, &amat, &bvec, &cones, settings).map_err(|e| {
                Error::Numerical(NumericalError::NonFinite { time_s: 0.0, what: format!("CELM QP setup: {e:?}"), value: f64::NAN })
            })?;
            solver.solve();
            match solver.solution.status {
                SolverStatus::Solved | SolverStatus::AlmostSolved => {}
                status => {
                    return Err(Error::Numerical(NumericalError::NonFinite {
                        time_s: 0.0,
                        what: format!("CELM QP for output {o}: {status:?}"),
                        value: f64::NAN,
                    }))
                }
            }
            model.w_out[o] = solver.solution.x.clone();
        }
        Ok(model)
    }

    /// The smallest ∂p̂_i/∂l_i over given points (for checking the constraint).
    pub fn min_own_slope(&self, points: &[[f64; 3]]) -> f64 {
        let mut m = f64::INFINITY;
        for l in points {
            for i in 0..3 {
                let s: f64 = self.hidden_slope(l, i).iter().zip(&self.w_out[i]).map(|(a, b)| a * b).sum();
                m = m.min(s);
            }
        }
        m
    }
}

impl InverseModel for Celm {
    fn predict(&self, l: &[f64; 3]) -> [f64; 3] {
        let h = self.hidden(l);
        [0, 1, 2].map(|o| h.iter().zip(&self.w_out[o]).map(|(a, b)| a * b).sum())
    }
}

/// Eq. 6: the per-axis mean absolute deviation, mbar.
pub fn model_error(model: &dyn InverseModel, samples: &[Sample]) -> f64 {
    let mut e = 0.0;
    for s in samples {
        let p = model.predict(&s.length_m);
        e += (0..3).map(|d| (s.pressure_mbar[d] - p[d]).abs()).sum::<f64>() / 3.0;
    }
    e / samples.len().max(1) as f64
}

/// Cross-validation by trial: each trial in turn is the test fold, the others train.
/// Returns (train mean, train std, test mean, test std) of Eq. 6 over the folds, mbar. The
/// folds are fitted in parallel (rayon) and their errors taken in trial order, so the result
/// does not depend on the thread count.
pub fn cross_validate<M: InverseModel>(samples: &[Sample], fit: impl Fn(&[Sample]) -> Result<M> + Sync) -> Result<(f64, f64, f64, f64)> {
    use rayon::prelude::*;
    let mut trials: Vec<usize> = samples.iter().map(|s| s.trial).collect();
    trials.sort_unstable();
    trials.dedup();
    let folds: Vec<(f64, f64)> = trials
        .par_iter()
        .map(|&t| {
            let train: Vec<Sample> = samples.iter().filter(|s| s.trial != t).copied().collect();
            let test: Vec<Sample> = samples.iter().filter(|s| s.trial == t).copied().collect();
            let m = fit(&train)?;
            Ok((model_error(&m, &train), model_error(&m, &test)))
        })
        .collect::<Result<_>>()?;
    let (tr, te): (Vec<f64>, Vec<f64>) = folds.into_iter().unzip();
    let stats = |v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len().max(1) as f64;
        (mean, var.sqrt())
    };
    let ((a, b), (c, d)) = (stats(&tr), stats(&te));
    Ok((a, b, c, d))
}

/// Fig. 4: the time after which every chamber stays within ε of its target until the end of the
/// trace; None if the trace never converges. `lengths[k]` is sampled at `times[k]`.
pub fn convergence_time(times: &[f64], lengths: &[Vec<f64>], target: &[f64], eps: f64) -> Option<f64> {
    let inside = |l: &Vec<f64>| l.iter().zip(target).all(|(a, b)| (a - b).abs() < eps);
    let last_out = lengths.iter().rposition(|l| !inside(l));
    match last_out {
        None => times.first().copied(),
        Some(k) if k + 1 < times.len() => Some(times[k + 1]),
        Some(_) => None,
    }
}

/// §VI-A: the compliance threshold from the resting model errors of several postures,
/// T = mean + 2 σ (the paper: 44.4 ± 8.9 mbar → T = 60 mbar).
pub fn threshold_from_resting_errors(errors: &[f64]) -> f64 {
    let (mean, std) = super::mean_std(errors);
    mean + 2.0 * std
}

/// Proportional gain of the low-gain length PID of Fig. 2, mbar per m of length error. The
/// paper calls its PID low-gain without giving gains; these are softpneu's (docs/bha.md, the
/// `pid` baseline of docs/compare.md), low enough that the feed-forward does the work.
pub const PID_KP: f64 = 3000.0;
/// Integral gain of the low-gain length PID, mbar per (m·s) (see [`PID_KP`]).
pub const PID_KI: f64 = 1500.0;
/// Derivative gain of the low-gain length PID, mbar·s per m: none (the paper's controller
/// acts on noisy cable potentiometers).
pub const PID_KD: f64 = 0.0;

/// A low-gain PID on chamber lengths: Δp (mbar) from the length error (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pid {
    /// Proportional gain, mbar/m.
    pub kp: f64,
    /// Integral gain, mbar/(m·s).
    pub ki: f64,
    /// Derivative gain, mbar·s/m.
    pub kd: f64,
    integral: Vec<f64>,
    last: Vec<f64>,
    primed: bool,
}

impl Pid {
    /// A PID for `n` chambers.
    pub fn new(n: usize, kp: f64, ki: f64, kd: f64) -> Self {
        Self { kp, ki, kd, integral: vec![0.0; n], last: vec![0.0; n], primed: false }
    }

    /// The correction for errors `e = l_target − l_measured` over a step `dt`.
    pub fn update(&mut self, e: &[f64], dt: f64, out: &mut [f64]) {
        for i in 0..e.len() {
            self.integral[i] += e[i] * dt;
            let d = if self.primed { (e[i] - self.last[i]) / dt } else { 0.0 };
            out[i] = self.kp * e[i] + self.ki * self.integral[i] + self.kd * d;
            self.last[i] = e[i];
        }
        self.primed = true;
    }

    /// Sets the integral so that zero error gives the correction `out` (mbar) per chamber: a
    /// bumpless transfer (Åström & Hägglund, Advanced PID Control, 2006, §3.5): a controller
    /// taking over from another holds the actuators where they were instead of jumping.
    /// Without integral action (`ki` = 0) there is nothing to preset.
    pub fn preset(&mut self, out: &[f64]) {
        if self.ki != 0.0 {
            for (i, o) in self.integral.iter_mut().zip(out) {
                *i = o / self.ki;
            }
        }
        self.primed = false;
    }

    /// Whether its memory is sized for `n` chambers (a deserialised PID is checked with it).
    pub fn is_consistent(&self, n: usize) -> bool {
        self.integral.len() == n && self.last.len() == n
    }

    /// Clears the integral and derivative memory.
    pub fn reset(&mut self) {
        self.integral.iter_mut().for_each(|x| *x = 0.0);
        self.primed = false;
    }
}

/// Checks a per-chamber argument of `function`: `n` finite values.
pub fn check_per_chamber(function: &str, name: &str, v: &[f64], n: usize) -> Result<()> {
    if v.len() != n {
        return Err(Error::Argument(ArgumentError::invalid(function, name, format!("{} values, expected one per chamber ({n})", v.len()))));
    }
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::Argument(ArgumentError::invalid(function, name, format!("value [{k}] = {} is not finite", v[k]))));
    }
    Ok(())
}

/// Refuses a fitted model whose predictions are not finite on its own data (data that do not
/// determine it, such as lengths that never vary), as an error of `function` on `lengths_m`.
pub fn check_determined(function: &str, model: &dyn InverseModel, data: &[Sample]) -> Result<()> {
    if data.iter().all(|d| model.predict(&d.length_m).iter().all(|v| v.is_finite())) {
        return Ok(());
    }
    Err(Error::Argument(ArgumentError::invalid(
        function,
        "lengths_m",
        "the data do not determine the model (its predictions are not finite): do the lengths vary?",
    )))
}

/// Fig. 2: feed-forward from an inverse equilibrium model per segment plus a low-gain PID on the
/// lengths, p_des = p̂(L_des) + PID(L_des − L_meas), each setpoint clipped to its chamber's
/// range. With no model (`models` empty) it is the PID alone.
pub struct FeedForwardPid {
    /// One inverse model per segment (chambers 3s, 3s+1, 3s+2); empty: no feed-forward.
    pub models: Vec<std::sync::Arc<dyn InverseModel + Send + Sync>>,
    /// The low-gain PID, mbar from m.
    pub pid: Pid,
    /// Setpoint range per chamber, kPa gauge.
    pub range_kpa: Vec<(f64, f64)>,
    /// Desired chamber lengths, m.
    pub target_m: Vec<f64>,
}

impl FeedForwardPid {
    /// The controller of Fig. 2 with the low-gain PID ([`PID_KP`], [`PID_KI`], [`PID_KD`]):
    /// feed-forward from `models` (one per segment; empty for the PID alone), each chamber's
    /// setpoint clipped to `range_kpa`, holding `target_m` (one length per chamber, m).
    pub fn new(models: Vec<std::sync::Arc<dyn InverseModel + Send + Sync>>, range_kpa: Vec<(f64, f64)>, target_m: Vec<f64>) -> Self {
        Self::with_gains(models, range_kpa, target_m, [PID_KP, PID_KI, PID_KD])
    }

    /// As [`FeedForwardPid::new`] with other PID gains `[kp, ki, kd]` (mbar/m, mbar/(m·s), mbar·s/m).
    pub fn with_gains(
        models: Vec<std::sync::Arc<dyn InverseModel + Send + Sync>>,
        range_kpa: Vec<(f64, f64)>,
        target_m: Vec<f64>,
        [kp, ki, kd]: [f64; 3],
    ) -> Self {
        let pid = Pid::new(target_m.len(), kp, ki, kd);
        Self { models, pid, range_kpa, target_m }
    }

    /// [`FeedForwardPid::with_gains`] with its arguments checked, as a typed error of
    /// `function` naming the argument: `target_m`, `low_kpa` and `high_kpa` one finite value per
    /// chamber, each chamber's low at most its high, one model per segment of three chambers
    /// (or none).
    pub fn checked(
        function: &str,
        models: Vec<std::sync::Arc<dyn InverseModel + Send + Sync>>,
        target_m: &[f64],
        low_kpa: &[f64],
        high_kpa: &[f64],
        gains: [f64; 3],
    ) -> Result<Self> {
        let n = target_m.len();
        check_per_chamber(function, "target_m", target_m, n)?;
        check_per_chamber(function, "low_kpa", low_kpa, n)?;
        check_per_chamber(function, "high_kpa", high_kpa, n)?;
        if let Some(k) = (0..n).find(|&k| low_kpa[k] > high_kpa[k]) {
            return Err(Error::Argument(ArgumentError::invalid(
                function,
                "low_kpa",
                format!("chamber {k}: low {} kPa above high {} kPa", low_kpa[k], high_kpa[k]),
            )));
        }
        if !models.is_empty() && 3 * models.len() != n {
            return Err(Error::Argument(ArgumentError::invalid(
                function,
                "models",
                format!("{} models for {n} chambers: one per segment of three chambers", models.len()),
            )));
        }
        let range = low_kpa.iter().zip(high_kpa).map(|(a, b)| (*a, *b)).collect();
        Ok(Self::with_gains(models, range, target_m.to_vec(), gains))
    }

    /// Bumpless take-over from setpoints `current_kpa` (kPa gauge) held by another controller
    /// (open loop, say): the PID's integral is preset so that, at the lengths it is asked to
    /// hold, its first setpoints are `current_kpa` (feed-forward plus integral), not a jump.
    pub fn take_over(&mut self, current_kpa: &[f64]) {
        let n = self.target_m.len();
        let mut out = vec![0.0; n];
        for s in 0..n / 3 {
            let ff = match self.models.get(s) {
                Some(m) => m.predict(&[self.target_m[3 * s], self.target_m[3 * s + 1], self.target_m[3 * s + 2]]),
                None => [0.0; 3],
            };
            for k in 0..3 {
                out[3 * s + k] = 10.0 * current_kpa[3 * s + k] - ff[k];
            }
        }
        self.pid.preset(&out);
    }

    /// Setpoints (kPa gauge) for measured lengths over a control step `dt`.
    pub fn act(&mut self, lengths_m: &[f64], dt: f64, out_kpa: &mut [f64]) {
        let n = lengths_m.len();
        let mut e = vec![0.0; n];
        for i in 0..n {
            e[i] = self.target_m[i] - lengths_m[i];
        }
        let mut fb = vec![0.0; n];
        self.pid.update(&e, dt, &mut fb);
        for s in 0..n / 3 {
            let ff = match self.models.get(s) {
                Some(m) => m.predict(&[self.target_m[3 * s], self.target_m[3 * s + 1], self.target_m[3 * s + 2]]),
                None => [0.0; 3],
            };
            for k in 0..3 {
                let i = 3 * s + k;
                let (lo, hi) = self.range_kpa[i];
                out_kpa[i] = ((ff[k] + fb[i]) / 10.0).clamp(lo, hi);
            }
        }
    }
}

/// The distance of a segment from its modelled equilibrium: the mean absolute deviation of the
/// measured pressures `p` (mbar) from the model's p̂(l) for the measured lengths `l` (m), the
/// per-sample term of Eq. 6, so that it is on the scale of Table II (the paper's resting errors,
/// 44 ± 9 mbar, and its T = 60 mbar, sit on that scale).
pub fn equilibrium_error(model: &dyn InverseModel, l: &[f64; 3], p: &[f64; 3]) -> f64 {
    let p_hat = model.predict(l);
    (0..3).map(|k| (p[k] - p_hat[k]).abs()).sum::<f64>() / 3.0
}

/// Fig. 6: the active compliant mode. When a segment's measured pressures depart from the
/// inverse model's equilibrium pressures for its measured lengths by more than the threshold T
/// ([`equilibrium_error`] > T), someone is pushing: the desired lengths become the measured ones,
/// so the new posture turns into the equilibrium the controller holds.
pub struct Compliant {
    /// The length controller (it must have one model per segment).
    pub control: FeedForwardPid,
    /// Threshold T, mbar.
    pub threshold_mbar: f64,
}

impl Compliant {
    /// Setpoints (kPa gauge) from measured lengths (m) and pressures (kPa gauge); returns
    /// whether any segment adapted its set-point this step.
    pub fn act(&mut self, lengths_m: &[f64], pressures_kpa: &[f64], dt: f64, out_kpa: &mut [f64]) -> bool {
        let mut adapted = false;
        for (s, m) in self.control.models.iter().enumerate() {
            let l = [lengths_m[3 * s], lengths_m[3 * s + 1], lengths_m[3 * s + 2]];
            let p = [pressures_kpa[3 * s] * 10.0, pressures_kpa[3 * s + 1] * 10.0, pressures_kpa[3 * s + 2] * 10.0];
            if equilibrium_error(m.as_ref(), &l, &p) > self.threshold_mbar {
                self.control.target_m[3 * s..3 * s + 3].copy_from_slice(&l);
                adapted = true;
            }
        }
        if adapted {
            self.control.pid.reset();
        }
        self.control.act(lengths_m, dt, out_kpa);
        adapted
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Synthetic equilibria of a monotone, saturating segment: p_i = 900 tanh(4 (l_i − 0.17)/0.15) + 60 (l_i − l_j) …
    fn synthetic(trials: usize, noise: f64, seed: u64) -> Vec<Sample> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = vec![];
        for trial in 0..trials {
            for a in 0..5 {
                for b in 0..5 {
                    for c in 0..5 {
                        let l = [a, b, c].map(|k| 0.17 + 0.15 * k as f64 / 4.0 + noise * rng.random_range(-1.0..1.0));
                        let p = [0, 1, 2].map(|i| {
                            800.0 * ((l[i] - 0.17).max(0.0) / 0.15).powf(1.8) + 100.0 * (l[i] - (l[0] + l[1] + l[2]) / 3.0) / 0.15
                        });
                        out.push(Sample { trial, length_m: l, pressure_mbar: p });
                    }
                }
            }
        }
        out
    }

    #[test]
    fn linear_model_is_exact_on_linear_data() {
        let s: Vec<Sample> = (0..50)
            .map(|k| {
                let l = [0.2 + 0.001 * k as f64, 0.25 - 0.002 * (k % 7) as f64, 0.18 + 0.003 * (k % 5) as f64];
                Sample { trial: 0, length_m: l, pressure_mbar: [1000.0 * l[0] + 5.0, -300.0 * l[1] + 200.0 * l[2], 7.0] }
            })
            .collect();
        let m = LinearModel::fit(&s).unwrap();
        assert!(model_error(&m, &s) < 1e-8);
    }

    #[test]
    fn celm_beats_the_linear_model_and_keeps_its_constraints() {
        let data = synthetic(5, 0.002, 1);
        let (_, _, lm_te, _) = cross_validate(&data, LinearModel::fit).unwrap();
        let p = CelmParams::default();
        let (_, _, celm_te, _) = cross_validate(&data, |s| Celm::fit(s, &p)).unwrap();
        assert!(celm_te < 0.7 * lm_te, "CELM {celm_te:.1} mbar vs LM {lm_te:.1} mbar");
        let m = Celm::fit(&data, &p).unwrap();
        let probe: Vec<[f64; 3]> =
            (0..200).map(|k| [0.16 + 0.0009 * k as f64, 0.2 + 0.0004 * (k % 13) as f64, 0.3 - 0.0006 * (k % 17) as f64]).collect();
        assert!(m.min_own_slope(&probe) > 0.0, "monotone in its own chamber");
    }

    #[test]
    fn convergence_time_measures_the_last_exit_from_the_tube() {
        let times: Vec<f64> = (0..10).map(|k| k as f64).collect();
        let lengths: Vec<Vec<f64>> = [0.0, 0.5, 0.9, 1.02, 0.99, 1.0, 1.0, 1.0, 1.0, 1.0].iter().map(|x| vec![*x, 1.0]).collect();
        assert_eq!(convergence_time(&times, &lengths, &[1.0, 1.0], 0.03), Some(3.0));
        assert_eq!(convergence_time(&times, &lengths, &[1.0, 1.0], 0.005), Some(5.0));
        let never: Vec<Vec<f64>> = lengths.iter().map(|_| vec![0.0, 0.0]).collect();
        assert_eq!(convergence_time(&times, &never, &[1.0, 1.0], 0.1), None);
    }

    #[test]
    fn threshold_matches_the_papers_statistics() {
        // 25 resting errors with the paper's mean and standard deviation (44.4 ± 8.9 mbar).
        let errors: Vec<f64> =
            (0..25).map(|k| 44.4 + 8.9 * if k % 2 == 0 { 1.0 } else { -1.0 } * if k == 24 { 0.0 } else { 1.0 }).collect();
        let t = threshold_from_resting_errors(&errors);
        assert!((55.0..70.0).contains(&t), "T = {t}");
    }

    #[test]
    fn pid_integrates_and_differentiates() {
        let mut pid = Pid::new(1, 100.0, 10.0, 1.0);
        let mut out = [0.0];
        pid.update(&[0.01], 0.1, &mut out);
        assert!((out[0] - (1.0 + 0.01)).abs() < 1e-12);
        pid.update(&[0.02], 0.1, &mut out);
        assert!((out[0] - (2.0 + 0.03 + 0.1)).abs() < 1e-12);
    }
}
