//! The fit's judgement of itself (docs/fitting.md "Reading the result"): whether the residuals
//! look like the sensors' white noise, whether the starts agree, and whether the cost is the
//! parabola the linearised intervals assume, at the intervals' own scale. Each finding is a
//! sentence for the fit's warnings.

use super::{Log, StartResult};
use crate::sim::Model;
use nalgebra::DMatrix;

/// Autocorrelation (at the lag of independent samples) above which a signal's residuals are
/// reported as not white.
pub const WHITE_LIMIT: f64 = 0.5;

/// σ² above which the residuals are reported as larger than the sensors' noise.
pub const SIGMA2_LIMIT: f64 = 2.0;

/// Autocorrelation ρ = Σ rₖ rₖ₊ₘ / Σ rₖ² of each signal's residuals at the fit at the lag m of
/// its sensor's independent samples ([`super::Signal::independent_lag`]: 1 for a sensor at
/// least as fast as the log, 2 for a 50 Hz one in a 100 Hz log, whose held samples repeat their
/// noise), pooled over the logs (pairs never span two logs), in the order the signals first
/// appear, with their lags. `r` is the residual vector in [`super::Problem::residuals`]' order:
/// every log, signal and row.
pub fn residual_autocorrelation(logs: &[Log], r: &[f64], model: &Model) -> Vec<(String, usize, f64)> {
    let mut acc: Vec<(String, usize, f64, f64)> = Vec::new();
    let mut at = 0;
    for log in logs {
        let n = log.len();
        for (s, _) in &log.signals {
            let seg = &r[at..at + n];
            at += n;
            let name = s.name();
            let lag = s.independent_lag(model);
            let k = match acc.iter().position(|(m, _, _, _)| *m == name) {
                Some(k) => k,
                None => {
                    acc.push((name, lag, 0.0, 0.0));
                    acc.len() - 1
                }
            };
            acc[k].2 += seg.iter().zip(seg.iter().skip(lag)).map(|(a, b)| a * b).sum::<f64>();
            acc[k].3 += seg.iter().map(|x| x * x).sum::<f64>();
        }
    }
    acc.into_iter().map(|(name, lag, num, den)| (name, lag, if den > 0.0 { num / den } else { 0.0 })).collect()
}

/// The warning for residuals that are correlated from sample to sample: with an
/// autocorrelation ρ between independent samples (an AR(1) error), N of them carry as much as
/// N (1 − ρ)/(1 + ρ) independent ones, so the linearised intervals are too narrow by about
/// √((1 + ρ)/(1 − ρ)) (Box, Jenkins & Reinsel, *Time Series Analysis*, the variance of a mean of
/// an AR(1) series).
pub fn whiteness_warnings(rho: &[(String, usize, f64)]) -> Vec<String> {
    rho.iter()
        .filter(|(_, _, r)| *r > WHITE_LIMIT)
        .map(|(name, lag, r)| {
            let factor = ((1.0 + r) / (1.0 - r).max(1e-6)).sqrt();
            format!(
                "{name}: residuals are correlated from sample to sample (autocorrelation {r:.2} at {lag} row(s)), not the sensor's \
                 white noise: the twin misses a slow effect (or a closed loop's own variation), and the intervals are about \
                 {factor:.1}× too narrow"
            )
        })
        .collect()
}

/// Why a start's end (residuals `r`, values `x` in the box `lo`..`hi`) looks like a local
/// minimum rather than the fit: σ² = Σ r² / (N_eff − p) (`n_eff` independent residuals) above
/// [`SIGMA2_LIMIT`], residuals
/// correlated from sample to sample, or a value on its bound. `None` when none holds.
pub fn trouble(logs: &[Log], r: &[f64], x: &[f64], lo: &[f64], hi: &[f64], model: &Model, n_eff: f64) -> Option<String> {
    let sigma2 = r.iter().map(|v| v * v).sum::<f64>() / (n_eff - x.len() as f64).max(1.0);
    let mut why = Vec::new();
    if sigma2 > SIGMA2_LIMIT {
        why.push(format!("σ² = {sigma2:.2}"));
    }
    if let Some((name, _, rho)) = residual_autocorrelation(logs, r, model).into_iter().find(|(_, _, rho)| *rho > WHITE_LIMIT) {
        why.push(format!("{name}'s residuals correlated, {rho:.2}"));
    }
    let at = |v: f64, b: f64, w: f64| (v - b).abs() <= 1e-9 * w.max(f64::MIN_POSITIVE);
    if x.iter().zip(lo.iter().zip(hi)).any(|(&v, (&l, &h))| at(v, l, h - l) || at(v, h, h - l)) {
        why.push("a value on its bound".into());
    }
    (!why.is_empty()).then(|| why.join(", "))
}

/// The warning for σ² well above 1.
pub fn sigma2_warning(sigma2: f64) -> Option<String> {
    (sigma2 > SIGMA2_LIMIT).then(|| {
        format!(
            "σ² = {sigma2:.2}: the residuals are {:.1}× the sensors' noise, so the twin does not reproduce the logs within noise \
             (another field is wrong, the twin lacks an effect, or the weights understate the noise); the intervals are scaled \
             by √σ² and hold only if the rest of the twin is right",
            sigma2.sqrt()
        )
    })
}

/// The starts grouped by where they ended: two ends are the same minimum when they differ by
/// less than 4 standard errors (`std`) in every parameter (a parameter without a finite
/// positive std compares relative to its box, 1 %). Groups in order of their best cost; each
/// holds indices into `starts`.
pub fn basins(starts: &[StartResult], std: &[f64], boxes: &[(f64, f64)]) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..starts.len()).collect();
    order.sort_by(|&a, &b| starts[a].cost.total_cmp(&starts[b].cost));
    let tol: Vec<f64> =
        std.iter().zip(boxes).map(|(&s, &(lo, hi))| if s.is_finite() && s > 0.0 { 4.0 * s } else { 0.01 * (hi - lo) }).collect();
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for k in order {
        let same = |g: &Vec<usize>| starts[g[0]].to.iter().zip(&starts[k].to).zip(&tol).all(|((a, b), t)| (a - b).abs() <= *t);
        match groups.iter_mut().find(|g| same(g)) {
            Some(g) => g.push(k),
            None => groups.push(vec![k]),
        }
    }
    groups
}

/// Δχ² = 2 Δcost / σ² below which two minima fit the logs equally well (χ²₁'s 95 % point).
pub const BASIN_CHI2: f64 = 3.84;

/// The warning for starts that ended in different minima which the logs cannot tell apart:
/// another minimum whose cost is within Δχ² = 2 (c − c_best)/σ² < [`BASIN_CHI2`] of the best's.
/// Minima that fit clearly worse are only counted (`diagnostics.basins`).
pub fn basins_warning(starts: &[StartResult], groups: &[Vec<usize>], sigma2: f64) -> Option<String> {
    let best = groups.first().map(|g| starts[g[0]].cost)?;
    let close: Vec<&Vec<usize>> = groups.iter().filter(|g| 2.0 * (starts[g[0]].cost - best) / sigma2 < BASIN_CHI2).collect();
    (close.len() > 1).then(|| {
        let ends: Vec<String> =
            close.iter().map(|g| format!("{:?} (cost {:.6e}, {} start(s))", starts[g[0]].to, starts[g[0]].cost, g.len())).collect();
        format!(
            "the starts ended in {} minima that fit the logs equally well (Δχ² < {BASIN_CHI2}): {}; the best is reported, but \
             the logs do not decide between them",
            close.len(),
            ends.join(", ")
        )
    })
}

/// The cost rise ½ dᵀ (JᵀJ) d that the linearisation predicts for a step `d` (Gauss–Newton,
/// of the cost ½ Σ r²).
pub fn predicted_rise(j: &DMatrix<f64>, d: &[f64]) -> f64 {
    let jd = j * nalgebra::DVector::from_column_slice(d);
    0.5 * jd.norm_squared()
}

/// Below this ratio of the actual to the predicted rise at 2 standard errors, the interval
/// overstates what the logs say on that side.
pub const CURVATURE_LIMIT: f64 = 0.25;

/// How the cost at ±2 standard errors compares with the parabola the intervals assume: the
/// warning when, on either side, it rises by less than [`CURVATURE_LIMIT`] of the prediction
/// (or falls): the cost is ragged or its minimum lies elsewhere at the interval's scale, and
/// the interval is narrower than the logs warrant; or when it rises by more than
/// 1/[`CURVATURE_LIMIT`] on both sides: the fit sits in a local well of a ragged cost,
/// narrower than the slope the Jacobian's wide differences see, and the well need not be the
/// trend's minimum. A steep rise on one side only (the interval is wide there) is reported in
/// the diagnostics only. `ratio` are the actual rises below and above over the predicted ones,
/// `predicted` their mean.
/// `widened` is the factor the closed loop's run-to-run spread and the refits' spread widened
/// the field's standard error by (1 without them; `lm::Covariance::with_realisations`,
/// `lm::Covariance::with_simulation_error`).
pub fn curvature_warning(field: &str, ratio: [f64; 2], predicted: f64, widened: f64) -> Option<String> {
    let rises = format!(
        "2 standard errors below and above the fit it rises {:.3} and {:.3} times the predicted {predicted:.3e}",
        ratio[0], ratio[1]
    );
    // A NaN ratio (a rollout's cost not a number) counts as flat.
    if ratio.iter().any(|r| r.is_nan() || *r < CURVATURE_LIMIT) {
        Some(format!(
            "{field}: the cost is flatter than the interval assumes ({rises}): a ragged cost (e.g. a closed loop's discrete valve \
             decisions) or a minimum not resolved, so the logs pin it down less than the interval says"
        ))
    } else if ratio.iter().all(|r| *r > 1.0 / CURVATURE_LIMIT) {
        let tail = if widened > 1.05 {
            format!(
                "these probes sit 2 of the noise's standard errors out, and the interval, widened ×{widened:.2} by the closed \
                 loop's run-to-run spread (and the refits' spread), reaches past them"
            )
        } else {
            "the interval is not calibrated".to_string()
        };
        Some(format!(
            "{field}: the cost near the fit is steeper than the Jacobian's differences say ({rises}): a kink in the cost (the \
             interval is then wider than needed) or a local well of a ragged cost (the fit may then sit off the trend's minimum \
             by up to the well's width); {tail}"
        ))
    } else {
        None
    }
}

/// One parameter's curvature check: its index, the actual rise over the predicted one below
/// and above the fit, and the mean predicted rise.
pub type CurvatureCheck = (usize, [f64; 2], f64);

/// For each parameter i that is not skipped (flat, or on a grid: a delay's cost is a staircase
/// by construction, so the gridded ones are held), the cost at x ± 2 std_i along the
/// linearised profile: the direction C[·, i] / std_i, C = σ² (JᵀJ)⁻¹ over the parameters not
/// held, in which the others follow parameter i as their correlations say (so the rise a
/// parabola predicts is 2σ² whatever the correlations), shortened to stay in the box.
/// Returns (i, actual rise over predicted below and above, mean predicted rise) per parameter
/// checked, and the point of lowest cost probed if it is below `c0` (the minimum lies beyond
/// it); evaluates `cost` (a rollout of every log) twice per parameter checked.
#[allow(clippy::too_many_arguments)]
pub fn curvature_checks(
    cost: &dyn Fn(&[f64]) -> crate::error::Result<f64>,
    x: &[f64],
    c0: f64,
    sigma2: f64,
    skip: &[bool],
    lo: &[f64],
    hi: &[f64],
    j: &DMatrix<f64>,
) -> crate::error::Result<(Vec<CurvatureCheck>, Option<Vec<f64>>)> {
    let p = x.len();
    let mut out = Vec::new();
    let mut lower: Option<(Vec<f64>, f64)> = None;
    let keep: Vec<usize> = (0..p).filter(|&k| !skip[k]).collect();
    let jk = DMatrix::from_fn(j.nrows(), keep.len(), |r, c| j[(r, keep[c])]);
    let Some(inv) = (jk.transpose() * &jk).try_inverse() else {
        return Ok((out, None));
    };
    for (u, &i) in keep.iter().enumerate() {
        let std = (sigma2 * inv[(u, u)]).sqrt();
        if !(std.is_finite() && std > 0.0) {
            continue;
        }
        let mut dir = vec![0.0; p];
        for (v, &k) in keep.iter().enumerate() {
            dir[k] = 2.0 * sigma2 * inv[(v, u)] / std;
        }
        let mut ratio = [1.0; 2];
        let mut predicted = 0.0;
        for (s, sign) in [-1.0, 1.0].into_iter().enumerate() {
            // The largest fraction of the step that stays in the box.
            let t = (0..p)
                .map(|k| {
                    let d = sign * dir[k];
                    if d > 0.0 {
                        ((hi[k] - x[k]) / d).min(1.0)
                    } else if d < 0.0 {
                        ((lo[k] - x[k]) / d).min(1.0)
                    } else {
                        1.0
                    }
                })
                .fold(1.0, f64::min);
            if t <= 0.0 {
                // On a bound: that side says nothing.
                continue;
            }
            let d: Vec<f64> = dir.iter().map(|v| sign * t * v).collect();
            let y: Vec<f64> = x.iter().zip(&d).map(|(a, b)| a + b).collect();
            let pred = predicted_rise(j, &d);
            let c = cost(&y)?;
            if c < c0 && lower.as_ref().is_none_or(|(_, b)| c < *b) {
                lower = Some((y.clone(), c));
            }
            ratio[s] = (c - c0) / pred;
            predicted += 0.5 * pred;
        }
        out.push((i, ratio, predicted));
    }
    Ok((out, lower.map(|(y, _)| y)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start(to: Vec<f64>, cost: f64) -> StartResult {
        StartResult { from: to.clone(), to, cost, iterations: 1 }
    }

    #[test]
    fn starts_within_four_std_are_one_minimum() {
        let s = vec![start(vec![1.0], 5.0), start(vec![1.03], 5.1), start(vec![2.0], 9.0)];
        let g = basins(&s, &[0.01], &[(0.0, 10.0)]);
        assert_eq!(g, vec![vec![0, 1], vec![2]]);
        // Cost 9 against 5 at σ² = 1 is Δχ² = 8: clearly worse, not warned about; at σ² = 4, 2.
        assert!(basins_warning(&s, &g, 1.0).is_none());
        assert!(basins_warning(&s, &g, 4.0).unwrap().contains("2 minima that fit the logs equally well"));
        assert!(basins_warning(&s[..2], &basins(&s[..2], &[0.01], &[(0.0, 10.0)]), 4.0).is_none());
    }

    #[test]
    fn a_parabola_passes_and_a_ripple_fails() {
        // A linear model's cost is its parabola: every ratio 1, along the profile whatever
        // the correlation, and the predicted rise 2σ².
        let j = DMatrix::from_row_slice(4, 2, &[1.0, 0.9, 2.0, 1.7, 0.5, 0.6, 1.0, 1.1]);
        let r0 = [0.3, -0.2, 0.1, 0.25];
        let cost = |x: &[f64]| -> crate::error::Result<f64> {
            Ok(0.5 * (0..4).map(|k| (r0[k] + j[(k, 0)] * x[0] + j[(k, 1)] * x[1]).powi(2)).sum::<f64>())
        };
        // The least-squares solution and its covariance σ² (JᵀJ)⁻¹ with σ² = 1.
        let a = j.transpose() * &j;
        let inv = a.clone().try_inverse().unwrap();
        let g = j.transpose() * nalgebra::DVector::from_column_slice(&r0);
        let x = -(&inv * g);
        let x = [x[0], x[1]];
        let c0 = cost(&x).unwrap();
        let (checks, lower) = curvature_checks(&cost, &x, c0, 1.0, &[false, false], &[-1e9; 2], &[1e9; 2], &j).unwrap();
        assert!(lower.is_none());
        assert_eq!(checks.len(), 2);
        for (_, ratio, predicted) in checks {
            assert!((ratio[0] - 1.0).abs() < 1e-9 && (ratio[1] - 1.0).abs() < 1e-9, "{ratio:?}");
            assert!((predicted - 2.0).abs() < 1e-9, "{predicted}");
        }
        assert!(curvature_warning("a", [1.0, 1.1], 1.0, 1.0).is_none());
        assert!(curvature_warning("a", [-0.5, 1.0], 1.0, 1.0).is_some());
        assert!(curvature_warning("a", [f64::NAN, 1.0], 1.0, 1.0).is_some());
        // Steeper than the parabola on one side: the interval is conservative there, not a
        // warning; on both: a local well.
        assert!(curvature_warning("a", [20.0, 1.0], 1.0, 1.0).is_none());
        assert!(curvature_warning("a", [9.0, 4.5], 1.0, 1.0).is_some_and(|w| w.ends_with("not calibrated")));
        assert!(curvature_warning("a", [9.0, 4.5], 1.0, 1.8)
            .is_some_and(|w| w.contains("widened ×1.80 by the closed loop's run-to-run spread")));
    }

    #[test]
    fn white_noise_is_white_and_a_random_walk_is_not() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let white: Vec<f64> = (0..4000).map(|_| StandardNormal.sample(&mut rng)).collect();
        let mut walk = white.clone();
        for k in 1..walk.len() {
            walk[k] = 0.95 * walk[k - 1] + white[k];
        }
        let rho = |r: &[f64]| r.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / r.iter().map(|x| x * x).sum::<f64>();
        assert!(rho(&white).abs() < 0.05);
        assert!((rho(&walk) - 0.95).abs() < 0.03);
        let w = whiteness_warnings(&[("s".into(), 1, rho(&walk)), ("t".into(), 1, rho(&white))]);
        assert_eq!(w.len(), 1);
        assert!(w[0].starts_with("s: "));
    }

    #[test]
    fn sigma2_near_one_is_quiet() {
        assert!(sigma2_warning(1.2).is_none());
        assert!(sigma2_warning(11.2).unwrap().contains("3.3×"));
    }
}
