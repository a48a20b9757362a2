//! The small dense linear algebra of the mechanics: Cholesky factorisation and solves of the
//! n × n SPD systems (mass matrix, the implicit step's matrix) stored with row stride
//! [`MAX_Z`], generic over the lane type so that one source solves one arm's system (`f64`) or
//! a pack's, lane by lane. The order of every operation is that of `nalgebra`'s `Cholesky`
//! (left-looking column updates `y ← (−l)·x + y`, division of the column by the pivot's root,
//! forward substitution, then back substitution with its eight-accumulator dot product), so
//! the factors and solutions are bit for bit those `nalgebra` computes (tested below).

use super::inertia::MAX_Z;
use crate::lanes::Real;

/// Factors the SPD matrix `a` (n × n, row stride [`MAX_Z`], its lower triangle read) in place:
/// its lower triangle becomes the Cholesky factor L (the upper is not touched). Returns the
/// lanes in which `a` is positive definite (every pivot > 0); the others hold NaN.
#[inline(always)]
pub(crate) fn cholesky<R: Real>(n: usize, a: &mut [R; MAX_Z * MAX_Z]) -> R::Mask {
    let zero = R::zero();
    let mut ok = R::splat(1.0).gt(zero);
    for j in 0..n {
        for k in 0..j {
            let f = -a[j * MAX_Z + k];
            for r in j..n {
                a[r * MAX_Z + j] = f * a[r * MAX_Z + k] + a[r * MAX_Z + j];
            }
        }
        let d = a[j * MAX_Z + j];
        ok = ok & d.gt(zero);
        let root = d.sqrt();
        a[j * MAX_Z + j] = root;
        for r in j + 1..n {
            a[r * MAX_Z + j] = a[r * MAX_Z + j] / root;
        }
    }
    ok
}

/// Solves L Lᵀ x = b in place with the factor [`cholesky`] left in `l`.
#[inline(always)]
pub(crate) fn cholesky_solve<R: Real>(n: usize, l: &[R; MAX_Z * MAX_Z], b: &mut [R; MAX_Z]) {
    for i in 0..n {
        let c = b[i] / l[i * MAX_Z + i];
        b[i] = c;
        for r in i + 1..n {
            b[r] = -c * l[r * MAX_Z + i] + b[r];
        }
    }
    for i in (0..n).rev() {
        // Σ_{r>i} L[r][i] b[r], summed as nalgebra's `dot` sums it.
        let (start, len) = (i + 1, n - i - 1);
        let term = |k: usize| l[(start + k) * MAX_Z + i] * b[start + k];
        let mut acc = [R::zero(); 8];
        let mut k = 0;
        while len - k >= 8 {
            for (x, a) in acc.iter_mut().enumerate() {
                *a = *a + term(k + x);
            }
            k += 8;
        }
        let mut dot = R::zero();
        for x in 0..4 {
            dot = dot + (acc[x] + acc[x + 4]);
        }
        for k in k..len {
            dot = dot + term(k);
        }
        b[i] = (b[i] - dot) / l[i * MAX_Z + i];
    }
}

/// Solves the SPD system a x = b in place by Cholesky (a: n × n, row stride [`MAX_Z`], left
/// as it was); false when a is not positive definite (b is then NaN).
pub(crate) fn solve_spd(n: usize, a: &[f64; MAX_Z * MAX_Z], b: &mut [f64; MAX_Z]) -> bool {
    let mut l = *a;
    let ok = cholesky(n, &mut l);
    cholesky_solve(n, &l, b);
    ok
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};
    use rand::{Rng, SeedableRng};

    /// The factor and the solution are nalgebra's, bit for bit, for every size an arm can have.
    #[test]
    fn cholesky_and_solve_are_nalgebras_bit_for_bit() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for n in 1..=MAX_Z {
            for _ in 0..50 {
                // A random SPD matrix B Bᵀ + n I with entries of mixed scales.
                let b = DMatrix::<f64>::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-3..3)));
                let m = &b * b.transpose() + DMatrix::<f64>::identity(n, n) * 1e-3;
                let rhs = DVector::<f64>::from_fn(n, |_, _| rng.random_range(-5.0..5.0));
                let mut a = [0.0; MAX_Z * MAX_Z];
                for i in 0..n {
                    for j in 0..n {
                        a[i * MAX_Z + j] = m[(i, j)];
                    }
                }
                let mut x = [0.0; MAX_Z];
                x[..n].copy_from_slice(rhs.as_slice());
                assert!(solve_spd(n, &a, &mut x));
                let ch = m.clone().cholesky().expect("SPD");
                let want = ch.solve(&rhs);
                for i in 0..n {
                    assert_eq!(x[i].to_bits(), want[i].to_bits(), "n = {n}, x[{i}]");
                }
                let mut l = a;
                cholesky(n, &mut l);
                let lw = ch.l();
                for i in 0..n {
                    for j in 0..=i {
                        assert_eq!(l[i * MAX_Z + j].to_bits(), lw[(i, j)].to_bits(), "n = {n}, L[{i}][{j}]");
                    }
                }
            }
        }
        let mut a = [0.0; MAX_Z * MAX_Z];
        a[0] = 1.0;
        a[MAX_Z + 1] = -1.0;
        assert!(!solve_spd(2, &a, &mut [1.0; MAX_Z]), "indefinite");
    }
}
