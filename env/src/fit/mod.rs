//! Layer 9, system identification: fit a scenario's parameters to recorded logs (a rig's, or a
//! twin's) by replaying each log's commanded inputs through the twin and minimising the
//! weighted residuals of the measured signals (docs/fitting.md).
//!
//! - [`log`]: the logs (the column convention of `softpneu run`'s traces), checked against the
//!   model: a missing column, a NaN, a time that does not advance by the control period is a
//!   [`LogError`](crate::error::LogError) naming file, column and row.
//! - [`lm`]: box-constrained Levenberg–Marquardt with a central finite-difference Jacobian whose
//!   perturbed rollouts run in parallel (rayon), an optional Huber loss, and the covariance.
//! - [`fit`]: the whole procedure — several starts, confidence intervals, correlations,
//!   residual RMS per signal before and after, warnings for what the logs cannot identify.
//!
//! The replay runs the scenario with every candidate value as a dotted override
//! ([`crate::scenario::parse_override`]); delays, biases and quantisation are kept (and can be
//! fitted like any other field). What it predicts is the mean reading of the rig's sensors, so
//! the residuals are the rig's noise about that mean:
//!
//! - **open loop** (valve-mode logs: no controller reads a sensor), the replay is noise-free and
//!   a pressure reading is the expected reading of the rig's noisy quantised sensor,
//!   E[Q(x + n)] ([`expected_reading`]), smooth in the parameters where the quantised
//!   noise-free reading is a staircase;
//! - **commanded** (pressure-mode logs with the rig's valve log, [`Log::valves`]): the replay
//!   latches the on-times the rig's controller commanded ([`ValveScript::Replay`]), so it is
//!   open loop as above;
//! - **closed loop** (pressure-mode logs with on-off valves and no valve log: the embedded
//!   controller acts on the noisy readings), the noise-free twin is not the rig's mean: in and around the
//!   deadzone the controller's valve commands depend on the noise, so a noise-free replay
//!   fills, holds and limit-cycles differently and the fit moves the parameters to make up for
//!   it. The replay is then the mean over [`DEFAULT_NOISE_SAMPLES`] noise realisations of the
//!   pressure sensor the controller reads ([`replay_averaged`], one pack of the packed kernel),
//!   with the same realisations for every candidate (common random numbers), so the cost is a
//!   deterministic function of the parameters. Sensors no controller reads stay noise-free.
//!   That function is rough at small scales (each realisation's valve pulses move by a tick
//!   as the parameters do), so where the minimum falls depends on which realisations were
//!   drawn: the fit is repeated from its result on [`DEFAULT_REFITS`] independent sets of
//!   realisations, the estimate is the mean of the fits, and the intervals carry their spread
//!   ([`lm::Covariance::with_simulation_error`]).

pub mod judge;
pub mod lm;
pub mod log;

pub use log::{input_columns, Log, Signal};

use crate::error::{ArgumentError, Error, Result};
use crate::params::TomlField;
use crate::physics::pneumatics::valve::ValveScript;
use crate::scenario::{parse_override, Scenario};
use crate::sim::pack::{advance_pack, PackScratch, PACK};
use crate::sim::{step, Action, Model, State};
use nalgebra::DMatrix;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

/// The noise field of the sensor the embedded pressure controller reads: kept in an averaged
/// replay, zeroed in a noise-free one.
pub const FEEDBACK_NOISE_FIELD: &str = "pressure_sensor.noise_std_kpa";

/// The quantisation fields of the sensors no controller reads, zeroed in every replay: their
/// reading is predicted as the expected reading of the rig's noisy quantised sensor instead
/// ([`expected_reading`]; the IMU's as the unquantised angles, its 0.01° step being far below
/// its noise, where the expected reading is the angle).
pub const QUANTUM_FIELDS: &[&str] = &["imu.quantum_deg", "wire_sensor.quantum_mm", "force_sensor.quantum_n", "cable_sensor.quantum_mm"];

/// The noise fields of the sensors no controller reads, zeroed in every replay (their noise
/// does not change the trajectory, so the noise-free reading is their mean).
pub const NOISE_FIELDS: &[&str] =
    &["imu.noise_std_deg", "wire_sensor.noise_std_mm", "force_sensor.noise_std_n", "cable_sensor.noise_std_mm"];

/// The expected reading E[Q(x + n)] of a sensor that adds Gaussian noise n ~ N(0, σ²) to `x`
/// and rounds to multiples of `q` (the sampler's quantiser): Σ_k k q P((k − ½) q ≤ x + n <
/// (k + ½) q), each probability from the normal CDF. σ = 0 is the quantiser itself, q = 0 is x.
/// For σ ≳ q/2 it is x within a few per cent of q (the noise dithers the quantiser); for σ ≪ q
/// it is the staircase, smoothed over ±σ at each step.
pub fn expected_reading(x: f64, q: f64, sigma: f64) -> f64 {
    if q <= 0.0 {
        return x;
    }
    if sigma <= 0.0 {
        return (x / q).round() * q;
    }
    // Φ((k ± ½) q − x) / σ) = ½ erfc(−z/√2).
    let cdf = |b: f64| 0.5 * libm::erfc(-(b - x) / (sigma * std::f64::consts::SQRT_2));
    let reach = (8.0 * sigma / q).ceil() + 1.0;
    let centre = (x / q).round();
    let mut k = centre - reach;
    let mut sum = 0.0;
    while k <= centre + reach {
        sum += k * (cdf((k + 0.5) * q) - cdf((k - 0.5) * q));
        k += 1.0;
    }
    sum * q
}

/// The robust loss on the weighted residuals (in units of each signal's noise level).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// Ordinary least squares: ½ Σ r².
    Linear,
    /// Huber with threshold `c` (default [`HUBER_C`]): quadratic within ±c, linear beyond, so a
    /// few outliers (a glitching sensor, a bump on the rig) do not dominate the fit.
    Huber(f64),
}

/// The default Huber threshold, in noise standard deviations (95 % efficiency on Gaussian noise).
pub const HUBER_C: f64 = 1.345;

impl Loss {
    /// A loss by name: `linear` or `huber`.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "linear" => Ok(Loss::Linear),
            "huber" => Ok(Loss::Huber(HUBER_C)),
            _ => Err(ArgumentError::UnknownChoice {
                function: "fit".into(),
                argument: "loss".into(),
                value: name.into(),
                allowed: "linear, huber".into(),
            }
            .into()),
        }
    }

    /// The loss's name.
    pub fn name(&self) -> &'static str {
        match self {
            Loss::Linear => "linear",
            Loss::Huber(_) => "huber",
        }
    }
}

/// A parameter to fit: a dotted real-valued field and its box.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    /// The dotted field, e.g. `valve.conductance_lpm_bar` (see `softpneu params`).
    pub field: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl ParamSpec {
    /// Parses `FIELD` or `FIELD=LO..HI`; without a box, the field's documented range.
    pub fn parse(s: &str) -> Result<Self> {
        let (field, bounds) = match s.split_once('=') {
            Some((f, b)) => (f.trim(), Some(b.trim())),
            None => (s.trim(), None),
        };
        let row = Scenario::reference().into_iter().find(|r| r.path == field).ok_or_else(|| ArgumentError::UnknownChoice {
            function: "fit".into(),
            argument: "param".into(),
            value: field.into(),
            allowed: "a dotted field of `softpneu params`".into(),
        })?;
        let is_real = row.default.contains(['.', 'e', 'E']) && row.default.parse::<f64>().is_ok();
        if !is_real || row.range.is_empty() {
            return Err(ArgumentError::invalid(
                "fit",
                "param",
                format!("`{field}` (default {}) is not a real-valued field with a range", row.default),
            )
            .into());
        }
        if NOISE_FIELDS.contains(&field) {
            return Err(ArgumentError::invalid(
                "fit",
                "param",
                format!("`{field}`: a noise level is not fitted (the replay is noise-free; it sets the default weight)"),
            )
            .into());
        }
        let documented = parse_range(&row.range)
            .ok_or_else(|| ArgumentError::invalid("fit", "param", format!("`{field}`: unreadable documented range `{}`", row.range)))?;
        let (lo, hi) = match bounds {
            None => documented,
            Some(b) => {
                let bad = || ArgumentError::invalid("fit", "param", format!("`{s}`: the box is not of the form LO..HI"));
                let (a, c) = b.split_once("..").ok_or_else(bad)?;
                let lo: f64 = a.trim().parse().map_err(|_| bad())?;
                let hi: f64 = c.trim().parse().map_err(|_| bad())?;
                for x in [lo, hi] {
                    if !(x >= documented.0 && x <= documented.1) {
                        return Err(ArgumentError::out_of_range(
                            "fit",
                            &format!("param {field} bound"),
                            x,
                            documented.0,
                            documented.1,
                            &row.unit,
                        )
                        .into());
                    }
                }
                if lo >= hi {
                    return Err(
                        ArgumentError::invalid("fit", "param", format!("`{s}`: lower bound {lo} is not below upper bound {hi}")).into()
                    );
                }
                (lo, hi)
            }
        };
        Ok(Self { field: field.into(), lo, hi })
    }
}

/// `"0 … 1"` → (0, 1).
fn parse_range(s: &str) -> Option<(f64, f64)> {
    let (a, b) = s.split_once('…')?;
    Some((a.trim().parse().ok()?, b.trim().parse().ok()?))
}

/// Options of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Number of starts: the first at the scenario's values, the others drawn uniformly in the
    /// box (log-uniformly where the box spans two decades or more of positive values) from `seed`.
    pub starts: usize,
    /// Seed of the starts' draws and of the replay's reset.
    pub seed: u64,
    /// The loss.
    pub loss: Loss,
    /// Per-signal weights by name (`pressure_meas_0_kpa`, `imu_u_deg`, …), replacing the default
    /// 1 / the sensor's noise standard deviation.
    pub weights: Vec<(String, f64)>,
    /// Iterations per start at most.
    pub max_iterations: usize,
    /// Parametric bootstrap replicates (0: none): logs simulated from the fitted twin with its
    /// sensors' noise, each refitted, for a percentile interval beside the linearised one
    /// ([`FittedParam::ci95_bootstrap`]). At most [`MAX_BOOTSTRAP`].
    pub bootstrap: usize,
    /// Whether a single start (`starts` = 1) whose end looks like a local minimum
    /// ([`judge::trouble`]) is followed by [`AUTO_STARTS`] drawn ones.
    pub auto_starts: bool,
    /// Refits of an averaged replay, each on its own independent set of noise realisations
    /// (module docs): `None` chooses ([`DEFAULT_REFITS`] where the replay is averaged over
    /// closed-loop logs, else 0). The estimate is the mean of the fit and its refits. At most
    /// [`MAX_REFITS`].
    pub refits: Option<usize>,
    /// Noise realisations the replay averages over (module docs): `None` chooses
    /// ([`noise_samples_for`]: [`DEFAULT_NOISE_SAMPLES`] for closed-loop logs, 0 for open-loop
    /// ones); `Some(0)` is the noise-free replay; at most [`MAX_NOISE_SAMPLES`].
    pub noise_samples: Option<usize>,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            starts: 1,
            seed: 0,
            loss: Loss::Linear,
            weights: Vec::new(),
            max_iterations: 30,
            auto_starts: true,
            noise_samples: None,
            refits: None,
            bootstrap: 0,
        }
    }
}

/// Most parametric bootstrap replicates.
pub const MAX_BOOTSTRAP: usize = 1000;

/// Starts drawn after a single start that ended in what looks like a local minimum.
pub const AUTO_STARTS: usize = 5;

/// Noise realisations of a closed-loop replay by default: one pack of the packed kernel, so
/// they cost about as much as two or three single replays.
pub const DEFAULT_NOISE_SAMPLES: usize = PACK;

/// Runs of the closed loop, beyond the averaged ones, from which an averaged replay's intervals
/// estimate how far one run strays from the mean (eight packs of the packed kernel, once per
/// fit).
pub const SPREAD_REALISATIONS: usize = 8 * PACK;

/// Most noise realisations a replay may average over.
pub const MAX_NOISE_SAMPLES: usize = 1024;

/// Refits of an averaged replay by default (each from the fit's result, on its own set of
/// realisations): on the bench the estimate moves by 0.35–1.1 standard errors from one set to
/// another, so the mean of four sets halves that and their spread measures it.
pub const DEFAULT_REFITS: usize = 3;

/// Most refits of an averaged replay.
pub const MAX_REFITS: usize = 64;

/// The mean of the refits' estimates (the fit's own first; at least one). With delays
/// (index, sample rate), the mean over the estimates whose delays sit on the instants most of
/// them chose (the fit's own instants on a tie): a delay stays on a sample instant, and the
/// fields correlated with it are averaged over estimates that share it.
fn mean_estimate(estimates: &[Vec<f64>], delays: &[(usize, f64)]) -> Vec<f64> {
    let instants = |x: &[f64]| -> Vec<i64> { delays.iter().map(|&(i, rate)| (x[i] * rate).round() as i64).collect() };
    let count = |k: &[i64]| estimates.iter().filter(|x| instants(x) == k).count();
    let own = instants(&estimates[0]);
    let modal = estimates.iter().map(|x| instants(x)).fold(own, |best, k| if count(&k) > count(&best) { k } else { best });
    let chosen: Vec<&Vec<f64>> = estimates.iter().filter(|x| instants(x) == modal).collect();
    (0..estimates[0].len()).map(|i| chosen.iter().map(|x| x[i]).sum::<f64>() / chosen.len() as f64).collect()
}

/// The seed of refit `j`'s noise realisations (j ≥ 1; refit 0 is the fit itself, on `seed`).
fn refit_seed(seed: u64, j: u64) -> u64 {
    seed ^ j.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// Rows of a log per sample of `s`'s sensor: the log's row rate over the sensor's rate, at
/// least 1 (a 50 Hz cable sensor in a 100 Hz log: 2).
fn held_rows(s: &Signal, model: &Model) -> f64 {
    (1.0 / model.control_period_s() / s.rate_hz(model)).max(1.0)
}

/// Whether a log is replayed through the twin's embedded controller acting on its noisy
/// readings: pressure mode on on-off valves, without the rig's valve log (proportional valves
/// regulate without the sensor; valve mode and a valve log drive the valves open loop).
fn closed_loop(model: &Model, log: &Log) -> bool {
    model.scenario.params.valve_kind == crate::physics::pneumatics::valve::ValveKind::OnOff
        && log.mode == crate::physics::pneumatics::controller::ActionMode::Pressure
        && log.valves.is_none()
}

/// The noise realisations [`fit`] averages over for `logs` on `model` when the options leave
/// it open: [`DEFAULT_NOISE_SAMPLES`] when some log is closed loop (pressure mode with on-off
/// valves, whose embedded controller reads a noisy pressure sensor, and no valve log), else 0.
pub fn noise_samples_for(model: &Model, logs: &[Log]) -> usize {
    let closed = logs.iter().any(|l| closed_loop(model, l));
    if closed && model.scenario.params.pressure_sensor.noise_std_kpa > 0.0 {
        DEFAULT_NOISE_SAMPLES
    } else {
        0
    }
}

/// A fitted parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedParam {
    /// The dotted field.
    pub field: String,
    /// The fitted value.
    pub value: f64,
    /// The scenario's value (the first start).
    pub initial: f64,
    /// The box.
    pub lo: f64,
    /// The box.
    pub hi: f64,
    /// Standard error, √(σ²(JᵀJ)⁻¹)ᵢᵢ.
    pub std: f64,
    /// 95 % confidence interval, value ± 1.96 std (a delay's widened by one sample period
    /// below; a flat parameter's is its box).
    pub ci95: [f64; 2],
    /// The parametric bootstrap's 95 % interval (the 2.5 and 97.5 percentiles of the refitted
    /// values), when asked for ([`FitOptions::bootstrap`]).
    pub ci95_bootstrap: Option<[f64; 2]>,
}

/// Residual RMS of one signal over all logs, in its unit.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalFit {
    /// The signal's name.
    pub name: String,
    /// Its unit.
    pub unit: String,
    /// The weight its residuals had (1 / unit).
    pub weight: f64,
    /// RMS of simulated − measured at the scenario's values.
    pub rms_before: f64,
    /// RMS at the fitted values.
    pub rms_after: f64,
}

/// One log's measured and simulated signals before and after (for the overlays).
#[derive(Debug, Clone, PartialEq)]
pub struct Overlay {
    /// The log's file.
    pub file: String,
    /// Its times.
    pub time_s: Vec<f64>,
    /// Per signal: measured and simulated.
    pub signals: Vec<OverlaySignal>,
}

/// One signal of an [`Overlay`].
#[derive(Debug, Clone, PartialEq)]
pub struct OverlaySignal {
    /// The signal's name.
    pub name: String,
    /// Its unit.
    pub unit: String,
    /// The log's values.
    pub measured: Vec<f64>,
    /// The twin's at the scenario's values.
    pub before: Vec<f64>,
    /// The twin's at the fitted values.
    pub after: Vec<f64>,
}

/// What one start reached.
#[derive(Debug, Clone, PartialEq)]
pub struct StartResult {
    /// The start's values.
    pub from: Vec<f64>,
    /// Where it ended.
    pub to: Vec<f64>,
    /// Its final cost.
    pub cost: f64,
    /// LM iterations.
    pub iterations: usize,
}

/// The result of [`fit`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitResult {
    /// The fitted parameters, in the order asked.
    pub params: Vec<FittedParam>,
    /// Correlation matrix of the estimates (NaN where a parameter is not identified).
    pub correlation: Vec<Vec<f64>>,
    /// Residual RMS per signal.
    pub signals: Vec<SignalFit>,
    /// The loss.
    pub loss: Loss,
    /// Cost at the scenario's values and at the fit.
    pub cost_before: f64,
    /// Cost at the fit.
    pub cost_after: f64,
    /// σ² = SSR / (N − p) of the weighted residuals at the fit (1 if the weights are the true noise).
    pub sigma2: f64,
    /// Condition number of the scaled JᵀJ (over the parameters that are not flat).
    pub condition: f64,
    /// Number of residuals N.
    pub residuals: usize,
    /// Rollouts of the twin (one per log, parameter vector and noise realisation).
    pub rollouts: u64,
    /// Noise realisations each replay averaged over (0: noise-free; module docs).
    pub noise_samples: usize,
    /// Logs replayed on their valve logs (the rig's latched valve commands).
    pub commanded: usize,
    /// Closed-loop logs replayed through the twin's own controller (pressure mode, no valve log).
    pub closed: usize,
    /// Each signal's residual autocorrelation at the fit, at the lag of its sensor's independent
    /// samples: (name, lag in rows, value) ([`judge::residual_autocorrelation`]).
    pub autocorrelation: Vec<(String, usize, f64)>,
    /// Runs of the closed loop the intervals' spread term was estimated from (0: the replay is
    /// deterministic, open loop or on a valve log; [`SPREAD_REALISATIONS`] in an averaged one).
    pub realisations: usize,
    /// Per parameter, the factor the closed loop's run-to-run spread and the refits' spread
    /// widened its standard error by (1 without them; [`lm::Covariance::with_realisations`],
    /// [`lm::Covariance::with_simulation_error`]).
    pub spread_widening: Vec<(String, f64)>,
    /// An averaged replay's estimates on independent sets of noise realisations, the fit's own
    /// first ([`FitOptions::refits`]; empty without refits, or when every refit diverged): the
    /// reported values are their mean, and `cost_after`, the residuals, the signals' RMS and the
    /// overlays are the fit's realisations' at that mean; `sigma2`, `condition`, `curvature`
    /// and the Jacobian the intervals come from are the fit's own minimum's (the first row).
    pub refits: Vec<Vec<f64>>,
    /// Distinct minima the starts ended in.
    pub basins: usize,
    /// Per parameter checked, the cost's rise 2 standard errors below and above the fit over
    /// the rise the linearised interval predicts (1 for a parabola; [`judge::curvature_warning`]).
    pub curvature: Vec<(String, [f64; 2])>,
    /// Every start's outcome.
    pub starts: Vec<StartResult>,
    /// Parameters the logs cannot identify, and why.
    pub warnings: Vec<String>,
    /// The logs' signals, measured and simulated before and after.
    pub overlays: Vec<Overlay>,
}

/// The replay of a set of logs through a scenario with candidate parameter values.
pub struct Problem<'a> {
    base: String,
    label: String,
    extra: Vec<(String, toml::Value)>,
    params: &'a [ParamSpec],
    logs: &'a [Log],
    weights: Vec<Vec<f64>>,
    seed: u64,
    rollouts: AtomicU64,
    /// Told of each rollout, and polled within it; an `Err` stops the fit.
    progress: crate::error::Progress<'a>,
    /// The rig's pressure quantum and noise (kPa) when the replay predicts the expected reading
    /// ([`expected_reading`]; valve-mode logs), else None (the quantised noise-free reading).
    pressure_expect: Option<(f64, f64)>,
    /// The rig's quantum and noise of each signal of the logs that does not feed back (wire,
    /// cables, force), whose replayed reading is their expected reading.
    spreads: Vec<(Signal, f64, f64)>,
    /// Noise realisations averaged over (0: the noise-free replay).
    samples: usize,
    /// The overrides that quiet the replay ([`quiet_overrides`]).
    quiet: Vec<(String, toml::Value)>,
}

/// The overrides that zero the noise and quantum of the sensors no controller reads (and the
/// controller's noise in a noise-free replay, the pressure quantum where the replay predicts the
/// expected reading), for the sensors `scenario`'s rig has: an override of a field it does not
/// read is refused.
fn quiet_overrides(scenario: &Scenario, samples: usize, pressure_expect: bool) -> Result<Vec<(String, toml::Value)>> {
    let noise = NOISE_FIELDS.iter().chain((samples == 0).then_some(&FEEDBACK_NOISE_FIELD));
    let quantum = pressure_expect.then_some(&"pressure_sensor.quantum_kpa").into_iter().chain(QUANTUM_FIELDS);
    noise.chain(quantum).filter(|f| scenario.reads(f)).map(|f| parse_override(&format!("{f}=0.0"))).collect()
}

impl<'a> Problem<'a> {
    /// The twin with `values` for the parameters (the noise of sensors that do not feed back
    /// off, and the controller's too in a noise-free replay), as a model.
    pub fn model(&self, values: &[f64]) -> Result<Model> {
        let mut ov = self.extra.clone();
        ov.extend(self.quiet.iter().cloned());
        for (p, v) in self.params.iter().zip(values) {
            ov.push(parse_override(&format!("{}={v:?}", p.field))?);
        }
        Model::new(Scenario::from_toml_str(&self.base, &self.label, Path::new("."), &ov)?)
    }

    /// The twin with `values` for the parameters as the rig would be: every sensor's noise and
    /// quantum as the scenario has them (the parametric bootstrap's).
    pub fn rig_model(&self, values: &[f64]) -> Result<Model> {
        let mut ov = self.extra.clone();
        for (p, v) in self.params.iter().zip(values) {
            ov.push(parse_override(&format!("{}={v:?}", p.field))?);
        }
        Model::new(Scenario::from_toml_str(&self.base, &self.label, Path::new("."), &ov)?)
    }

    /// The same replay of other logs (of the same rig and experiments: the weights are kept).
    fn with_logs<'b>(&'b self, logs: &'b [Log]) -> Problem<'b> {
        self.derived(logs, self.seed)
    }

    /// The same problem replayed on the noise realisations of `seed` (an averaged replay's
    /// refit; its rollouts counted apart).
    fn with_seed(&self, seed: u64) -> Problem<'_> {
        self.derived(self.logs, seed)
    }

    fn derived<'b>(&'b self, logs: &'b [Log], seed: u64) -> Problem<'b> {
        Problem {
            base: self.base.clone(),
            label: self.label.clone(),
            extra: self.extra.clone(),
            params: self.params,
            logs,
            weights: self.weights.clone(),
            seed,
            rollouts: AtomicU64::new(0),
            progress: self.progress,
            pressure_expect: self.pressure_expect,
            spreads: self.spreads.clone(),
            samples: self.samples,
            quiet: self.quiet.clone(),
        }
    }

    /// The simulated signals of every log at `values`.
    pub fn simulate(&self, values: &[f64]) -> Result<Vec<Vec<Vec<f64>>>> {
        let model = self.model(values)?;
        let n = (self.logs.len() * self.samples.max(1)) as u64;
        self.rollouts.fetch_add(n, Ordering::Relaxed);
        (self.progress)(n)?;
        let sims: Vec<Vec<Vec<f64>>> = self
            .logs
            .par_iter()
            .map(|log| match self.samples {
                0 => replay_with(&model, log, self.seed, self.progress),
                m => replay_averaged(&model, log, self.seed, m, self.progress),
            })
            .collect::<Result<_>>()?;
        Ok(sims
            .into_iter()
            .zip(self.logs)
            .map(|(mut sim, log)| {
                self.expected_readings(log, &mut sim);
                sim
            })
            .collect())
    }

    /// Replaces each replayed signal of `log` that stands for a noisy quantised sensor by that
    /// sensor's expected reading ([`expected_reading`]).
    fn expected_readings(&self, log: &Log, sim: &mut [Vec<f64>]) {
        for ((s, _), v) in log.signals.iter().zip(sim.iter_mut()) {
            let spread = match s {
                Signal::Pressure(_) => self.pressure_expect,
                _ => self.spreads.iter().find(|(t, _, _)| t == s).map(|&(_, q, sigma)| (q, sigma)),
            };
            if let Some((q, sigma)) = spread {
                v.iter_mut().for_each(|x| *x = expected_reading(*x, q, sigma));
            }
        }
    }

    /// In an averaged replay, `count` further noise realisations at `values` (env indices after
    /// the averaged ones, so independent of them), each as its weighted deviation from their
    /// mean in the residual vector's layout: samples of how far one run of the closed loop
    /// strays from the mean run, which a rig's log strays as well ([`lm::Covariance::with_realisations`]).
    /// A run's pressures are the chambers' true pressures, not the sensor's readings: the
    /// readings' own white noise is the residuals' σ² already. The logs that are not closed
    /// loop (valve mode, or on their valve log) do not stray: their deviations are 0.
    pub fn realisation_deviations(&self, values: &[f64], count: usize, nominal: &Model) -> Result<Vec<Vec<f64>>> {
        let model = self.model(values)?;
        let first = self.samples as u64;
        let closed: Vec<bool> = self.logs.iter().map(|l| closed_loop(nominal, l)).collect();
        let n = (closed.iter().filter(|c| **c).count() * count) as u64;
        self.rollouts.fetch_add(n, Ordering::Relaxed);
        (self.progress)(n)?;
        let truth = |s: &Signal, o: &crate::sim::StepOutput| match s {
            Signal::Pressure(i) => o.pressure_kpa[*i],
            _ => s.of(o),
        };
        let each: Vec<Option<Vec<Vec<Vec<f64>>>>> = self
            .logs
            .par_iter()
            .zip(&closed)
            .map(|(log, &closed)| {
                if !closed {
                    return Ok(None);
                }
                let mut runs = replay_each(&model, log, self.seed, first..first + count as u64, truth, self.progress)?;
                for run in runs.iter_mut() {
                    self.expected_readings(log, run);
                }
                Ok(Some(runs))
            })
            .collect::<Result<_>>()?;
        let mut dev = vec![Vec::new(); count];
        for ((runs, log), w) in each.iter().zip(self.logs).zip(&self.weights) {
            for (k, w) in w.iter().enumerate() {
                for row in 0..log.len() {
                    let Some(runs) = runs else {
                        dev.iter_mut().for_each(|d| d.push(0.0));
                        continue;
                    };
                    let mean = runs.iter().map(|r| r[k][row]).sum::<f64>() / count as f64;
                    for (d, r) in dev.iter_mut().zip(runs) {
                        d.push(w * (r[k][row] - mean));
                    }
                }
            }
        }
        Ok(dev)
    }

    /// The weighted residual vector at `values` (every log, signal and row, in that order).
    pub fn residuals(&self, values: &[f64]) -> Result<Vec<f64>> {
        let sim = self.simulate(values)?;
        let mut r = Vec::new();
        for ((log, s), w) in self.logs.iter().zip(&sim).zip(&self.weights) {
            for (((_, meas), simulated), w) in log.signals.iter().zip(s).zip(w) {
                r.extend(meas.iter().zip(simulated).map(|(m, x)| w * (x - m)));
            }
        }
        Ok(r)
    }
}

/// Steps of a replay between two polls of the fit's progress (1 s of a 10 ms log).
pub const POLL_STEPS: usize = 100;

/// Replays one log's inputs through `model` from a reset with `seed`: each signal per row.
pub fn replay(model: &Model, log: &Log, seed: u64) -> Result<Vec<Vec<f64>>> {
    replay_with(model, log, seed, &crate::error::no_progress)
}

/// [`replay`], polling `progress` (with 0 units) every [`POLL_STEPS`] steps.
pub fn replay_with(model: &Model, log: &Log, seed: u64, progress: crate::error::Progress<'_>) -> Result<Vec<Vec<f64>>> {
    let mut state = start(model, log, seed, 0)?;
    let mut out: Vec<Vec<f64>> = log.signals.iter().map(|_| Vec::with_capacity(log.len())).collect();
    for (k, input) in log.inputs.iter().enumerate() {
        if k % POLL_STEPS == POLL_STEPS - 1 {
            progress(0)?;
        }
        let action = log.action(input);
        let o = step(model, &mut state, &action)?;
        for ((s, _), v) in log.signals.iter().zip(out.iter_mut()) {
            v.push(s.of(&o));
        }
    }
    Ok(out)
}

/// A replay's state at rest: a reset, latching the log's valve commands if it has them.
fn start(model: &Model, log: &Log, seed: u64, env_index: u64) -> Result<State> {
    let mut state = model.reset(seed, env_index)?;
    if let Some(on) = &log.valves {
        state.pneu.script = Some(Box::new(ValveScript::Replay(on.clone())));
    }
    Ok(state)
}

/// The q-quantile of sorted values, interpolating linearly between order statistics.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    let at = q * (sorted.len() - 1) as f64;
    let (k, f) = (at.floor() as usize, at - at.floor());
    if k + 1 < sorted.len() {
        sorted[k] + f * (sorted[k + 1] - sorted[k])
    } else {
        sorted[k]
    }
}

/// A log as the twin `rig` (its sensors' noise on) would record it under `log`'s inputs from a
/// reset with `seed` and env index `index`: its measured signals, and its controller's valve
/// log where `log` has one. For the parametric bootstrap.
fn synthesize(rig: &Model, log: &Log, seed: u64, index: u64) -> Result<Log> {
    let mut st = rig.reset(seed, index)?;
    if log.valves.is_some() {
        st.pneu.script = Some(Box::new(ValveScript::Record(Vec::new())));
    }
    let mut signals: Vec<(Signal, Vec<f64>)> = log.signals.iter().map(|(s, _)| (*s, Vec::with_capacity(log.len()))).collect();
    for input in &log.inputs {
        let action = log.action(input);
        let o = step(rig, &mut st, &action)?;
        for (s, v) in signals.iter_mut() {
            v.push(s.of(&o));
        }
    }
    let valves = match st.pneu.script.take().map(|b| *b) {
        Some(ValveScript::Record(on)) => Some(on.into()),
        _ => None,
    };
    Ok(Log {
        file: format!("{} (bootstrap)", log.file),
        time_s: log.time_s.clone(),
        inputs: log.inputs.clone(),
        signals,
        mode: log.mode,
        valves,
    })
}

/// The reset seed of an averaged replay's noise realisations for the fit's `seed`: apart from
/// the streams of `softpneu run --seed` with the same number, so a twin's log is not replayed
/// with its own noise.
pub fn noise_seed(seed: u64) -> u64 {
    seed ^ 0x6a09_e667_f3bc_c909
}

/// [`replay_with`] averaged over `samples` noise realisations (module docs): realisation j
/// starts from a reset with the fit's noise seed and env index j, and the realisations step as
/// the lanes of packs ([`advance_pack`]), bit for bit as each would alone. The same `seed`
/// gives the same realisations for every model, so the mean is a deterministic function of
/// the model's parameters.
pub fn replay_averaged(model: &Model, log: &Log, seed: u64, samples: usize, progress: crate::error::Progress<'_>) -> Result<Vec<Vec<f64>>> {
    if samples == 0 {
        return Err(ArgumentError::out_of_range("replay_averaged", "samples", 0.0, 1.0, MAX_NOISE_SAMPLES as f64, "").into());
    }
    let mut out: Vec<Vec<f64>> = log.signals.iter().map(|_| Vec::with_capacity(log.len())).collect();
    let scale = 1.0 / samples as f64;
    replay_realisations(model, log, seed, 0..samples as u64, progress, |j, o| {
        for ((s, _), v) in log.signals.iter().zip(out.iter_mut()) {
            if j == 0 {
                v.push(0.0);
            }
            let last = v.last_mut().expect("pushed");
            *last += s.of(o);
            if j + 1 == samples {
                *last *= scale;
            }
        }
    })?;
    Ok(out)
}

/// Each of the noise realisations `indices` of a log's replay, not averaged: realisation j
/// from a reset with the fit's noise seed and env index j, as in [`replay_averaged`]. Per
/// realisation, each signal per row, as `value` reads it from the step's output
/// ([`Signal::of`] for the readings).
pub fn replay_each(
    model: &Model,
    log: &Log,
    seed: u64,
    indices: std::ops::Range<u64>,
    value: impl Fn(&Signal, &crate::sim::StepOutput) -> f64,
    progress: crate::error::Progress<'_>,
) -> Result<Vec<Vec<Vec<f64>>>> {
    let mut out: Vec<Vec<Vec<f64>>> =
        indices.clone().map(|_| log.signals.iter().map(|_| Vec::with_capacity(log.len())).collect()).collect();
    replay_realisations(model, log, seed, indices, progress, |j, o| {
        for ((s, _), v) in log.signals.iter().zip(out[j].iter_mut()) {
            v.push(value(s, o));
        }
    })?;
    Ok(out)
}

/// Steps the realisations `indices` of a log's replay as the lanes of packs ([`advance_pack`],
/// bit for bit as each would alone) and hands each row's observation of realisation j (its
/// position in `indices`), in order, to `record`.
fn replay_realisations(
    model: &Model,
    log: &Log,
    seed: u64,
    indices: std::ops::Range<u64>,
    progress: crate::error::Progress<'_>,
    mut record: impl FnMut(usize, &crate::sim::StepOutput),
) -> Result<()> {
    let mut states: Vec<State> = indices.map(|j| start(model, log, noise_seed(seed), j)).collect::<Result<_>>()?;
    let mut scratch = PackScratch::default();
    for (k, input) in log.inputs.iter().enumerate() {
        if k % POLL_STEPS == POLL_STEPS - 1 {
            progress(0)?;
        }
        let action = log.action(input);
        model.validate_action(&action)?;
        for chunk in states.chunks_mut(PACK) {
            let mut lanes: [Option<(&mut State, Action<'_>)>; PACK] = Default::default();
            for (lane, st) in lanes.iter_mut().zip(chunk.iter_mut()) {
                *lane = Some((st, action));
            }
            let mut results: [Result<()>; PACK] = std::array::from_fn(|_| Ok(()));
            advance_pack(model, &mut lanes, &mut results, &mut scratch);
            results.into_iter().collect::<Result<Vec<()>>>()?;
        }
        for (j, st) in states.iter().enumerate() {
            record(j, &model.observe(st));
        }
    }
    Ok(())
}

/// The sample rate of the sensor a `*.delay_s` field delays (`<table>.rate_hz`), if it is one.
fn delay_rate(p: &ParamSpec, scenario: &Scenario) -> Option<f64> {
    let table = p.field.strip_suffix(".delay_s")?;
    let mut params = scenario.params.clone();
    params.f64_at(&[table, "rate_hz"]).map(|r| *r)
}

/// The finite-difference step of a parameter at `x`: 5 % of its magnitude and at least 2 % of
/// its box (the twin's residuals are not smooth at small scales: quantised readings, valve
/// pulses that start a substep earlier or later), and for a sensor delay at least one sample
/// period of that sensor (the reading is a staircase in the delay); at most a tenth of the box.
fn fd_step(p: &ParamSpec, x: f64, rate: Option<f64>) -> f64 {
    let width = p.hi - p.lo;
    let mut h = (5e-2 * x.abs()).max(2e-2 * width);
    if let Some(rate) = rate {
        h = h.max(1.0 / rate);
    }
    h.min(0.1 * width)
}

/// Moves each delay parameter of `sol` to the best of the sample instants k / rate near it (the
/// cost is constant between two of them, so LM's continuous steps cannot settle it). The three
/// instants nearest the continuous estimate are each tried with the other parameters refitted
/// around the fixed delay (a delay one sample off is otherwise partly absorbed by a correlated
/// parameter, a tube's length for instance, and the cheaper of the unrefitted instants is the
/// wrong one); farther instants are tried as they stand.
#[allow(clippy::too_many_arguments)]
fn snap_delays(
    problem: &Problem,
    sol: &mut lm::Solution,
    delays: &[(usize, f64)],
    lo: &[f64],
    hi: &[f64],
    steps: &(dyn Fn(&[f64]) -> Vec<f64> + Sync),
    loss: Loss,
    max_iterations: usize,
) -> Result<()> {
    for &(i, rate) in delays {
        let k0 = (sol.x[i] * rate).round() as i64;
        let instants: Vec<(i64, f64)> =
            (k0 - 3..=k0 + 3).map(|k| (k, k as f64 / rate)).filter(|(_, d)| *d >= lo[i] && *d <= hi[i]).collect();
        // Without another parameter there is nothing to refit.
        let refit = sol.x.len() > 1;
        let free = |v: &[f64]| -> Vec<f64> { v.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, x)| *x).collect() };
        let with = |y: &[f64], d: f64| -> Vec<f64> {
            let mut x = y.to_vec();
            x.insert(i, d);
            x
        };
        let tried: Vec<Option<lm::Solution>> = instants
            .par_iter()
            .map(|&(k, d)| {
                if refit && (k - k0).abs() <= 1 {
                    let f = |y: &[f64]| problem.residuals(&with(y, d));
                    let st = |y: &[f64]| free(&steps(&with(y, d)));
                    lm::solve(&f, &free(&sol.x), &free(lo), &free(hi), &st, loss, max_iterations)
                        .ok()
                        .map(|s| lm::Solution { x: with(&s.x, d), ..s })
                } else {
                    let x = with(&free(&sol.x), d);
                    problem.residuals(&x).ok().map(|r| lm::Solution { cost: lm::cost(&r, loss), x, r, iterations: 0 })
                }
            })
            .collect();
        for t in tried.into_iter().flatten() {
            // `<=`: the sample instant of the current delay's own class costs the same.
            if t.cost <= sol.cost {
                *sol = lm::Solution { iterations: sol.iterations + t.iterations, ..t };
            }
        }
    }
    Ok(())
}

/// Fits `params` of `scenario` to `logs` (read with [`Log::read_csv`] or [`Log::from_trace`]
/// against a model of the same scenario); `overrides` are applied to every replay (as the
/// scenario's own `--set`s).
pub fn fit(
    scenario: &Scenario,
    overrides: &[(String, toml::Value)],
    logs: &[Log],
    params: &[ParamSpec],
    opts: &FitOptions,
) -> Result<FitResult> {
    fit_inner(scenario, overrides, logs, params, opts, &crate::error::no_progress)
}

/// [`fit`] that the caller can stop: the fit runs on a thread of its own (its rollouts on the
/// rayon pool, as in [`fit`]) while the calling thread calls `progress` every 20 ms; an `Err`
/// from it stops every rollout within [`POLL_STEPS`] replay steps and is returned. `progress`
/// is only ever called on the calling thread (the Python binding's Ctrl-C check must run there).
pub fn fit_with(
    scenario: &Scenario,
    overrides: &[(String, toml::Value)],
    logs: &[Log],
    params: &[ParamSpec],
    opts: &FitOptions,
    progress: crate::error::Progress<'_>,
) -> Result<FitResult> {
    use std::sync::atomic::AtomicBool;
    let stop = AtomicBool::new(false);
    let stopped = |_: u64| if stop.load(Ordering::Relaxed) { Err(Error::Interrupted { during: "fit".into() }) } else { Ok(()) };
    std::thread::scope(|s| {
        let work = s.spawn(|| fit_inner(scenario, overrides, logs, params, opts, &stopped));
        while !work.is_finished() {
            if let Err(e) = progress(0) {
                stop.store(true, Ordering::Relaxed);
                let _ = work.join();
                return Err(e);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        work.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic))
    })
}

/// The fit itself, step by step; `progress` is told of each rollout and polled every
/// [`POLL_STEPS`] steps.
fn fit_inner(
    scenario: &Scenario,
    overrides: &[(String, toml::Value)],
    logs: &[Log],
    params: &[ParamSpec],
    opts: &FitOptions,
    progress: crate::error::Progress<'_>,
) -> Result<FitResult> {
    check_request(scenario, params, logs, opts)?;
    let nominal = Model::new(scenario.clone())?;
    let initial = initial_values(scenario, params)?;
    let (weights, n_eff) = signal_weights(logs, opts, &nominal)?;
    let ps = &nominal.scenario.params.pressure_sensor;
    let pressure_expect =
        (!logs.iter().any(|l| closed_loop(&nominal, l)) && ps.quantum_kpa > 0.0).then_some((ps.quantum_kpa, ps.noise_std_kpa));
    if opts.bootstrap > MAX_BOOTSTRAP {
        return Err(ArgumentError::out_of_range("fit", "bootstrap", opts.bootstrap as f64, 0.0, MAX_BOOTSTRAP as f64, "").into());
    }
    let samples = opts.noise_samples.unwrap_or_else(|| noise_samples_for(&nominal, logs));
    if samples > MAX_NOISE_SAMPLES {
        return Err(ArgumentError::out_of_range("fit", "noise_samples", samples as f64, 0.0, MAX_NOISE_SAMPLES as f64, "").into());
    }
    let averaged = samples > 0 && logs.iter().any(|l| closed_loop(&nominal, l));
    let refits = opts.refits.unwrap_or(if averaged { DEFAULT_REFITS } else { 0 });
    if refits > MAX_REFITS {
        return Err(ArgumentError::out_of_range("fit", "refits", refits as f64, 0.0, MAX_REFITS as f64, "").into());
    }
    if refits > 0 && !averaged {
        return Err(ArgumentError::invalid(
            "fit",
            "refits",
            format!(
                "{refits} refits asked for, but this replay is deterministic: refits repeat the averaged replay of closed-loop \
                 logs (pressure mode, on-off valves, no valve log) on other noise realisations, and these logs' replay does not \
                 depend on them; give 0"
            ),
        )
        .into());
    }
    let mut spreads: Vec<(Signal, f64, f64)> = Vec::new();
    for (s, _) in logs.iter().flat_map(|l| l.signals.iter()) {
        if matches!(s, Signal::Wire | Signal::Cable(_) | Signal::Force(_)) && !spreads.iter().any(|(t, _, _)| t == s) {
            spreads.push((*s, s.quantum(&nominal), s.noise(&nominal).0));
        }
    }
    let problem = Problem {
        quiet: quiet_overrides(scenario, samples, pressure_expect.is_some())?,
        pressure_expect,
        spreads,
        samples,
        base: scenario.to_resolved_toml(),
        label: scenario.file.clone(),
        extra: overrides.to_vec(),
        params,
        logs,
        weights,
        seed: opts.seed,
        rollouts: AtomicU64::new(0),
        progress,
    };
    let search = Search::new(&problem, scenario, opts);
    let cost_before = lm::cost(&problem.residuals(&initial)?, opts.loss);
    let mut warnings = Vec::new();
    let (best, results) = search.multistart(&initial, &nominal, n_eff, &mut warnings)?;
    let (best, cov, checks, jac) = search.polish(best, n_eff)?;
    // An averaged replay's minimum depends on the realisations drawn: the estimate is the mean
    // of the fit and its refits on independent sets, and their spread enters the intervals.
    let estimates = if refits > 0 { search.refit(&best, refits, &mut warnings)? } else { Vec::new() };
    let best = if estimates.len() > 1 {
        let x = mean_estimate(&estimates, &search.delays);
        let r = problem.residuals(&x)?;
        lm::Solution { cost: lm::cost(&r, opts.loss), x, r, iterations: best.iterations }
    } else {
        best
    };
    // An averaged replay: the rig's log is one run of a stochastic closed loop, so the intervals
    // carry how far one run strays from the mean one (lm::Covariance::with_realisations).
    let unwidened = cov.clone();
    let mean_of = if estimates.len() > 1 { None } else { Some(samples) };
    let (cov, realisations) = if averaged {
        match problem.realisation_deviations(&best.x, SPREAD_REALISATIONS, &nominal) {
            Ok(deviations) => (cov.with_realisations(&jac, &deviations, mean_of).0, SPREAD_REALISATIONS),
            // A run that diverges costs the intervals their spread, not the fit its result.
            Err(Error::Numerical(e)) => {
                warnings.push(format!(
                    "the closed loop's run-to-run spread could not be estimated ({e}): the intervals leave it out and are too narrow"
                ));
                (cov, 0)
            }
            Err(e) => return Err(e),
        }
    } else {
        (cov, 0)
    };
    let cov = cov.with_simulation_error(&estimates);
    let widening: Vec<f64> = (0..params.len())
        .map(|i| if unwidened.flat[i] || unwidened.cov[i][i] <= 0.0 { 1.0 } else { (cov.cov[i][i] / unwidened.cov[i][i]).sqrt() })
        .collect();
    let mut fitted = fitted_params(&best, &cov, &search.rates, params, &initial, &mut warnings);
    check_finite(&best, &cov, &fitted)?;
    if samples == 0 && noise_samples_for(&nominal, logs) > 0 {
        warnings.push(format!(
            "{} closed-loop log(s) replayed noise-free (noise samples 0): the controller's decisions in and around the deadzone \
             depend on the sensor's noise, so the noise-free twin does not act as the rig did and the fit is biased; use the \
             averaged replay (the default) or the rig's valve log",
            logs.iter().filter(|l| closed_loop(&nominal, l)).count()
        ));
    }
    let judged = judgement(&best, &cov, checks, &fitted, &results, params, logs, &nominal, &widening, &mut warnings);
    if opts.bootstrap > 0 {
        search.bootstrap(&best, opts, &mut fitted, &mut warnings)?;
    }
    let (signals, overlays) = signal_fits(&problem, &initial, &best.x)?;
    Ok(FitResult {
        params: fitted,
        correlation: cov.corr,
        signals,
        loss: opts.loss,
        cost_before,
        cost_after: best.cost,
        sigma2: cov.sigma2,
        condition: cov.condition,
        residuals: best.r.len(),
        rollouts: problem.rollouts.load(Ordering::Relaxed),
        noise_samples: samples,
        commanded: logs.iter().filter(|l| l.valves.is_some()).count(),
        closed: logs.iter().filter(|l| closed_loop(&nominal, l)).count(),
        autocorrelation: judged.autocorrelation,
        realisations,
        spread_widening: params.iter().map(|p| p.field.clone()).zip(widening).collect(),
        refits: if estimates.len() > 1 { estimates } else { Vec::new() },
        basins: judged.basins,
        curvature: judged.curvature,
        starts: results,
        warnings,
        overlays,
    })
}

/// The request's own checks, before anything is built: something to fit, against something, a
/// start count in range, a fixed twin, each parameter once.
fn check_request(scenario: &Scenario, params: &[ParamSpec], logs: &[Log], opts: &FitOptions) -> Result<()> {
    if params.is_empty() {
        return Err(ArgumentError::invalid("fit", "params", "no parameter to fit").into());
    }
    if logs.is_empty() {
        return Err(ArgumentError::invalid("fit", "logs", "no log to fit against").into());
    }
    if opts.starts == 0 || opts.starts > 1000 {
        return Err(ArgumentError::out_of_range("fit", "starts", opts.starts as f64, 1.0, 1000.0, "").into());
    }
    if let Some(r) = scenario.randomized.first() {
        return Err(ArgumentError::invalid(
            "fit",
            "scenario",
            format!("`{}` is randomised per episode: fit needs one fixed twin (remove the distribution)", r.path),
        )
        .into());
    }
    for (i, p) in params.iter().enumerate() {
        if params[..i].iter().any(|q| q.field == p.field) {
            return Err(ArgumentError::invalid("fit", "params", format!("`{}` is given twice", p.field)).into());
        }
    }
    Ok(())
}

/// The fitted fields' values in `scenario`, each clamped into its box: the first start.
fn initial_values(scenario: &Scenario, params: &[ParamSpec]) -> Result<Vec<f64>> {
    let mut current = scenario.params.clone();
    let mut initial = Vec::with_capacity(params.len());
    for p in params {
        let segs: Vec<&str> = p.field.split('.').collect();
        let v = current
            .f64_at(&segs)
            .map(|v| *v)
            .ok_or_else(|| ArgumentError::invalid("fit", "param", format!("`{}` is not a real-valued field of this scenario", p.field)))?;
        initial.push(v.clamp(p.lo, p.hi));
    }
    Ok(initial)
}

/// Per log and signal, the residuals' weight (given, or 1 over the sensor's noise and rounding),
/// and the number of independent samples the logs hold.
fn signal_weights(logs: &[Log], opts: &FitOptions, nominal: &Model) -> Result<(Vec<Vec<f64>>, f64)> {
    let mut weights = Vec::with_capacity(logs.len());
    let mut n_eff = 0.0;
    for log in logs {
        let mut w = Vec::with_capacity(log.signals.len());
        for (s, _) in &log.signals {
            let name = s.name();
            let weight = match opts.weights.iter().find(|(n, _)| *n == name) {
                Some(&(_, x)) => {
                    if !(x.is_finite() && x > 0.0) {
                        return Err(ArgumentError::out_of_range(
                            "fit",
                            &format!("weights[{name}]"),
                            x,
                            f64::MIN_POSITIVE,
                            f64::MAX,
                            &format!("1/{}", s.unit()),
                        )
                        .into());
                    }
                    x
                }
                None => {
                    let (std, field) = s.noise(nominal);
                    // A quantised reading errs by its noise and its rounding, uniform over ±q/2
                    // (variance q²/12, Sheppard's correction), so a residual's default weight is
                    // 1/√(σ² + q²/12).
                    let q = s.quantum(nominal);
                    let spread = (std * std + q * q / 12.0).sqrt();
                    if spread <= 0.0 {
                        return Err(ArgumentError::invalid(
                            "fit",
                            "weights",
                            format!("`{field}` is 0, so the default weight of {name} (1 / noise) is undefined: give a weight"),
                        )
                        .into());
                    }
                    1.0 / spread
                }
            };
            // A sensor slower than the log holds each sample over `ratio` rows: its residuals
            // are weighted by 1/√ratio so that a sample counts once in all, and σ² is taken over
            // the independent samples (`n_eff`).
            let ratio = held_rows(s, nominal);
            n_eff += log.len() as f64 / ratio;
            w.push(weight / ratio.sqrt());
        }
        weights.push(w);
    }
    for (name, _) in &opts.weights {
        if !logs.iter().any(|l| l.signals.iter().any(|(s, _)| s.name() == *name)) {
            return Err(ArgumentError::invalid("fit", "weights", format!("`{name}` is not a signal of the logs")).into());
        }
    }
    Ok((weights, n_eff))
}

/// The search over the box: its bounds, finite-difference steps and delays, and the problem
/// it minimises.
struct Search<'a> {
    problem: &'a Problem<'a>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// Per parameter, the sample rate of a delay it is (resolved on the sample instants), if one.
    rates: Vec<Option<f64>>,
    /// The delays among the parameters: (index, sample rate).
    delays: Vec<(usize, f64)>,
    loss: Loss,
    max_iterations: usize,
    seed: u64,
    starts: usize,
    auto_starts: bool,
}

impl<'a> Search<'a> {
    fn new(problem: &'a Problem<'a>, scenario: &Scenario, opts: &FitOptions) -> Self {
        let params = problem.params;
        let rates: Vec<Option<f64>> = params.iter().map(|p| delay_rate(p, scenario)).collect();
        let delays = rates.iter().enumerate().filter_map(|(i, r)| r.map(|r| (i, r))).collect();
        Self {
            problem,
            lo: params.iter().map(|p| p.lo).collect(),
            hi: params.iter().map(|p| p.hi).collect(),
            rates,
            delays,
            loss: opts.loss,
            max_iterations: opts.max_iterations,
            seed: opts.seed,
            starts: opts.starts,
            auto_starts: opts.auto_starts,
        }
    }

    /// The finite-difference step of each parameter at `x`.
    fn steps(&self, x: &[f64]) -> Vec<f64> {
        self.problem.params.iter().zip(x).zip(&self.rates).map(|((p, &v), r)| fd_step(p, v, *r)).collect()
    }

    /// Levenberg–Marquardt on `problem` from `x0`.
    fn solve(&self, problem: &Problem, x0: &[f64]) -> Result<lm::Solution> {
        let f = |x: &[f64]| problem.residuals(x);
        lm::solve(&f, x0, &self.lo, &self.hi, &|x: &[f64]| self.steps(x), self.loss, self.max_iterations)
    }

    /// Settles the delays of `sol` on the sample instants (nothing without delays).
    fn snap(&self, problem: &Problem, sol: &mut lm::Solution) -> Result<()> {
        if self.delays.is_empty() {
            return Ok(());
        }
        snap_delays(problem, sol, &self.delays, &self.lo, &self.hi, &|x: &[f64]| self.steps(x), self.loss, self.max_iterations)
    }

    /// A start drawn in the box: uniform, or log-uniform over a box spanning 100× or more.
    fn draw(&self, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f64> {
        self.problem
            .params
            .iter()
            .map(|p| {
                let u: f64 = rng.random();
                if p.lo > 0.0 && p.hi / p.lo >= 100.0 {
                    (p.lo.ln() + u * (p.hi / p.lo).ln()).exp()
                } else {
                    p.lo + u * (p.hi - p.lo)
                }
            })
            .collect()
    }

    /// The fit from the scenario's values and from the drawn starts (more drawn where one start
    /// looks like a local minimum): the best solution and every start's end.
    fn multistart(
        &self,
        initial: &[f64],
        nominal: &Model,
        n_eff: f64,
        warnings: &mut Vec<String>,
    ) -> Result<(lm::Solution, Vec<StartResult>)> {
        let problem = self.problem;
        let logs = problem.logs;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
        let mut starts = vec![initial.to_vec()];
        for _ in 1..self.starts {
            starts.push(self.draw(&mut rng));
        }
        let mut results = Vec::with_capacity(starts.len());
        let mut best: Option<lm::Solution> = None;
        let mut k = 0;
        while k < starts.len() {
            let x0 = &starts[k];
            k += 1;
            let k = k - 1;
            let mut sol = match self.solve(problem, x0) {
                Ok(s) => s,
                // A drawn start the twin refuses is skipped (and said so); the scenario's own is not.
                Err(e) if k > 0 => {
                    warnings.push(format!("start {k} at {x0:?} skipped: the twin refuses it: {e}"));
                    continue;
                }
                Err(e) => return Err(e),
            };
            if !self.delays.is_empty() {
                // A delay is settled on the sample instants, then the rest refitted around it.
                self.snap(problem, &mut sol)?;
                let again = self.solve(problem, &sol.x)?;
                sol = lm::Solution { iterations: sol.iterations + again.iterations, ..again };
                self.snap(problem, &mut sol)?;
            }
            results.push(StartResult { from: x0.clone(), to: sol.x.clone(), cost: sol.cost, iterations: sol.iterations });
            if best.as_ref().is_none_or(|b| sol.cost < b.cost) {
                best = Some(sol);
            }
            // One start whose end looks like a local minimum gets company (judge::trouble).
            if self.auto_starts && self.starts == 1 && starts.len() == 1 {
                if let Some(why) = best.as_ref().and_then(|b| judge::trouble(logs, &b.r, &b.x, &self.lo, &self.hi, nominal, n_eff)) {
                    warnings.push(format!(
                        "the fit from the scenario's values looked like a local minimum ({why}), so {AUTO_STARTS} more starts were \
                         drawn in the box (--starts N chooses the number)"
                    ));
                    for _ in 0..AUTO_STARTS {
                        starts.push(self.draw(&mut rng));
                    }
                }
            }
        }
        Ok((best.expect("at least one start"), results))
    }

    /// The covariance at `best` and the curvature checks (judge.rs), which probe the cost 2
    /// standard errors either side; where one finds a lower cost LM had stopped short of the
    /// minimum, and it goes on from there (twice at most).
    fn polish(&self, mut best: lm::Solution, n_eff: f64) -> Result<(lm::Solution, lm::Covariance, Vec<CurvatureCheck>, DMatrix<f64>)> {
        let problem = self.problem;
        let n = problem.params.len();
        let skip: Vec<bool> = self.rates.iter().map(Option::is_some).collect();
        let cost_at = |x: &[f64]| problem.residuals(x).map(|r| lm::cost(&r, self.loss));
        let mut polished = 0;
        loop {
            let jac = lm::jacobian(&|x: &[f64]| problem.residuals(x), &best.x, &best.r, &self.lo, &self.hi, &self.steps(&best.x))?;
            let cov = lm::covariance(&best.r, &jac, n).with_independent(best.r.len(), n_eff, n);
            let skip: Vec<bool> = skip.iter().zip(&cov.flat).map(|(&s, &f)| s || f).collect();
            let (checks, lower) = judge::curvature_checks(&cost_at, &best.x, best.cost, cov.sigma2, &skip, &self.lo, &self.hi, &jac)?;
            match lower {
                Some(x) if polished < 2 => {
                    polished += 1;
                    let mut sol = self.solve(problem, &x)?;
                    self.snap(problem, &mut sol)?;
                    if sol.cost < best.cost {
                        best = lm::Solution { iterations: best.iterations + sol.iterations, ..sol };
                        continue;
                    }
                    return Ok((best, cov, checks, jac));
                }
                _ => return Ok((best, cov, checks, jac)),
            }
        }
    }

    /// The fit repeated from `best` on `refits` further independent sets of the averaged
    /// replay's noise realisations (module docs, [`refit_seed`]): each set's estimate, the
    /// fit's own first. A refit that diverges is left out, with a warning.
    fn refit(&self, best: &lm::Solution, refits: usize, warnings: &mut Vec<String>) -> Result<Vec<Vec<f64>>> {
        let problem = self.problem;
        let each: Vec<Result<Vec<f64>>> = (1..=refits as u64)
            .into_par_iter()
            .map(|j| {
                let sub = problem.with_seed(refit_seed(problem.seed, j));
                self.refit_on(&sub, &best.x)
            })
            .collect();
        let mut estimates = vec![best.x.clone()];
        for (j, e) in each.into_iter().enumerate() {
            match e {
                Ok(x) => estimates.push(x),
                Err(Error::Numerical(e)) => {
                    warnings.push(format!("refit {} on its own noise realisations diverged ({e}) and is left out", j + 1))
                }
                Err(e) => return Err(e),
            }
        }
        Ok(estimates)
    }

    /// LM on a problem derived from this search's (other logs, other realisations) from `x0`,
    /// its delays settled, its rollouts counted in this search's: the refitted values.
    fn refit_on(&self, sub: &Problem, x0: &[f64]) -> Result<Vec<f64>> {
        let fitted = self.solve(sub, x0).and_then(|mut sol| self.snap(sub, &mut sol).map(|()| sol.x));
        self.problem.rollouts.fetch_add(sub.rollouts.load(Ordering::Relaxed), Ordering::Relaxed);
        fitted
    }

    /// The parametric bootstrap's intervals beside the linearised ones.
    fn bootstrap(&self, best: &lm::Solution, opts: &FitOptions, fitted: &mut [FittedParam], warnings: &mut Vec<String>) -> Result<()> {
        let (problem, logs, rates) = (self.problem, self.problem.logs, &self.rates);
        // The parametric bootstrap (Efron & Tibshirani, An Introduction to the Bootstrap, ch. 6):
        // logs simulated from the fitted twin with its sensors' noise (and its controller's
        // valve log where the rig's log had one), each refitted from the fit by the same replay.
        let rig = problem.rig_model(&best.x)?;
        let boot = noise_seed(opts.seed) ^ 0xbb67_ae85_84ca_a73b;
        let replicates: Vec<Vec<f64>> = (0..opts.bootstrap as u64)
            .into_par_iter()
            .map(|b| -> Result<Vec<f64>> {
                let synth: Vec<Log> =
                    logs.iter().enumerate().map(|(k, log)| synthesize(&rig, log, boot.wrapping_add(b), k as u64)).collect::<Result<_>>()?;
                self.refit_on(&problem.with_logs(&synth), &best.x)
            })
            .collect::<Result<_>>()?;
        for (i, p) in fitted.iter_mut().enumerate() {
            let mut v: Vec<f64> = replicates.iter().map(|x| x[i]).collect();
            v.sort_by(f64::total_cmp);
            let mut ci = [percentile(&v, 0.025), percentile(&v, 0.975)];
            if let Some(rate) = rates[i] {
                // As the linearised interval: the delay's class below the reported instant.
                ci[0] -= 1.0 / rate;
            }
            let (wb, wl) = (ci[1] - ci[0], p.ci95[1] - p.ci95[0]);
            if wb > 2.0 * wl {
                warnings.push(format!(
                    "{}: the bootstrap interval [{:.6}, {:.6}] is {:.1}× as wide as the linearised one: the linearisation \
                     understates the uncertainty, read the bootstrap's",
                    p.field,
                    ci[0],
                    ci[1],
                    wb / wl
                ));
            }
            p.ci95_bootstrap = Some(ci);
        }
        Ok(())
    }
}

/// Each parameter's value and intervals at `best`, with the warnings of what the logs did not
/// identify.
fn fitted_params(
    best: &lm::Solution,
    cov: &lm::Covariance,
    rates: &[Option<f64>],
    params: &[ParamSpec],
    initial: &[f64],
    warnings: &mut Vec<String>,
) -> Vec<FittedParam> {
    let mut fitted = Vec::with_capacity(params.len());
    for (i, p) in params.iter().enumerate() {
        let std = cov.cov[i][i].sqrt();
        let mut ci95 = [best.x[i] - 1.96 * std, best.x[i] + 1.96 * std];
        if let Some(rate) = rates[i] {
            // A delay is resolved to one sample period: every delay in ((k − 1)/rate, k/rate]
            // reads the same samples (the fit reports k/rate), so the interval holds that class.
            // The statistical half-width is added to that class's ends.
            ci95 = [best.x[i] - 1.0 / rate - 1.96 * std, best.x[i] + 1.96 * std];
        }
        if cov.flat[i] {
            // Nothing was learnt: the box is all that is known.
            ci95 = [p.lo, p.hi];
            warnings.push(format!("{}: not identified: the logs' residuals do not change with it (flat)", p.field));
        } else if (ci95[1] - ci95[0]).is_nan() || ci95[1] - ci95[0] > p.hi - p.lo {
            warnings.push(format!(
                "{}: not identified: its 95 % CI ({:.4e} wide) is wider than its box {}..{}",
                p.field,
                ci95[1] - ci95[0],
                p.lo,
                p.hi
            ));
        }
        let at_bound = |b: f64| (best.x[i] - b).abs() <= 1e-9 * (p.hi - p.lo).max(f64::MIN_POSITIVE);
        if at_bound(p.lo) || at_bound(p.hi) {
            warnings.push(format!(
                "{}: ended on its bound ({}): the best value may lie outside the box; the CI assumes an interior optimum",
                p.field, best.x[i]
            ));
        }
        fitted.push(FittedParam {
            field: p.field.clone(),
            value: best.x[i],
            initial: initial[i],
            lo: p.lo,
            hi: p.hi,
            std,
            ci95,
            ci95_bootstrap: None,
        });
    }
    fitted
}

/// A result that is not a number is no result: refused, never written as the fit.
fn check_finite(best: &lm::Solution, cov: &lm::Covariance, fitted: &[FittedParam]) -> Result<()> {
    let non_finite =
        [("the cost after the fit", best.cost), ("σ²", cov.sigma2)]
            .into_iter()
            .map(|(what, v)| (what.to_string(), v))
            .chain(fitted.iter().flat_map(|p| {
                [(format!("{}'s fitted value", p.field), p.value), (format!("{}'s 95 % CI", p.field), p.ci95[0] + p.ci95[1])]
            }))
            .find(|(_, v)| !v.is_finite());
    if let Some((what, value)) = non_finite {
        return Err(Error::Argument(ArgumentError::Invalid {
            function: "fit".into(),
            argument: "logs".into(),
            reason: format!(
                "{what} is {value}: the weighted squared residuals overflow (a logged value or a --weight too large for them) \
                 or the replay diverged"
            ),
        }));
    }
    Ok(())
}

/// One curvature check (judge.rs): the parameter, the cost ratios either side, the predicted rise.
type CurvatureCheck = (usize, [f64; 2], f64);

/// What the fit's judgement of itself adds to the result (beside its warnings).
struct Judged {
    autocorrelation: Vec<(String, usize, f64)>,
    basins: usize,
    curvature: Vec<(String, [f64; 2])>,
}

/// The fit's judgement of itself (judge.rs): noise level, whiteness, basins, curvature,
/// conditioning and correlations, as warnings and diagnostics.
#[allow(clippy::too_many_arguments)]
fn judgement(
    best: &lm::Solution,
    cov: &lm::Covariance,
    checks: Vec<CurvatureCheck>,
    fitted: &[FittedParam],
    results: &[StartResult],
    params: &[ParamSpec],
    logs: &[Log],
    nominal: &Model,
    widening: &[f64],
    warnings: &mut Vec<String>,
) -> Judged {
    warnings.extend(judge::sigma2_warning(cov.sigma2));
    let autocorrelation = judge::residual_autocorrelation(logs, &best.r, nominal);
    warnings.extend(judge::whiteness_warnings(&autocorrelation));
    let stds: Vec<f64> = fitted.iter().map(|p| p.std).collect();
    let boxes: Vec<(f64, f64)> = params.iter().map(|p| (p.lo, p.hi)).collect();
    let groups = judge::basins(results, &stds, &boxes);
    warnings.extend(judge::basins_warning(results, &groups, cov.sigma2));
    let mut curvature = Vec::with_capacity(checks.len());
    for (i, ratio, predicted) in checks {
        warnings.extend(judge::curvature_warning(&params[i].field, ratio, predicted, widening[i]));
        curvature.push((params[i].field.clone(), ratio));
    }
    if cov.condition > lm::SINGULAR_CONDITION {
        let weak: Vec<String> = cov.weakest.iter().map(|&i| params[i].field.clone()).collect();
        warnings.push(format!(
            "JᵀJ is near-singular (condition number {:.2e}): the logs do not separate {} (add experiments that move them differently, or fix one)",
            cov.condition,
            weak.join(" and ")
        ));
    }
    for i in 0..params.len() {
        for j in i + 1..params.len() {
            let c = cov.corr[i][j];
            if c.abs() > 0.95 {
                warnings.push(format!(
                    "{} and {} are strongly correlated ({c:.3}): the logs identify a combination of them, not each",
                    params[i].field, params[j].field
                ));
            }
        }
    }
    Judged { autocorrelation, basins: groups.len(), curvature }
}

/// The residual RMS of each signal before and after the fit, and every log's overlay of the
/// measured, initial and fitted signals.
fn signal_fits(problem: &Problem, initial: &[f64], x: &[f64]) -> Result<(Vec<SignalFit>, Vec<Overlay>)> {
    let logs = problem.logs;
    // Residual RMS per signal, before and after, and the overlays.
    let before = problem.simulate(initial)?;
    let after = problem.simulate(x)?;
    let mut names: Vec<(String, String, f64)> = Vec::new();
    for (log, w) in logs.iter().zip(&problem.weights) {
        for ((s, _), &w) in log.signals.iter().zip(w) {
            if !names.iter().any(|(n, _, _)| *n == s.name()) {
                names.push((s.name(), s.unit().into(), w));
            }
        }
    }
    let rms = |sim: &[Vec<Vec<f64>>], name: &str| {
        let (mut sum, mut n) = (0.0, 0usize);
        for (log, s) in logs.iter().zip(sim) {
            for ((sig, meas), x) in log.signals.iter().zip(s) {
                if sig.name() == name {
                    sum += meas.iter().zip(x).map(|(m, x)| (x - m) * (x - m)).sum::<f64>();
                    n += meas.len();
                }
            }
        }
        (sum / n.max(1) as f64).sqrt()
    };
    let signals = names
        .iter()
        .map(|(name, unit, w)| SignalFit {
            name: name.clone(),
            unit: unit.clone(),
            weight: *w,
            rms_before: rms(&before, name),
            rms_after: rms(&after, name),
        })
        .collect();
    let overlays = logs
        .iter()
        .zip(before.into_iter().zip(after))
        .map(|(log, (b, a))| Overlay {
            file: log.file.clone(),
            time_s: log.time_s.clone(),
            signals: log
                .signals
                .iter()
                .zip(b.into_iter().zip(a))
                .map(|((s, m), (before, after))| OverlaySignal {
                    name: s.name(),
                    unit: s.unit().to_string(),
                    measured: m.clone(),
                    before,
                    after,
                })
                .collect(),
        })
        .collect();
    Ok((signals, overlays))
}

impl FitResult {
    /// `"noise-free"`, `"commanded"` (noise-free, on the logs' valve logs) or `"averaged"`
    /// (module docs).
    pub fn replay_mode(&self) -> &'static str {
        match (self.noise_samples, self.commanded) {
            (0, 0) => "noise-free",
            (0, _) => "commanded",
            _ => "averaged",
        }
    }

    /// How the logs were replayed, in words.
    pub fn replay_description(&self) -> String {
        let on = match self.commanded {
            0 => String::new(),
            k => format!(", {k} log(s) on the rig's logged valve commands"),
        };
        match self.noise_samples {
            0 if self.closed > 0 => format!("noise-free, {} closed-loop log(s) through the twin's noise-free controller{on}", self.closed),
            0 if self.commanded > 0 => format!("noise-free, open loop{on}"),
            0 => "noise-free (open loop: no controller reads a noisy sensor)".into(),
            m => format!("averaged over {m} realisations of the controller's sensor noise (closed loop){on}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without delays the refits' mean is the plain mean; with a delay (1 kHz) the mean is over
    /// the estimates on the instant most chose, so the delay stays on it and the tube beside it
    /// is averaged over those estimates only; a tie keeps the fit's own instant.
    #[test]
    fn the_refits_mean_keeps_a_delay_on_its_sample_instant() {
        let plain = [vec![1.0, 10.0], vec![2.0, 20.0], vec![4.0, 30.0]];
        assert_eq!(mean_estimate(&plain, &[]), vec![7.0 / 3.0, 20.0]);
        // (tube, delay): the delay at 3, 2, 2, 3 ms would average to 2.5 ms, between instants.
        let est = [vec![1.70, 0.0030], vec![1.72, 0.0020], vec![1.74, 0.0020], vec![1.66, 0.0030]];
        let tie = mean_estimate(&est, &[(1, 1000.0)]);
        assert!((tie[0] - 1.68).abs() < 1e-12 && tie[1] == 0.0030, "{tie:?}");
        let est = [vec![1.70, 0.0030], vec![1.72, 0.0020], vec![1.74, 0.0020]];
        let modal = mean_estimate(&est, &[(1, 1000.0)]);
        assert!((modal[0] - 1.73).abs() < 1e-12 && modal[1] == 0.0020, "{modal:?}");
    }
}
