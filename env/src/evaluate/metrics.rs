//! The task metrics: one definition per metric ([`MetricDef`], listed per env by
//! [`metrics_for`]), their settings ([`EvalParams`]), and the per-episode [`Accumulator`] that
//! computes them from the ground truth in each step's [`Info`].

use super::out_of_range;
use crate::error::Result;
use crate::scenario::Robot;
use crate::sim::Model;
use crate::task::{Info, TaskKind};

/// Whether smaller or larger values of a metric are better (for reading tables; not used in sums).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Better {
    /// Smaller is better (errors, times, costs).
    Lower,
    /// Larger is better (return, the fraction converged, yielding).
    Higher,
}

/// How a metric is summarised over the episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stat {
    /// The mean, with a Student-t 95 % interval.
    Mean,
    /// A 0/1 outcome: the mean is a proportion, with a Wilson score 95 % interval (a t interval
    /// would give "0 ± 0" for 0 of 8).
    Proportion,
    /// A time counted at the episode length (right-censored) in the episodes where the named
    /// proportion metric is 0: the mean with a t interval, plus how many values are censored.
    CensoredUnless(&'static str),
}

/// A metric: name, unit and definition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricDef {
    /// Column name.
    pub name: &'static str,
    /// Unit ("" for none).
    pub unit: &'static str,
    /// Which direction is better.
    pub better: Better,
    /// Definition, from the ground truth in `Info`.
    pub doc: &'static str,
    /// How it is summarised.
    pub stat: Stat,
}

const fn m(name: &'static str, unit: &'static str, better: Better, doc: &'static str) -> MetricDef {
    MetricDef { name, unit, better, doc, stat: Stat::Mean }
}

const fn with_stat(d: MetricDef, stat: Stat) -> MetricDef {
    MetricDef { stat, ..d }
}

use Better::{Higher, Lower};

pub(crate) const RETURN: MetricDef = m("return", "", Higher, "sum of the rewards over the episode (the task's reward, every term in info)");
const VALVES: MetricDef = m("valve_switches", "", Lower, "valve openings over the episode, all valves (a wear and noise cost)");
const AIR: MetricDef = m("air_kg", "kg", Lower, "air drawn from the supply over the episode (the energy cost of a pneumatic rig)");
pub(crate) const CONVERGED: MetricDef = with_stat(
    m("converged", "", Higher, "1 if the episode ends inside the tube, else 0 (its mean is the fraction converged, Wilson interval)"),
    Stat::Proportion,
);

pub(crate) const SUCCESS: MetricDef = with_stat(
    m(
        "success",
        "",
        Higher,
        "1 if the episode's last step meets the task's success criterion (info.is_success), else 0 (its mean is the \
         success rate, Wilson interval)",
    ),
    Stat::Proportion,
);

const EXTENSA: &[MetricDef] = &[
    RETURN,
    SUCCESS,
    m("rmse_alpha_deg", "deg", Lower, "RMS over the episode of α − α* (true bending angle against the reference)"),
    m("rmse_beta_deg", "deg", Lower, "RMS of β − β* wrapped to ±180° (ill-defined where α is near 0; see rmse_direction_deg)"),
    m("rmse_length_mm", "mm", Lower, "RMS of L − L* (true centreline length against the reference)"),
    m("rmse_direction_deg", "deg", Lower, "RMS of |(u, v) − (u*, v*)| with u = α cos β, v = α sin β: the tip-direction error"),
    with_stat(
        m(
            "convergence_time_s",
            "s",
            Lower,
            "time after which the direction error stays below tube_angle_deg and |L − L*| below tube_length_mm to the end \
             (the BHA paper's Fig. 4 metric); the episode length if it ends outside (censored, counted in the tables)",
        ),
        Stat::CensoredUnless("converged"),
    ),
    CONVERGED,
    m("ss_error_direction_deg", "deg", Lower, "mean direction error over the last steady_fraction of the episode"),
    m("ss_error_length_mm", "mm", Lower, "mean |L − L*| over the last steady_fraction of the episode"),
    VALVES,
    AIR,
];

const LOAD_ERROR: MetricDef = m(
    "load_error_pct",
    "%",
    Lower,
    "mean of |m̂ − m| / m · 100 over the steps with a payload m > 0 attached for at least estimate_settle_s",
);

const BHA_REACH: &[MetricDef] = &[
    RETURN,
    SUCCESS,
    m("rmse_chamber_length_mm", "mm", Lower, "RMS over the episode and the nine chambers of l_i − l_i* (true chamber lengths)"),
    with_stat(
        m(
            "convergence_time_s",
            "s",
            Lower,
            "time after which every chamber stays within the task's tube ε (task.tube_m) of its target to the end \
             (the paper's Fig. 4); the episode length if it ends outside (censored, counted in the tables)",
        ),
        Stat::CensoredUnless("converged"),
    ),
    CONVERGED,
    m("ss_error_chamber_mm", "mm", Lower, "mean over the chambers of |l_i − l_i*| over the last steady_fraction of the episode"),
    AIR,
];

const BHA_COMPLIANT: &[MetricDef] = &[
    RETURN,
    SUCCESS,
    m(
        "interaction_work_j",
        "J",
        Higher,
        "work the hand (and any force pulses) delivers into the arm, ∫ F · ẋ dt while it acts, from \
         info.push_power_w (a compliant arm yields and takes more)",
    ),
    m(
        "hand_force_mean_n",
        "N",
        Lower,
        "mean of the hand's force over the steps it acts (info.hand_force_n): the effort the person needs to move \
         the arm (a compliant arm needs less); NaN without a hand",
    ),
    m(
        "push_deflection_mm",
        "mm",
        Higher,
        "mean over the pushing steps and chambers of |l_i − l_i,held|: how far the arm gives way to the push",
    ),
    m(
        "posture_drift_mm",
        "mm",
        Lower,
        "mean over the steps after the first release and outside pushes of |l_i − l_i,held|, the posture the \
         release left (Fig. 8's hold)",
    ),
    AIR,
];

const BENCH: &[MetricDef] = &[RETURN, VALVES, AIR];

/// The metric of every env whose name and definition are `name` and `doc` (how a serialised
/// result finds its metrics again: a name alone is not enough, `convergence_time_s` is defined
/// per robot).
pub fn metric_named(name: &str, doc: &str) -> Option<MetricDef> {
    [EXTENSA, &[LOAD_ERROR], BHA_REACH, BHA_COMPLIANT, BENCH].into_iter().flatten().find(|d| d.name == name && d.doc == doc).copied()
}

/// The metrics of an env, in table order. The BHA has no `valve_switches`: its proportional
/// valves do not switch, so the count would always be 0.
pub fn metrics_for(model: &Model) -> Vec<MetricDef> {
    let p = &model.scenario.params;
    match (p.scenario.robot, p.task.kind) {
        (Robot::Bench, _) => BENCH.to_vec(),
        (Robot::Bha, TaskKind::Compliant) => BHA_COMPLIANT.to_vec(),
        (Robot::Bha, _) => BHA_REACH.to_vec(),
        (Robot::Extensa, TaskKind::Estimate) => {
            let mut v = EXTENSA.to_vec();
            v.insert(v.len() - 2, LOAD_ERROR);
            v
        }
        (Robot::Extensa, _) => EXTENSA.to_vec(),
    }
}

/// Settings of the metrics that the tasks do not define; [`EvalParams::RANGES`] gives each
/// one's allowed range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalParams {
    /// ExtenSA convergence tube on the tip direction, deg (default 2).
    pub tube_angle_deg: f64,
    /// ExtenSA convergence tube on the length, mm (default 5).
    pub tube_length_mm: f64,
    /// Fraction of the episode at its end over which the steady-state errors are averaged
    /// (default 0.2).
    pub steady_fraction: f64,
    /// Estimate: the load error counts from this long after each payload change, s (default 5).
    pub estimate_settle_s: f64,
}

impl EvalParams {
    /// (name, min, max, unit) of each setting, both ends included: the tubes and the fraction
    /// must be positive (a zero tube never converges, a zero fraction averages nothing), the
    /// settle time non-negative, all finite.
    pub const RANGES: [(&'static str, f64, f64, &'static str); 4] = [
        ("tube_angle_deg", 1e-3, 180.0, "deg"),
        ("tube_length_mm", 1e-3, 1e3, "mm"),
        ("steady_fraction", 1e-3, 1.0, ""),
        ("estimate_settle_s", 0.0, 1e6, "s"),
    ];

    /// An [`ArgumentError::OutOfRange`](crate::error::ArgumentError::OutOfRange) naming the first setting outside its range (NaN included).
    pub fn validate(&self) -> Result<()> {
        let values = [self.tube_angle_deg, self.tube_length_mm, self.steady_fraction, self.estimate_settle_s];
        for ((name, min, max, unit), value) in Self::RANGES.iter().zip(values) {
            if !(*min..=*max).contains(&value) {
                return Err(out_of_range(name, value, *min, *max, unit));
            }
        }
        Ok(())
    }
}

impl Default for EvalParams {
    fn default() -> Self {
        Self { tube_angle_deg: 2.0, tube_length_mm: 5.0, steady_fraction: 0.2, estimate_settle_s: 5.0 }
    }
}

/// What an episode presented to the policy, recorded from the ground truth so that a comparison
/// can show every policy met the same conditions.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Conditions {
    /// The reference at reset: ExtenSA (α* deg, β* deg, L* m); BHA the target chamber lengths, m.
    pub target: Vec<f64>,
    /// Payload at reset, kg.
    pub payload_kg: f64,
    /// Payload changes during the episode: (time s, new payload kg).
    pub payload_events: Vec<(f64, f64)>,
    /// Pushes: (onset time s, peak force N).
    pub push_events: Vec<(f64, f64)>,
}

/// One episode's conditions and metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeRecord {
    /// Episode index in the evaluation.
    pub episode: usize,
    /// Its reset seed.
    pub seed: u64,
    /// What it presented.
    pub conditions: Conditions,
    /// One value per metric of [`metrics_for`] (NaN where undefined, e.g. no payload attached).
    pub metrics: Vec<f64>,
}

/// Per-episode metric accumulator, fed with the `Info` and reward of each step.
#[derive(Debug, Clone)]
pub struct Accumulator {
    robot: Robot,
    params: EvalParams,
    n: usize,
    dt: f64,
    steps_total: u64,
    steady_from: u64,
    // running state
    steps: u64,
    t0: f64,
    cond: Conditions,
    last_payload: f64,
    last_payload_change_s: f64,
    pushing: bool,
    released: bool,
    ret: f64,
    sq_alpha: f64,
    sq_beta: f64,
    sq_length: f64,
    sq_dir: f64,
    sq_chamber: f64,
    last_out: Option<u64>,
    ss_a: f64,
    ss_b: f64,
    ss_steps: u64,
    load: (f64, u64),
    work_j: f64,
    deflection: (f64, u64),
    drift: (f64, u64),
    hand: (f64, u64),
    final_info: Info,
}

impl Accumulator {
    /// An accumulator for episodes of `model` lasting `episode_steps` steps.
    pub fn new(model: &Model, params: EvalParams, episode_steps: u64) -> Self {
        let p = &model.scenario.params;
        let steady = ((episode_steps as f64) * params.steady_fraction.clamp(0.0, 1.0)).ceil().max(1.0) as u64;
        Self::fresh(
            p.scenario.robot,
            params,
            model.chambers(),
            model.control_period_s(),
            episode_steps,
            episode_steps.saturating_sub(steady),
        )
    }

    /// An accumulator with its configuration and every running sum at zero.
    fn fresh(robot: Robot, params: EvalParams, n: usize, dt: f64, steps_total: u64, steady_from: u64) -> Self {
        Self {
            robot,
            params,
            n,
            dt,
            steps_total,
            steady_from,
            steps: 0,
            t0: 0.0,
            cond: Conditions::default(),
            last_payload: 0.0,
            last_payload_change_s: 0.0,
            pushing: false,
            released: false,
            ret: 0.0,
            sq_alpha: 0.0,
            sq_beta: 0.0,
            sq_length: 0.0,
            sq_dir: 0.0,
            sq_chamber: 0.0,
            last_out: None,
            ss_a: 0.0,
            ss_b: 0.0,
            ss_steps: 0,
            load: (0.0, 0),
            work_j: 0.0,
            deflection: (0.0, 0),
            drift: (0.0, 0),
            hand: (0.0, 0),
            final_info: Info::default(),
        }
    }

    /// Starts an episode from the reset's `Info`.
    pub fn start(&mut self, info: &Info) {
        *self = self.blank();
        self.t0 = info.time_s;
        self.last_payload = info.payload_kg;
        self.last_payload_change_s = info.time_s;
        self.cond.payload_kg = info.payload_kg;
        self.cond.target = match self.robot {
            Robot::Bha => info.target_chamber_length_m[..self.n].to_vec(),
            Robot::Extensa => vec![info.target_alpha_deg, info.target_beta_deg, info.target_length_m],
            Robot::Bench => vec![],
        };
        self.final_info = *info;
    }

    fn blank(&self) -> Self {
        Self::fresh(self.robot, self.params, self.n, self.dt, self.steps_total, self.steady_from)
    }

    /// Adds one step's `Info` and reward.
    pub fn push(&mut self, info: &Info, reward: f64) {
        let k = self.steps;
        self.steps += 1;
        self.ret += reward;
        self.final_info = *info;
        if info.payload_kg != self.last_payload {
            self.cond.payload_events.push((info.time_s - self.t0, info.payload_kg));
            self.last_payload = info.payload_kg;
            self.last_payload_change_s = info.time_s;
        }
        let pushing = info.push_force_n > 0.0;
        if pushing && !self.pushing {
            self.cond.push_events.push((info.time_s - self.t0, info.push_force_n));
        }
        if pushing {
            if let Some(last) = self.cond.push_events.last_mut() {
                last.1 = last.1.max(info.push_force_n);
            }
        }
        if self.pushing && !pushing {
            self.released = true;
        }
        self.pushing = pushing;
        let steady = k >= self.steady_from;
        match self.robot {
            Robot::Extensa => {
                let (a, b) = (info.alpha_deg.to_radians(), info.beta_deg.to_radians());
                let (ar, br) = (info.target_alpha_deg.to_radians(), info.target_beta_deg.to_radians());
                let dir = ((a * b.cos() - ar * br.cos()).powi(2) + (a * b.sin() - ar * br.sin()).powi(2)).sqrt().to_degrees();
                let dl_mm = (info.length_m - info.target_length_m) * 1e3;
                let db = (info.beta_deg - info.target_beta_deg + 180.0).rem_euclid(360.0) - 180.0;
                self.sq_alpha += (info.alpha_deg - info.target_alpha_deg).powi(2);
                self.sq_beta += db * db;
                self.sq_length += dl_mm * dl_mm;
                self.sq_dir += dir * dir;
                if dir >= self.params.tube_angle_deg || dl_mm.abs() >= self.params.tube_length_mm {
                    self.last_out = Some(k);
                }
                if steady {
                    self.ss_a += dir;
                    self.ss_b += dl_mm.abs();
                    self.ss_steps += 1;
                }
                if info.payload_kg > 0.0 && info.time_s - self.last_payload_change_s >= self.params.estimate_settle_s {
                    self.load.0 += (info.mass_estimate_kg - info.payload_kg).abs() / info.payload_kg * 100.0;
                    self.load.1 += 1;
                }
            }
            Robot::Bha => {
                let (mut sq, mut abs) = (0.0, 0.0);
                for i in 0..self.n {
                    let e = info.chamber_length_m[i] - info.target_chamber_length_m[i];
                    sq += e * e;
                    abs += e.abs();
                }
                let mean_abs_mm = abs / self.n.max(1) as f64 * 1e3;
                self.sq_chamber += sq / self.n.max(1) as f64 * 1e6;
                if !info.converged {
                    self.last_out = Some(k);
                }
                if steady {
                    self.ss_a += mean_abs_mm;
                    self.ss_steps += 1;
                }
                if info.hand_force_n > 0.0 {
                    self.hand.0 += info.hand_force_n;
                    self.hand.1 += 1;
                }
                if pushing {
                    self.work_j += info.push_power_w * self.dt;
                    self.deflection.0 += mean_abs_mm;
                    self.deflection.1 += 1;
                } else if self.released {
                    self.drift.0 += mean_abs_mm;
                    self.drift.1 += 1;
                }
            }
            Robot::Bench => {}
        }
    }

    /// The episode's conditions and its metrics, in the order of [`metrics_for`].
    pub fn finish(&self, defs: &[MetricDef]) -> (Conditions, Vec<f64>) {
        let steps = self.steps.max(1) as f64;
        let mean = |(s, c): (f64, u64)| if c > 0 { s / c as f64 } else { f64::NAN };
        let converged = self.last_out.is_none_or(|k| k + 1 < self.steps);
        let conv_time = match self.last_out {
            None => 0.0,
            Some(_) if !converged => self.steps_total as f64 * self.dt,
            Some(k) => (k + 1) as f64 * self.dt,
        };
        let ss = |x: f64| if self.ss_steps > 0 { x / self.ss_steps as f64 } else { f64::NAN };
        let values = defs
            .iter()
            .map(|d| match d.name {
                "return" => self.ret,
                "valve_switches" => self.final_info.valve_switches as f64,
                "air_kg" => self.final_info.air_used_g * 1e-3,
                "converged" => f64::from(u8::from(converged)),
                "success" => f64::from(u8::from(self.final_info.is_success)),
                "convergence_time_s" => conv_time,
                "rmse_alpha_deg" => (self.sq_alpha / steps).sqrt(),
                "rmse_beta_deg" => (self.sq_beta / steps).sqrt(),
                "rmse_length_mm" => (self.sq_length / steps).sqrt(),
                "rmse_direction_deg" => (self.sq_dir / steps).sqrt(),
                "rmse_chamber_length_mm" => (self.sq_chamber / steps).sqrt(),
                "ss_error_direction_deg" | "ss_error_chamber_mm" => ss(self.ss_a),
                "ss_error_length_mm" => ss(self.ss_b),
                "load_error_pct" => mean(self.load),
                "interaction_work_j" => {
                    if self.deflection.1 > 0 {
                        self.work_j
                    } else {
                        f64::NAN
                    }
                }
                "push_deflection_mm" => mean(self.deflection),
                "hand_force_mean_n" => mean(self.hand),
                "posture_drift_mm" => mean(self.drift),
                other => unreachable!("metric {other} has no definition"),
            })
            .collect();
        (self.cond.clone(), values)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scenario;

    fn extensa_info(t: f64, alpha: f64, length: f64) -> Info {
        Info {
            time_s: t,
            alpha_deg: alpha,
            beta_deg: 0.0,
            length_m: length,
            target_alpha_deg: 40.0,
            target_beta_deg: 0.0,
            target_length_m: 0.35,
            n_chambers: 6,
            ..Info::default()
        }
    }

    /// The accumulator on a synthetic ExtenSA trace: the α error is 10° for the first half and
    /// 1° after, so the RMSE, the convergence time and the steady-state error are known.
    #[test]
    fn extensa_metrics_from_a_known_trace() {
        let model = Model::new(Scenario::builtin("extensa_reach", &[]).unwrap()).unwrap();
        let defs = metrics_for(&model);
        let mut acc = Accumulator::new(&model, EvalParams::default(), 100);
        acc.start(&extensa_info(0.0, 0.0, 0.35));
        for k in 1..=100 {
            let alpha = if k <= 50 { 50.0 } else { 41.0 };
            acc.push(&extensa_info(k as f64 * 0.01, alpha, 0.352), -1.0);
        }
        let (cond, v) = acc.finish(&defs);
        let get = |name: &str| v[defs.iter().position(|d| d.name == name).unwrap()];
        assert_eq!(cond.target, vec![40.0, 0.0, 0.35]);
        assert_eq!(get("return"), -100.0);
        assert!((get("rmse_alpha_deg") - ((50.0 * 100.0 + 50.0 * 1.0) / 100.0f64).sqrt()).abs() < 1e-9);
        assert!((get("rmse_length_mm") - 2.0).abs() < 1e-9);
        assert!((get("rmse_direction_deg") - get("rmse_alpha_deg")).abs() < 1e-9, "β = β* = 0: the direction error is the α error");
        assert!((get("convergence_time_s") - 0.5).abs() < 1e-12, "{}", get("convergence_time_s"));
        assert_eq!(get("converged"), 1.0);
        assert!((get("ss_error_direction_deg") - 1.0).abs() < 1e-9);
        assert!((get("ss_error_length_mm") - 2.0).abs() < 1e-9);
    }

    #[test]
    fn an_episode_ending_outside_the_tube_is_censored_at_its_length() {
        let model = Model::new(Scenario::builtin("extensa_reach", &[]).unwrap()).unwrap();
        let defs = metrics_for(&model);
        let mut acc = Accumulator::new(&model, EvalParams::default(), 10);
        acc.start(&extensa_info(0.0, 0.0, 0.35));
        for k in 1..=10 {
            acc.push(&extensa_info(k as f64 * 0.01, 45.0, 0.35), 0.0);
        }
        let (_, v) = acc.finish(&defs);
        let get = |name: &str| v[defs.iter().position(|d| d.name == name).unwrap()];
        assert_eq!(get("converged"), 0.0);
        assert!((get("convergence_time_s") - 0.1).abs() < 1e-12);
    }

    /// Payload changes are recorded as conditions, and the load error counts only after the settle time.
    #[test]
    fn load_error_counts_after_the_payload_settles() {
        let model = Model::new(Scenario::builtin("extensa_estimate", &[]).unwrap()).unwrap();
        let defs = metrics_for(&model);
        let mut acc = Accumulator::new(&model, EvalParams { estimate_settle_s: 1.0, ..EvalParams::default() }, 300);
        acc.start(&extensa_info(0.0, 40.0, 0.35));
        for k in 1..=300 {
            let t = k as f64 * 0.01;
            let mut i = extensa_info(t, 40.0, 0.35);
            i.payload_kg = if t >= 1.0 { 0.5 } else { 0.0 };
            // Wrong by 100 % while settling, then by 10 %.
            i.mass_estimate_kg = if t < 2.0 { 1.0 } else { 0.55 };
            acc.push(&i, 0.0);
        }
        let (cond, v) = acc.finish(&defs);
        assert_eq!(cond.payload_events, vec![(1.0, 0.5)]);
        let load = v[defs.iter().position(|d| d.name == "load_error_pct").unwrap()];
        assert!((load - 10.0).abs() < 1e-9, "{load}");
    }
}
