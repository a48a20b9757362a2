//! Layer 3, the papers' models as pure maths: the ExtenSA paper's simplified model (Eq. 4–5,
//! 9–16), feed-forward (Eq. 8) and load estimators; the BHA paper's inverse equilibrium models
//! (linear, constrained ELM), their cross-validation and its controllers (feed-forward + PID,
//! the active compliant mode). They know nothing of the simulator: a baseline policy (the
//! `policy` layer) feeds them observations, as the papers' authors fed them sensor readings.

pub mod bha;
pub mod extensa;

/// Mean and (population) standard deviation, as the papers report their spreads.
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    (mean, (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt())
}
