//! Constant-curvature kinematics in non-singular coordinates (Webster & Jones 2010).
//!
//! A section has configuration (l, u, v): centreline length l and bending u = α cos β,
//! v = α sin β, with α the bending angle and β its direction. Bending toward β shortens the
//! bellows on that side: a bellows at angle θ on radius R has length l − R (u cos θ + v sin θ).
//! With ω = (−v, u, 0) the rotation is Rodrigues' R = I + f1 \[ω\]× + f2 \[ω\]×² and the section's
//! end point is p = l (f2 u, f2 v, f1), where f1 = sin α/α and f2 = (1 − cos α)/α² are smooth
//! functions of s = α² (series near α = 0), so nothing is singular at the straight pose.
//!
//! Everything here is generic over the lane type ([`Real`]): one section of one arm (`f64`) or
//! the same section of a pack of arms.

use crate::lanes::{pick, Real};

/// 3-vector.
pub type V3<R = f64> = [R; 3];
/// 3×3 matrix, row major.
pub type M3<R = f64> = [[R; 3]; 3];

/// f1 = sin α/α, f2 = (1 − cos α)/α² and their derivatives with respect to s = α².
#[inline(always)]
pub fn cc_funcs<R: Real>(s: R) -> (R, R, R, R) {
    let one = R::splat(1.0);
    let [f1, f2, d1, d2] = pick!(
        s.lt(R::splat(1e-2)),
        {
            let f1 = one - s / 6.0 * (one - s / 20.0 * (one - s / 42.0 * (one - s / 72.0)));
            let f2 = R::splat(0.5) - s / 24.0 * (one - s / 30.0 * (one - s / 56.0 * (one - s / 90.0)));
            let d1 = R::splat(-1.0 / 6.0) + s / 60.0 - s * s / 1680.0 + s * s * s / 90720.0;
            let d2 = R::splat(-1.0 / 24.0) + s / 360.0 - s * s / 13440.0 + s * s * s / 907200.0;
            [f1, f2, d1, d2]
        },
        {
            let a = s.sqrt();
            let (sn, cs) = a.sin_cos();
            let f1 = sn / a;
            let f2 = (one - cs) / s;
            let d1 = (a * cs - sn) / (a * 2.0 * s);
            let d2 = (a * 0.5 * sn - (one - cs)) / (s * s);
            [f1, f2, d1, d2]
        }
    );
    (f1, f2, d1, d2)
}

/// [`cc_funcs`] and the second derivatives f1'', f2'' with respect to s (for the velocity
/// products): (f1, f2, f1', f2', f1'', f2''). From f1' = (cos α − f1)/(2s) and
/// f2' = (f1/2 − f2)/s: f1'' = −(f1 + 6 f1')/(4s), f2'' = (f1'/2 − 2 f2')/s; series near 0.
#[inline(always)]
pub fn cc_funcs2<R: Real>(s: R) -> (R, R, R, R, R, R) {
    let (f1, f2, d1, d2) = cc_funcs(s);
    let [e1, e2] = pick!(
        s.lt(R::splat(1e-2)),
        {
            let e1 = R::splat(1.0 / 60.0) - s / 840.0 + s * s / 30240.0 - s * s * s / 1995840.0;
            let e2 = R::splat(1.0 / 360.0) - s / 6720.0 + s * s / 302400.0 - s * s * s / 23950080.0;
            [e1, e2]
        },
        [-(f1 + d1 * 6.0) / (s * 4.0), (d1 * 0.5 - d2 * 2.0) / s]
    );
    (f1, f2, d1, d2, e1, e2)
}

/// A section's first and second rates along a constant coordinate velocity (l̇, u̇, v̇):
/// Ṙ, ṗ and R̈, p̈ with q̈ = 0 (the velocity-product part of the section's acceleration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionRates<R = f64> {
    /// Ṙ = Σ ∂R/∂q_j q̇_j.
    pub rd: M3<R>,
    /// ṗ.
    pub pd: V3<R>,
    /// R̈ = Σ ∂²R/∂q_j∂q_k q̇_j q̇_k.
    pub rdd: M3<R>,
    /// p̈ likewise.
    pub pdd: V3<R>,
}

impl<R: Real> SectionRates<R> {
    /// A placeholder (at rest) for initialising arrays.
    #[inline(always)]
    pub fn zero() -> Self {
        let z = R::zero();
        SectionRates { rd: [[z; 3]; 3], pd: [z; 3], rdd: [[z; 3]; 3], pdd: [z; 3] }
    }
}

/// One section's transform and its derivatives with respect to (l, u, v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionKin<R = f64> {
    /// Rotation from the section's base frame to its end frame.
    pub r: M3<R>,
    /// End point in the base frame.
    pub p: V3<R>,
    /// ∂p/∂l, ∂p/∂u, ∂p/∂v.
    pub dp: [V3<R>; 3],
    /// ∂R/∂u, ∂R/∂v (R does not depend on l).
    pub dr: [M3<R>; 2],
}

impl SectionKin {
    /// A placeholder (straight, zero length) for initialising arrays.
    pub const ZERO: SectionKin = SectionKin { r: I3, p: [0.0; 3], dp: [[0.0; 3]; 3], dr: [[[0.0; 3]; 3]; 2] };
}

impl<R: Real> SectionKin<R> {
    /// A placeholder (straight, zero length) for initialising arrays.
    #[inline(always)]
    pub fn zero() -> Self {
        let z = R::zero();
        SectionKin { r: eye(), p: [z; 3], dp: [[z; 3]; 3], dr: [[[z; 3]; 3]; 2] }
    }

    /// Kinematics of a section (l, u, v). Always inlined, so that the 312-byte result is built
    /// in its array slot rather than copied there (a copy was 6 % of the ExtenSA step).
    #[inline(always)]
    pub fn new(l: R, u: R, v: R) -> Self {
        let (f1, f2, d1, d2) = cc_funcs(u * u + v * v);
        Self::from_funcs(l, u, v, f1, f2, d1, d2)
    }

    /// The kinematics and the rates along (l̇, u̇, v̇) ([`SectionRates`]), from one evaluation of
    /// the curvature functions. With W = \[ω\]× (ω = (−v, u, 0)), R = I + f1 W + f2 W² and
    /// p = l (f2 u, f2 v, f1), differentiated twice along the straight line q + ε q̇ (Ẅ = 0).
    #[inline(always)]
    pub fn with_rates(l: R, u: R, v: R, ld: R, ud: R, vd: R) -> (Self, SectionRates<R>) {
        let z = R::zero();
        let s = u * u + v * v;
        let (f1, f2, d1, d2, e1, e2) = cc_funcs2(s);
        let kin = Self::from_funcs(l, u, v, f1, f2, d1, d2);
        let (sd, sdd) = ((u * ud + v * vd) * 2.0, (ud * ud + vd * vd) * 2.0);
        let (f1d, f2d) = (d1 * sd, d2 * sd);
        let (f1dd, f2dd) = (e1 * sd * sd + d1 * sdd, e2 * sd * sd + d2 * sdd);
        let g = [f2 * u, f2 * v, f1];
        let gd = [f2d * u + f2 * ud, f2d * v + f2 * vd, f1d];
        let gdd = [f2dd * u + f2d * 2.0 * ud, f2dd * v + f2d * 2.0 * vd, f1dd];
        let pd = [ld * g[0] + l * gd[0], ld * g[1] + l * gd[1], ld * g[2] + l * gd[2]];
        let pdd = [ld * 2.0 * gd[0] + l * gdd[0], ld * 2.0 * gd[1] + l * gdd[1], ld * 2.0 * gd[2] + l * gdd[2]];
        let w = [[z, z, u], [z, z, v], [-u, -v, z]];
        let wd = [[z, z, ud], [z, z, vd], [-ud, -vd, z]];
        let w2 = [[-u * u, -u * v, z], [-u * v, -v * v, z], [z, z, -s]];
        let x = -(u * vd + ud * v);
        let w2d = [[u * -2.0 * ud, x, z], [x, v * -2.0 * vd, z], [z, z, -sd]];
        let y = ud * -2.0 * vd;
        let w2dd = [[ud * -2.0 * ud, y, z], [y, vd * -2.0 * vd, z], [z, z, -sdd]];
        let (mut rd, mut rdd) = ([[z; 3]; 3], [[z; 3]; 3]);
        for i in 0..3 {
            for j in 0..3 {
                rd[i][j] = f1d * w[i][j] + f1 * wd[i][j] + f2d * w2[i][j] + f2 * w2d[i][j];
                rdd[i][j] = f1dd * w[i][j] + f1d * 2.0 * wd[i][j] + f2dd * w2[i][j] + f2d * 2.0 * w2d[i][j] + f2 * w2dd[i][j];
            }
        }
        (kin, SectionRates { rd, pd, rdd, pdd })
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn from_funcs(l: R, u: R, v: R, f1: R, f2: R, d1: R, d2: R) -> Self {
        let one = R::splat(1.0);
        let s = u * u + v * v;
        let r = [[one - f2 * u * u, -f2 * u * v, f1 * u], [-f2 * u * v, one - f2 * v * v, f1 * v], [-f1 * u, -f1 * v, one - f2 * s]];
        let p = [l * f2 * u, l * f2 * v, l * f1];
        // Chain rule through f(s): ∂f/∂u = f'(s)·2u.
        let (f1u, f2u, f1v, f2v) = (u * 2.0 * d1, u * 2.0 * d2, v * 2.0 * d1, v * 2.0 * d2);
        let dp = [[f2 * u, f2 * v, f1], [l * (f2 + f2u * u), l * f2u * v, l * f1u], [l * f2v * u, l * (f2 + f2v * v), l * f1v]];
        // ∂R/∂u = ∂R/∂u|f + ∂R/∂f1 f1u + ∂R/∂f2 f2u, with ∂R/∂f1 = [[0,0,u],[0,0,v],[−u,−v,0]] and
        // ∂R/∂f2 = −[[u², uv, 0],[uv, v², 0],[0, 0, s]].
        let ru = [
            [f2 * -2.0 * u - f2u * u * u, -f2 * v - f2u * u * v, f1 + f1u * u],
            [-f2 * v - f2u * u * v, -f2u * v * v, f1u * v],
            [-f1 - f1u * u, -f1u * v, f2 * -2.0 * u - f2u * s],
        ];
        let rv = [
            [-f2v * u * u, -f2 * u - f2v * u * v, f1v * u],
            [-f2 * u - f2v * u * v, f2 * -2.0 * v - f2v * v * v, f1 + f1v * v],
            [-f1v * u, -f1 - f1v * v, f2 * -2.0 * v - f2v * s],
        ];
        Self { r, p, dp, dr: [ru, rv] }
    }

    /// The section's rotation and end point only (no derivatives): for positions.
    #[inline(always)]
    pub fn pose(l: R, u: R, v: R) -> (M3<R>, V3<R>) {
        let one = R::splat(1.0);
        let s = u * u + v * v;
        let (f1, f2, _, _) = cc_funcs(s);
        let r = [[one - f2 * u * u, -f2 * u * v, f1 * u], [-f2 * u * v, one - f2 * v * v, f1 * v], [-f1 * u, -f1 * v, one - f2 * s]];
        (r, [l * f2 * u, l * f2 * v, l * f1])
    }
}

/// Matrix product.
#[inline(always)]
pub fn mul<R: Real>(a: &M3<R>, b: &M3<R>) -> M3<R> {
    let mut c = [[R::zero(); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

/// Matrix-vector product.
#[inline(always)]
pub fn mv<R: Real>(a: &M3<R>, x: &V3<R>) -> V3<R> {
    [
        a[0][0] * x[0] + a[0][1] * x[1] + a[0][2] * x[2],
        a[1][0] * x[0] + a[1][1] * x[1] + a[1][2] * x[2],
        a[2][0] * x[0] + a[2][1] * x[1] + a[2][2] * x[2],
    ]
}

/// Row vector times matrix, xᵀ A.
#[inline(always)]
pub fn vm<R: Real>(x: &V3<R>, a: &M3<R>) -> V3<R> {
    [
        x[0] * a[0][0] + x[1] * a[1][0] + x[2] * a[2][0],
        x[0] * a[0][1] + x[1] * a[1][1] + x[2] * a[2][1],
        x[0] * a[0][2] + x[1] * a[1][2] + x[2] * a[2][2],
    ]
}

/// Dot product.
#[inline(always)]
pub fn dot<R: Real>(a: &V3<R>, b: &V3<R>) -> R {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The identity in lanes.
#[inline(always)]
pub fn eye<R: Real>() -> M3<R> {
    let (o, z) = (R::splat(1.0), R::zero());
    [[o, z, z], [z, o, z], [z, z, o]]
}

/// Identity.
pub const I3: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The tip's bending angle α ∈ [0, π] and direction β ∈ (−π, π] from the cumulative rotation:
/// α is the angle between the tip axis and the base axis; β the direction the tip axis leans.
#[inline]
pub fn tip_angles(r: &M3) -> (f64, f64) {
    let lateral = (r[0][2] * r[0][2] + r[1][2] * r[1][2]).sqrt();
    (lateral.atan2(r[2][2]), r[1][2].atan2(r[0][2]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_and_closed_forms_agree_at_the_switch() {
        for s in [1e-2 - 1e-12, 1e-2 + 1e-12] {
            let (f1, f2, d1, d2) = cc_funcs(s);
            let a = s.sqrt();
            assert!((f1 - a.sin() / a).abs() < 1e-12);
            assert!((f2 - (1.0 - a.cos()) / s).abs() < 1e-12);
            let h = 1e-6;
            let (p1, p2, _, _) = cc_funcs(s + h);
            let (m1, m2, _, _) = cc_funcs(s - h);
            assert!((d1 - (p1 - m1) / (2.0 * h)).abs() < 1e-7);
            assert!((d2 - (p2 - m2) / (2.0 * h)).abs() < 1e-7);
        }
        let (f1, f2, _, _) = cc_funcs(0.0);
        assert_eq!((f1, f2), (1.0, 0.5));
    }

    /// Constant curvature closed form: an arc of length l bent by α toward β ends at
    /// (l/α)(1 − cos α)(cos β, sin β) laterally and (l/α) sin α along the axis.
    #[test]
    fn end_point_and_rotation_match_the_arc() {
        let (l, alpha, beta) = (0.4_f64, 1.1_f64, 0.7_f64);
        let k = SectionKin::new(l, alpha * beta.cos(), alpha * beta.sin());
        let rho = l / alpha;
        let expect = [rho * (1.0 - alpha.cos()) * beta.cos(), rho * (1.0 - alpha.cos()) * beta.sin(), rho * alpha.sin()];
        for i in 0..3 {
            assert!((k.p[i] - expect[i]).abs() < 1e-14);
        }
        let (a, b) = tip_angles(&k.r);
        assert!((a - alpha).abs() < 1e-12 && (b - beta).abs() < 1e-12);
        // Orthonormal.
        let rrt = mul(&k.r, &[[k.r[0][0], k.r[1][0], k.r[2][0]], [k.r[0][1], k.r[1][1], k.r[2][1]], [k.r[0][2], k.r[1][2], k.r[2][2]]]);
        for i in 0..3 {
            for j in 0..3 {
                assert!((rrt[i][j] - I3[i][j]).abs() < 1e-14);
            }
        }
    }

    /// The rates are the first and second differences of the pose along q + ε q̇.
    #[test]
    fn rates_match_differences_along_the_velocity() {
        for &(l, u, v, ld, ud, vd) in &[
            (0.3, 0.0, 0.0, 0.1, 0.5, -0.3),
            (0.3, 0.02, -0.03, -0.2, 1.3, 0.4),
            (0.25, 0.8, -0.4, 0.05, -0.7, 0.9),
            (0.35, -1.2, 0.9, 0.3, 2.0, 1.0),
        ] {
            let (k, r) = SectionKin::with_rates(l, u, v, ld, ud, vd);
            assert_eq!(k, SectionKin::new(l, u, v));
            let e = 1e-4;
            let at = |x: f64| SectionKin::pose(l + x * ld, u + x * ud, v + x * vd);
            let ((rp, pp), (r0, p0), (rm, pm)) = (at(e), at(0.0), at(-e));
            for i in 0..3 {
                assert!((r.pd[i] - (pp[i] - pm[i]) / (2.0 * e)).abs() < 1e-7, "ṗ at {l} {u} {v}");
                assert!((r.pdd[i] - (pp[i] - 2.0 * p0[i] + pm[i]) / (e * e)).abs() < 1e-6, "p̈ at {l} {u} {v}");
                for j in 0..3 {
                    assert!((r.rd[i][j] - (rp[i][j] - rm[i][j]) / (2.0 * e)).abs() < 1e-7, "Ṙ at {l} {u} {v}");
                    let fd = (rp[i][j] - 2.0 * r0[i][j] + rm[i][j]) / (e * e);
                    assert!((r.rdd[i][j] - fd).abs() < 1e-6, "R̈[{i}][{j}] at {l} {u} {v}: {} vs {fd}", r.rdd[i][j]);
                }
            }
        }
        // f1'', f2'': continuous across the series switch, and the derivatives of f1', f2' on
        // either branch (away from the switch, where the closed forms' cancellation is mild).
        let (.., a1, a2) = cc_funcs2(1e-2 - 1e-12);
        let (.., b1, b2) = cc_funcs2(1e-2 + 1e-12);
        assert!((a1 - b1).abs() < 1e-9 && (a2 - b2).abs() < 1e-9, "{a1} {b1} {a2} {b2}");
        for (s, h) in [(1e-3, 1e-5), (0.5, 1e-5), (2.0, 1e-5)] {
            let (.., e1, e2) = cc_funcs2(s);
            let (_, _, p1, p2) = cc_funcs(s + h);
            let (_, _, m1, m2) = cc_funcs(s - h);
            assert!((e1 - (p1 - m1) / (2.0 * h)).abs() < 1e-8 && (e2 - (p2 - m2) / (2.0 * h)).abs() < 1e-8, "at s = {s}");
        }
    }

    #[test]
    fn analytic_derivatives_match_finite_differences() {
        for &(l, u, v) in &[(0.3, 0.0, 0.0), (0.3, 0.02, -0.03), (0.25, 0.8, -0.4), (0.35, -1.2, 0.9)] {
            let k = SectionKin::new(l, u, v);
            let h = 1e-6;
            let q = [l, u, v];
            for c in 0..3 {
                let mut qp = q;
                let mut qm = q;
                qp[c] += h;
                qm[c] -= h;
                let kp = SectionKin::new(qp[0], qp[1], qp[2]);
                let km = SectionKin::new(qm[0], qm[1], qm[2]);
                for i in 0..3 {
                    assert!((k.dp[c][i] - (kp.p[i] - km.p[i]) / (2.0 * h)).abs() < 1e-7, "dp[{c}][{i}] at {q:?}");
                    for j in 0..3 {
                        let fd = (kp.r[i][j] - km.r[i][j]) / (2.0 * h);
                        let an = if c == 0 { 0.0 } else { k.dr[c - 1][i][j] };
                        assert!((an - fd).abs() < 1e-7, "dR/dq{c}[{i}][{j}] at {q:?}: {an} vs {fd}");
                    }
                }
            }
        }
    }
}
