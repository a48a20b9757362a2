//! The ExtenSA tasks (Reach, Track, Hold, Estimate): reachable targets, the α reference, and
//! the tip-direction, length and mass-estimate rewards and the success criterion.

use super::{Info, TaskKind, TaskParams};
use crate::paper_models::extensa::PaperModel;
use crate::physics::pneumatics::MAX_CHAMBERS;
use crate::sim::{ArmOutput, Model};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// Draws per Reach target: with the range checked at construction ([`reach_range_has_targets`]),
/// a draw that finds none in this many tries is vanishingly rare.
pub const REACH_TRIES: usize = 1000;

/// A Reach target (α, β, L): uniform over the spherical cap of tip directions up to α_max and
/// uniform in L, redrawn until the paper model's pressures for it stay `reach_margin_kpa` inside
/// the setpoint range (the last draw after [`REACH_TRIES`] tries).
pub fn draw_reach_target(model: &Model, t: &TaskParams, rng: &mut ChaCha8Rng) -> (f64, f64, f64) {
    let mut last = (0.0, 0.0, t.target_length_m);
    for _ in 0..REACH_TRIES {
        let (target, reachable) = reach_candidate(model, t, rng);
        last = target;
        if reachable {
            return last;
        }
    }
    last
}

/// One candidate target and whether it is reachable.
fn reach_candidate(model: &Model, t: &TaskParams, rng: &mut ChaCha8Rng) -> ((f64, f64, f64), bool) {
    let p = &model.scenario.params;
    let pm = PaperModel::new(&p.paper_model, model.chambers());
    let (lo, hi) = p.setpoint_range_kpa();
    let margin = t.reach_margin_kpa;
    let mut press = [0.0; MAX_CHAMBERS];
    let c = 1.0 - rng.random::<f64>() * (1.0 - t.reach_alpha_max_deg.to_radians().cos());
    let alpha = c.clamp(-1.0, 1.0).acos();
    let beta = rng.random::<f64>() * TAU - PI;
    let length = t.reach_length_min_m + rng.random::<f64>() * (t.reach_length_max_m - t.reach_length_min_m);
    pm.pressures(alpha, beta, length, &mut press[..pm.n]);
    let reachable = press[..pm.n].iter().all(|&x| x / 1e3 >= lo + margin && x / 1e3 <= hi - margin);
    ((alpha, beta, length), reachable)
}

/// Whether the Reach ranges hold reachable targets at all: one in 10 % of the draws or more
/// (checked on a fixed stream of 2000 draws), so that an episode's 1000 tries never come up empty
/// in practice and the docs' promise of reachable targets holds.
pub fn reach_range_has_targets(model: &Model, t: &TaskParams) -> bool {
    let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    (0..2000).filter(|_| reach_candidate(model, t, &mut rng).1).count() >= 200
}

/// The reference (α*, β*, L*) at time t: the target, with Track and Estimate's α sinusoid.
pub fn reference(t: &TaskParams, target: (f64, f64, f64), time_s: f64) -> (f64, f64, f64) {
    let (a, b, l) = target;
    match t.kind {
        TaskKind::Track | TaskKind::Estimate => {
            let amp = t.track_amplitude_deg.to_radians();
            (a + amp * (TAU * time_s / t.track_period_s).sin(), b, l)
        }
        _ => (a, b, l),
    }
}

/// −w_angle |(u, v) − (u*, v*)|, −w_length |L − L*| and, for Estimate, −w_est |m̂ − m|.
pub fn rewards(t: &TaskParams, reference: (f64, f64, f64), a: &ArmOutput, mass_estimate: f64, info: &mut Info) {
    let (ra, rb, rl) = reference;
    let (u, v) = (a.alpha_rad * a.beta_rad.cos(), a.alpha_rad * a.beta_rad.sin());
    let (us, vs) = (ra * rb.cos(), ra * rb.sin());
    let angle_err = ((u - us).powi(2) + (v - vs).powi(2)).sqrt();
    let length_err = (a.length_m - rl).abs();
    info.reward_angle = -t.angle_weight_per_rad * angle_err;
    info.reward_length = -t.length_weight_per_m * length_err;
    info.is_success = angle_err <= t.success_angle_deg.to_radians() && length_err <= t.success_length_m;
    if t.kind == TaskKind::Estimate {
        let mass_err = (mass_estimate - a.payload_kg).abs();
        info.reward_estimate = -t.estimate_weight_per_kg * mass_err;
        info.is_success &= mass_err <= t.success_mass_kg;
    }
}
