//! Box-constrained Levenberg–Marquardt on a residual function, with a central finite-difference
//! Jacobian whose 2p perturbed evaluations run in parallel (rayon), and the covariance
//! σ²(JᵀJ)⁻¹ at the solution.
//!
//! Written here rather than taken from a crate: the maintained Rust LM (`levenberg-marquardt`)
//! has no bounds and needs the Jacobian from the caller anyway, and the bounded solvers
//! (`argmin`'s) are not Gauss–Newton. The box is handled by projection: each trial step is
//! clipped to the box, and a parameter on a bound whose gradient points out of the box is held
//! there for the step (the projected LM of Kanzow, Yamashita & Fukushima 2004, without their
//! line search). The damping is Marquardt's, λ·diag(JᵀJ), so the step does not depend on the
//! parameters' units. A robust loss is handled by iteratively reweighted least squares.

use super::Loss;
use crate::error::Result;
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rayon::prelude::*;

/// Condition number of the scaled JᵀJ above which it counts as near-singular.
pub const SINGULAR_CONDITION: f64 = 1e8;

/// The loss of residuals: ½ Σ ρ(r).
pub fn cost(r: &[f64], loss: Loss) -> f64 {
    match loss {
        Loss::Linear => 0.5 * r.iter().map(|x| x * x).sum::<f64>(),
        Loss::Huber(c) => r.iter().map(|x| if x.abs() <= c { 0.5 * x * x } else { c * x.abs() - 0.5 * c * c }).sum(),
    }
}

/// IRLS weight of a residual (1 for least squares).
fn irls(x: f64, loss: Loss) -> f64 {
    match loss {
        Loss::Linear => 1.0,
        Loss::Huber(c) => {
            if x.abs() <= c {
                1.0
            } else {
                c / x.abs()
            }
        }
    }
}

/// A solution.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The parameters.
    pub x: Vec<f64>,
    /// Residuals there.
    pub r: Vec<f64>,
    /// Cost there.
    pub cost: f64,
    /// Iterations (Jacobians) taken.
    pub iterations: usize,
}

/// The residual function.
pub type Residuals<'a> = dyn Fn(&[f64]) -> Result<Vec<f64>> + Sync + 'a;

/// Central differences at `x` (one-sided at a bound), the 2p evaluations in parallel; column
/// `i` is ∂r/∂xᵢ.
pub fn jacobian(f: &Residuals, x: &[f64], r: &[f64], lo: &[f64], hi: &[f64], h: &[f64]) -> Result<DMatrix<f64>> {
    let p = x.len();
    let points: Vec<(usize, f64, f64)> = (0..p)
        .map(|i| {
            let up = (x[i] + h[i]).min(hi[i]);
            let down = (x[i] - h[i]).max(lo[i]);
            (i, up, down)
        })
        .collect();
    // A perturbed point the twin refuses (a stability check, a divergence) falls back to the
    // one-sided difference from the other side.
    let evals: Vec<(f64, Vec<f64>, f64, Vec<f64>)> = points
        .par_iter()
        .map(|&(i, up, down)| {
            let at = |v: f64| -> Result<Vec<f64>> {
                if v == x[i] {
                    return Ok(r.to_vec());
                }
                let mut y = x.to_vec();
                y[i] = v;
                f(&y)
            };
            let (a, b) = rayon::join(|| at(up), || at(down));
            match (a, b) {
                (Ok(a), Ok(b)) => Ok((up, a, down, b)),
                (Ok(a), Err(_)) => Ok((up, a, x[i], r.to_vec())),
                (Err(_), Ok(b)) => Ok((x[i], r.to_vec(), down, b)),
                (Err(e), Err(_)) => Err(e),
            }
        })
        .collect::<Result<_>>()?;
    let n = r.len();
    let mut j = DMatrix::zeros(n, p);
    for (i, (up, a, down, b)) in evals.iter().enumerate() {
        let d = up - down;
        if d > 0.0 {
            for k in 0..n {
                j[(k, i)] = (a[k] - b[k]) / d;
            }
        }
    }
    Ok(j)
}

/// Minimises `cost(f(x))` over the box from `x0`: [`descend`], restarted with a fresh
/// damping from where it stopped until a restart gains nothing (at most 4 restarts). The twin's
/// cost is rough at small scales, so one descent can stop in a dip whose walls a step of the
/// reset damping clears.
pub fn solve(
    f: &Residuals,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    steps: &dyn Fn(&[f64]) -> Vec<f64>,
    loss: Loss,
    max_iterations: usize,
) -> Result<Solution> {
    let mut sol = descend(f, x0, lo, hi, steps, loss, max_iterations)?;
    for _ in 0..4 {
        let again = descend(f, &sol.x, lo, hi, steps, loss, max_iterations)?;
        let gained = again.cost < sol.cost * (1.0 - 1e-9);
        sol = Solution { iterations: sol.iterations + again.iterations, ..if gained { again } else { sol } };
        if !gained {
            break;
        }
    }
    Ok(sol)
}

/// One Levenberg–Marquardt descent from `x0`.
pub fn descend(
    f: &Residuals,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    steps: &dyn Fn(&[f64]) -> Vec<f64>,
    loss: Loss,
    max_iterations: usize,
) -> Result<Solution> {
    let p = x0.len();
    let mut x: Vec<f64> = x0.iter().zip(lo.iter().zip(hi)).map(|(v, (l, h))| v.clamp(*l, *h)).collect();
    let mut r = f(&x)?;
    let mut c = cost(&r, loss);
    let mut lambda = 1e-3;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let h = steps(&x);
        let jac = jacobian(f, &x, &r, lo, hi, &h)?;
        let w: Vec<f64> = r.iter().map(|&v| irls(v, loss).sqrt()).collect();
        let jw = DMatrix::from_fn(r.len(), p, |k, i| w[k] * jac[(k, i)]);
        let rw = DVector::from_iterator(r.len(), r.iter().zip(&w).map(|(v, w)| v * w));
        let a = jw.transpose() * &jw;
        let g = jw.transpose() * rw;
        let dmax = (0..p).map(|i| a[(i, i)]).fold(0.0, f64::max);
        if dmax == 0.0 {
            break;
        }
        // Held: on a bound with the descent direction (−g) pointing out of the box.
        let held: Vec<bool> = (0..p).map(|i| (x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0)).collect();
        let mut accepted = false;
        let mut converged = false;
        while lambda < 1e10 {
            let mut m = a.clone();
            let mut rhs = -g.clone();
            for i in 0..p {
                m[(i, i)] += lambda * a[(i, i)].max(1e-12 * dmax);
                if held[i] {
                    for k in 0..p {
                        m[(i, k)] = 0.0;
                        m[(k, i)] = 0.0;
                    }
                    m[(i, i)] = 1.0;
                    rhs[i] = 0.0;
                }
            }
            let Some(delta) = m.cholesky().map(|ch| ch.solve(&rhs)) else {
                lambda *= 10.0;
                continue;
            };
            let trial: Vec<f64> = (0..p).map(|i| (x[i] + delta[i]).clamp(lo[i], hi[i])).collect();
            let moved = (0..p).map(|i| (trial[i] - x[i]).abs() / h[i].max(f64::MIN_POSITIVE)).fold(0.0, f64::max);
            if moved < 1e-4 {
                converged = true;
                break;
            }
            // A candidate the twin refuses (a cross-field contradiction, a divergence) is a
            // rejected step, not the end of the fit.
            let tr = f(&trial).ok().filter(|v| v.iter().all(|z| z.is_finite()));
            let tc = tr.as_ref().map_or(f64::INFINITY, |v| cost(v, loss));
            if tc < c {
                let gain = (c - tc) / c.max(f64::MIN_POSITIVE);
                x = trial;
                r = tr.expect("finite cost");
                c = tc;
                lambda = (lambda / 3.0).max(1e-9);
                accepted = true;
                converged = gain < 1e-10 || moved < 1e-2;
                break;
            }
            lambda *= 4.0;
        }
        if !accepted || converged {
            break;
        }
    }
    Ok(Solution { x, r, cost: c, iterations })
}

/// The covariance and what it says about identifiability.
#[derive(Debug, Clone)]
pub struct Covariance {
    /// σ² (JᵀJ)⁻¹.
    pub cov: Vec<Vec<f64>>,
    /// Correlations (NaN for a flat parameter).
    pub corr: Vec<Vec<f64>>,
    /// σ² = SSR / (N − p).
    pub sigma2: f64,
    /// Condition number of D JᵀJ D, D = diag(JᵀJ)^(−½), over the parameters that are not flat.
    pub condition: f64,
    /// Parameters whose residuals do not change at all.
    pub flat: Vec<bool>,
    /// The parameters with the largest components in the weakest direction.
    pub weakest: Vec<usize>,
}

/// σ²(JᵀJ)⁻¹ with σ² = SSR / (N − p), computed on the scaled JᵀJ (an eigen-decomposition with
/// eigenvalues floored at 10⁻¹⁴ of the largest, so a near-singular direction gets a huge but
/// finite variance and a warning instead of an error).
pub fn covariance(r: &[f64], j: &DMatrix<f64>, p: usize) -> Covariance {
    let n = r.len();
    let ssr: f64 = r.iter().map(|x| x * x).sum();
    let sigma2 = ssr / (n.saturating_sub(p)).max(1) as f64;
    let a = j.transpose() * j;
    let dmax = (0..p).map(|i| a[(i, i)]).fold(0.0, f64::max);
    let flat: Vec<bool> = (0..p).map(|i| a[(i, i)].is_nan() || a[(i, i)] <= 1e-20 * dmax.max(f64::MIN_POSITIVE)).collect();
    let d: Vec<f64> = (0..p).map(|i| if flat[i] { 0.0 } else { 1.0 / a[(i, i)].sqrt() }).collect();
    let keep: Vec<usize> = (0..p).filter(|&i| !flat[i]).collect();
    let q = keep.len();
    let mut cov = vec![vec![f64::NAN; p]; p];
    let mut corr = vec![vec![f64::NAN; p]; p];
    let mut condition = f64::INFINITY;
    let mut weakest = Vec::new();
    if q > 0 {
        let s = DMatrix::from_fn(q, q, |u, v| d[keep[u]] * a[(keep[u], keep[v])] * d[keep[v]]);
        let eig = SymmetricEigen::new(s);
        let emax = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
        let emin = eig.eigenvalues.iter().cloned().fold(f64::INFINITY, f64::min);
        condition = emax / emin.max(f64::MIN_POSITIVE);
        let kmin = (0..q).min_by(|&u, &v| eig.eigenvalues[u].total_cmp(&eig.eigenvalues[v])).unwrap_or(0);
        let vmin = eig.eigenvectors.column(kmin);
        let big = vmin.iter().map(|x| x.abs()).fold(0.0, f64::max);
        weakest = (0..q).filter(|&u| vmin[u].abs() >= 0.3 * big).map(|u| keep[u]).collect();
        let floor = 1e-14 * emax;
        let inv = DMatrix::from_fn(q, q, |u, v| {
            (0..q).map(|k| eig.eigenvectors[(u, k)] * eig.eigenvectors[(v, k)] / eig.eigenvalues[k].max(floor)).sum::<f64>()
        });
        for u in 0..q {
            for v in 0..q {
                let (i, k) = (keep[u], keep[v]);
                cov[i][k] = sigma2 * d[i] * inv[(u, v)] * d[k];
            }
        }
        for u in 0..q {
            for v in 0..q {
                let (i, k) = (keep[u], keep[v]);
                corr[i][k] = cov[i][k] / (cov[i][i] * cov[k][k]).sqrt();
            }
        }
    }
    for i in 0..p {
        if flat[i] {
            cov[i][i] = f64::INFINITY;
        }
    }
    Covariance { cov, corr, sigma2, condition, flat, weakest }
}

impl Covariance {
    /// The same with σ² over `n_eff` independent residuals of the `n` (σ² = SSR / (n_eff − p)
    /// instead of SSR / (n − p)), the covariance scaled with it: for residuals weighted so that
    /// a sample repeated over several rows counts once in all (a sensor slower than the log).
    pub fn with_independent(mut self, n: usize, n_eff: f64, p: usize) -> Self {
        let factor = (n.saturating_sub(p)).max(1) as f64 / (n_eff - p as f64).max(1.0);
        self.sigma2 *= factor;
        for row in self.cov.iter_mut() {
            for c in row.iter_mut() {
                *c *= factor;
            }
        }
        self
    }

    /// The same with the spread of a simulated closed loop added: `deviations` are M runs of
    /// the replay's stochastic closed loop, each as its weighted deviation from their mean in
    /// the residuals' layout, and the fit compared the log with the mean of `k` runs. A rig's
    /// log strays from the mean run as these runs do (the controller's decisions follow its
    /// sensor's noise, and a hold settles wherever in the deadzone the valve closed, for the
    /// rest of the hold), and the fitted mean of `k` runs strays by 1/k of that; neither is
    /// white, so σ² (JᵀJ)⁻¹ misses it. With A = JᵀJ and S = Σ_m (Jᵀ d_m)(Jᵀ d_m)ᵀ / (M − 1)
    /// the covariance gains (1 + 1/k) A⁻¹ S A⁻¹, the sandwich of simulated least squares
    /// (Gouriéroux & Monfort, *Simulation-Based Econometric Methods*, 1996, ch. 2; Lee &
    /// Ingram 1991 for the 1 + 1/k); with `k` None it gains A⁻¹ S A⁻¹ only, the simulated
    /// mean's own error being measured instead ([`Self::with_simulation_error`]). The runs' deviations carry the trajectory's spread only
    /// (not the sensor's white noise, which σ² (JᵀJ)⁻¹ holds); σ² also counts the spread once
    /// as if it were white, so the sum errs wide by that share (σ² − 1 where the weights are
    /// the sensors' noise). Returns the covariance and, per parameter, the factor its standard
    /// error grew by.
    pub fn with_realisations(mut self, j: &DMatrix<f64>, deviations: &[Vec<f64>], k: Option<usize>) -> (Self, Vec<f64>) {
        let p = self.cov.len();
        let mut widening = vec![1.0; p];
        let m = deviations.len();
        if m < 2 || k == Some(0) || !self.sigma2.is_finite() || self.sigma2 <= 0.0 {
            return (self, widening);
        }
        let keep: Vec<usize> = (0..p).filter(|&i| !self.flat[i]).collect();
        let q = keep.len();
        // A⁻¹ over the identified parameters: the covariance without its σ².
        let a_inv = DMatrix::from_fn(q, q, |u, v| self.cov[keep[u]][keep[v]] / self.sigma2);
        let mut s = DMatrix::<f64>::zeros(q, q);
        for d in deviations {
            let g = DVector::from_fn(q, |u, _| (0..d.len()).map(|row| j[(row, keep[u])] * d[row]).sum::<f64>());
            s += &g * g.transpose();
        }
        s /= (m - 1) as f64;
        let extra = &a_inv * s * &a_inv * (1.0 + k.map_or(0.0, |k| 1.0 / k as f64));
        for u in 0..q {
            let i = keep[u];
            let before = self.cov[i][i];
            for v in 0..q {
                self.cov[i][keep[v]] += extra[(u, v)];
            }
            widening[i] = (self.cov[i][i] / before).sqrt();
        }
        self.correlate(&keep);
        (self, widening)
    }

    /// The same with the simulation's own error measured: `estimates` are the fits of one log
    /// on independent sets of simulated realisations (an averaged replay's refits), and the
    /// reported value is their mean, so the covariance gains their sample covariance over
    /// their count, C / n with C = Σ (x_j − x̄)(x_j − x̄)ᵀ / (n − 1). This is the simulated
    /// mean's 1/k term of [`Self::with_realisations`] as it is, where that term assumes a
    /// smooth cost (an averaged closed loop's is rough, and its minimum moves further from one
    /// set of realisations to another; Gouriéroux & Monfort 1996, ch. 2, on simulators that
    /// are not smooth). Fewer than two estimates leave it unchanged.
    pub fn with_simulation_error(mut self, estimates: &[Vec<f64>]) -> Self {
        let n = estimates.len();
        if n < 2 {
            return self;
        }
        let p = self.cov.len();
        let keep: Vec<usize> = (0..p).filter(|&i| !self.flat[i]).collect();
        let mean: Vec<f64> = (0..p).map(|i| estimates.iter().map(|x| x[i]).sum::<f64>() / n as f64).collect();
        for &i in &keep {
            for &l in &keep {
                let c = estimates.iter().map(|x| (x[i] - mean[i]) * (x[l] - mean[l])).sum::<f64>() / (n - 1) as f64;
                self.cov[i][l] += c / n as f64;
            }
        }
        self.correlate(&keep);
        self
    }

    /// The correlations of the parameters `keep` from the covariance.
    fn correlate(&mut self, keep: &[usize]) {
        for &i in keep {
            for &l in keep {
                self.corr[i][l] = self.cov[i][l] / (self.cov[i][i] * self.cov[l][l]).sqrt();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exponential decay y = a e^{−b t} + noise: LM recovers (a, b) within the CI, and the
    /// box holds a parameter pushed against it.
    #[test]
    fn recovers_an_exponential_and_respects_the_box() {
        let t: Vec<f64> = (0..50).map(|k| k as f64 * 0.1).collect();
        let noise: Vec<f64> = (0..50).map(|k| 0.01 * ((k * 7919 % 13) as f64 - 6.0) / 6.0).collect();
        let y: Vec<f64> = t.iter().zip(&noise).map(|(t, e)| 2.0 * (-0.7 * t).exp() + e).collect();
        let f = |x: &[f64]| -> Result<Vec<f64>> { Ok(t.iter().zip(&y).map(|(t, y)| x[0] * (-x[1] * t).exp() - y).collect()) };
        let steps = |x: &[f64]| x.iter().map(|v| 1e-6 * v.abs().max(1.0)).collect::<Vec<_>>();
        let s = solve(&f, &[1.0, 2.0], &[0.0, 0.0], &[10.0, 10.0], &steps, Loss::Linear, 50).unwrap();
        assert!((s.x[0] - 2.0).abs() < 0.02 && (s.x[1] - 0.7).abs() < 0.02, "{:?}", s.x);
        let j = jacobian(&f, &s.x, &s.r, &[0.0, 0.0], &[10.0, 10.0], &steps(&s.x)).unwrap();
        let c = covariance(&s.r, &j, 2);
        for (k, truth) in [2.0, 0.7].iter().enumerate() {
            assert!((s.x[k] - truth).abs() < 3.0 * c.cov[k][k].sqrt(), "param {k}: {} ± {}", s.x[k], c.cov[k][k].sqrt());
        }
        // The box: a ≤ 1.5 holds a on its bound.
        let s = solve(&f, &[1.0, 2.0], &[0.0, 0.0], &[1.5, 10.0], &steps, Loss::Linear, 50).unwrap();
        assert_eq!(s.x[0], 1.5);
        // Huber: one gross outlier barely moves the fit.
        let mut y2 = y.clone();
        y2[10] += 5.0;
        let g = |x: &[f64]| -> Result<Vec<f64>> { Ok(t.iter().zip(&y2).map(|(t, y)| (x[0] * (-x[1] * t).exp() - y) / 0.01).collect()) };
        let lin = solve(&g, &[1.0, 2.0], &[0.0, 0.0], &[10.0, 10.0], &steps, Loss::Linear, 50).unwrap();
        let hub = solve(&g, &[1.0, 2.0], &[0.0, 0.0], &[10.0, 10.0], &steps, Loss::Huber(1.345), 100).unwrap();
        assert!((hub.x[1] - 0.7).abs() < (lin.x[1] - 0.7).abs(), "huber {:?} vs linear {:?}", hub.x, lin.x);
    }

    /// A level fitted to n rows whose runs stray by a constant offset c over the whole run (a
    /// hold settling at a different pressure each run): the white covariance σ²/n shrinks with
    /// n, the level's true variance does not, and the sandwich adds (1 + 1/k) var(c) exactly.
    #[test]
    fn a_closed_loops_spread_adds_its_sandwich() {
        let n = 200;
        let j = DMatrix::from_element(n, 1, 1.0);
        let r: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let white = covariance(&r, &j, 1);
        assert!((white.cov[0][0] - white.sigma2 / n as f64).abs() < 1e-15);
        let offsets = [0.3, -0.1, 0.5, -0.7];
        let mean = offsets.iter().sum::<f64>() / 4.0;
        let var = offsets.iter().map(|c| (c - mean) * (c - mean)).sum::<f64>() / 3.0;
        let deviations: Vec<Vec<f64>> = offsets.iter().map(|c| vec![c - mean; n]).collect();
        let (spread, widening) = covariance(&r, &j, 1).with_realisations(&j, &deviations, Some(8));
        let want = white.cov[0][0] + (1.0 + 1.0 / 8.0) * var;
        assert!((spread.cov[0][0] - want).abs() < 1e-12 * want, "{} vs {want}", spread.cov[0][0]);
        assert!((widening[0] - (want / white.cov[0][0]).sqrt()).abs() < 1e-9);
        assert_eq!(spread.corr[0][0], 1.0);
        // No runs, or one: nothing to estimate the spread from, the covariance unchanged.
        let (same, w) = covariance(&r, &j, 1).with_realisations(&j, &deviations[..1], Some(8));
        assert_eq!((same.cov[0][0], w[0]), (white.cov[0][0], 1.0));
        // The simulated mean's error measured instead: the rig's run alone, A⁻¹ S A⁻¹.
        let (run, _) = covariance(&r, &j, 1).with_realisations(&j, &deviations, None);
        assert!((run.cov[0][0] - (white.cov[0][0] + var)).abs() < 1e-12 * want);
    }

    /// Refits of two parameters on independent realisations: the mean's covariance gains their
    /// sample covariance over their count, cross term included; a flat parameter gains nothing
    /// and one estimate changes nothing.
    #[test]
    fn the_refits_spread_enters_as_the_means_error() {
        let n = 50;
        let j = DMatrix::from_fn(n, 3, |k, i| if i == 2 { 0.0 } else { 1.0 + (k * (i + 1)) as f64 * 0.01 });
        let r: Vec<f64> = (0..n).map(|k| ((k * 7919) % 13) as f64 / 13.0 - 0.5).collect();
        let base = covariance(&r, &j, 3);
        assert!(base.flat[2] && !base.flat[0] && !base.flat[1]);
        let est = [vec![1.0, 2.0, 5.0], vec![1.2, 1.9, 6.0], vec![0.9, 2.3, 4.0], vec![1.1, 1.8, 5.0]];
        let m = [1.05, 2.0];
        let c = |a: usize, b: usize| est.iter().map(|x| (x[a] - m[a]) * (x[b] - m[b])).sum::<f64>() / 3.0;
        let with = base.clone().with_simulation_error(&est);
        for (a, b) in [(0, 0), (0, 1), (1, 1)] {
            let want = base.cov[a][b] + c(a, b) / 4.0;
            assert!((with.cov[a][b] - want).abs() < 1e-12 * want.abs().max(1e-12), "({a},{b}): {} vs {want}", with.cov[a][b]);
        }
        assert_eq!(with.cov[2][2].to_bits(), base.cov[2][2].to_bits());
        let corr = with.cov[0][1] / (with.cov[0][0] * with.cov[1][1]).sqrt();
        assert!((with.corr[0][1] - corr).abs() < 1e-15);
        let one = base.clone().with_simulation_error(&est[..1]);
        assert_eq!(one.cov[0][0].to_bits(), base.cov[0][0].to_bits());
    }

    #[test]
    fn a_flat_parameter_is_reported_flat() {
        let f = |x: &[f64]| -> Result<Vec<f64>> { Ok((0..10).map(|k| x[0] - k as f64).collect()) };
        let j = jacobian(&f, &[1.0, 1.0], &f(&[1.0, 1.0]).unwrap(), &[0.0, 0.0], &[5.0, 5.0], &[1e-3, 1e-3]).unwrap();
        let c = covariance(&f(&[1.0, 1.0]).unwrap(), &j, 2);
        assert_eq!(c.flat, vec![false, true]);
        assert!(c.cov[1][1].is_infinite());
    }
}
