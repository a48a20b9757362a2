//! The small dense linear algebra of the mechanics: Cholesky solves of the n × n SPD systems
//! (mass matrix, the implicit step's matrix) stored with row stride [`MAX_Z`], by `nalgebra`'s
//! fixed-size factorisation for each size an arm can have (static dispatch, no allocation).

use super::inertia::MAX_Z;
use nalgebra::{SMatrix, SVector};

/// Solves the SPD system a x = b in place (a: n × n with row stride `MAX_Z`) by Cholesky, for a
/// size fixed at compile time; false when a is not positive definite.
fn solve_n<const N: usize>(a: &[f64; MAX_Z * MAX_Z], b: &mut [f64; MAX_Z]) -> bool {
    let m = SMatrix::<f64, N, N>::from_fn(|i, j| a[i * MAX_Z + j]);
    let Some(ch) = m.cholesky() else { return false };
    let x = ch.solve(&SVector::<f64, N>::from_fn(|i, _| b[i]));
    b[..N].copy_from_slice(x.as_slice());
    true
}

/// [`solve_n`] for a size known at run time (static dispatch over the sizes an arm can have).
pub(crate) fn solve_spd(n: usize, a: &[f64; MAX_Z * MAX_Z], b: &mut [f64; MAX_Z]) -> bool {
    match n {
        1 => solve_n::<1>(a, b),
        2 => solve_n::<2>(a, b),
        3 => solve_n::<3>(a, b),
        4 => solve_n::<4>(a, b),
        5 => solve_n::<5>(a, b),
        6 => solve_n::<6>(a, b),
        7 => solve_n::<7>(a, b),
        8 => solve_n::<8>(a, b),
        9 => solve_n::<9>(a, b),
        10 => solve_n::<10>(a, b),
        11 => solve_n::<11>(a, b),
        12 => solve_n::<12>(a, b),
        13 => solve_n::<13>(a, b),
        14 => solve_n::<14>(a, b),
        _ => false,
    }
}

/// Factors the SPD matrix a (n × n, row stride [`MAX_Z`]) once and solves a x = b for two
/// right-hand sides in turn: `b` in place, then the one `second` makes from that solution
/// (returned). None when a is not positive definite.
fn solve_twice_n<const N: usize, F: FnOnce(&[f64; MAX_Z]) -> [f64; MAX_Z]>(
    a: &[f64; MAX_Z * MAX_Z],
    b: &mut [f64; MAX_Z],
    second: F,
) -> Option<[f64; MAX_Z]> {
    let m = SMatrix::<f64, N, N>::from_fn(|i, j| a[i * MAX_Z + j]);
    let ch = m.cholesky()?;
    let x = ch.solve(&SVector::<f64, N>::from_fn(|i, _| b[i]));
    b[..N].copy_from_slice(x.as_slice());
    let mut b2 = second(b);
    let x2 = ch.solve(&SVector::<f64, N>::from_fn(|i, _| b2[i]));
    b2[..N].copy_from_slice(x2.as_slice());
    Some(b2)
}

/// [`solve_twice_n`] for a size known at run time.
pub(crate) fn solve_spd_twice<F: FnOnce(&[f64; MAX_Z]) -> [f64; MAX_Z]>(
    n: usize,
    a: &[f64; MAX_Z * MAX_Z],
    b: &mut [f64; MAX_Z],
    second: F,
) -> Option<[f64; MAX_Z]> {
    match n {
        1 => solve_twice_n::<1, F>(a, b, second),
        2 => solve_twice_n::<2, F>(a, b, second),
        3 => solve_twice_n::<3, F>(a, b, second),
        4 => solve_twice_n::<4, F>(a, b, second),
        5 => solve_twice_n::<5, F>(a, b, second),
        6 => solve_twice_n::<6, F>(a, b, second),
        7 => solve_twice_n::<7, F>(a, b, second),
        8 => solve_twice_n::<8, F>(a, b, second),
        9 => solve_twice_n::<9, F>(a, b, second),
        10 => solve_twice_n::<10, F>(a, b, second),
        11 => solve_twice_n::<11, F>(a, b, second),
        12 => solve_twice_n::<12, F>(a, b, second),
        13 => solve_twice_n::<13, F>(a, b, second),
        14 => solve_twice_n::<14, F>(a, b, second),
        _ => None,
    }
}
