//! Numeric lane types: the kernels are written once over [`Real`], and the same source steps
//! one value (`f64`) or a pack of values in structure-of-arrays layout ([`F64s`], N lanes).
//!
//! Every operation is elementwise and exactly rounded (IEEE add, subtract, multiply, divide,
//! fused multiply-add), comparisons are masks and branches are selects, so a lane of a pack
//! holds exactly the bits the `f64` instantiation computes for it, whatever N and whatever
//! instruction set ([`crate::isa`]) the pack compiles to. `F64s` is a plain array: inside a
//! `target_feature` function LLVM maps its loops onto 256- or 512-bit registers.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// A mask of lanes (`bool` for one value).
pub trait Mask: Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> {
    /// Whether every lane is set.
    fn all(self) -> bool;
    /// Whether any lane is set.
    fn any(self) -> bool;
}

impl Mask for bool {
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
}

impl<const N: usize> Mask for Lanes<N> {
    #[inline(always)]
    fn all(self) -> bool {
        self.0.iter().all(|&b| b)
    }
    #[inline(always)]
    fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }
}

/// A real number or a pack of them, with the operations the kernels use. A plain `f64` on the
/// right of an operator acts on every lane (a model parameter shared by the pack).
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A lane mask.
    type Mask: Mask;
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// `self · a + b`, rounded once.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// |self|.
    fn abs(self) -> Self;
    /// The larger of the two, lane by lane (IEEE maxNum: a NaN lane takes the other value).
    fn max(self, o: Self) -> Self;
    /// The smaller of the two, lane by lane.
    fn min(self, o: Self) -> Self;
    /// √self, exactly rounded.
    fn sqrt(self) -> Self;
    /// e^self − 1, each lane as `f64::exp_m1` computes it.
    fn exp_m1(self) -> Self;
    /// Lanes where `self > o`.
    fn gt(self, o: Self) -> Self::Mask;
    /// Lanes where `self >= o`.
    fn ge(self, o: Self) -> Self::Mask;
    /// Lanes where `self < o`.
    fn lt(self, o: Self) -> Self::Mask;
    /// Lanes where `self <= o`.
    fn le(self, o: Self) -> Self::Mask;
    /// Lanes holding a finite value.
    fn finite(self) -> Self::Mask;
    /// `a` where `m`, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether every lane of `m` is set (a branch taken by the whole pack or by none of it).
    fn all(m: Self::Mask) -> bool;
    /// Whether any lane of `m` is set.
    fn any(m: Self::Mask) -> bool;
    /// For a finite, normal, positive value 2^e · m with m ∈ [1, 2): (e + 1023, m), both exact.
    fn biased_exponent_and_mantissa(self) -> (Self, Self);
    /// (sin self, cos self), each lane as `f64::sin_cos` computes it.
    fn sin_cos(self) -> (Self, Self);
    /// Every lane 0.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
}

/// `a` where `m`, else `b` (expressions, evaluated only for the lanes that need them): a branch
/// when the whole pack (or the one `f64`) goes one way, a select of both otherwise. Either way
/// each lane gets the bits its own branch computes. A macro rather than a function of two
/// closures, so that each branch is compiled in place, into the kernel that uses it and for
/// that kernel's instruction set.
macro_rules! when {
    ($m:expr, $a:expr, $b:expr) => {{
        let m = $m;
        let x = if $crate::lanes::Mask::any(m) { Some($a) } else { None };
        let y = if $crate::lanes::Mask::all(m) { None } else { Some($b) };
        $crate::lanes::merge(m, x, y)
    }};
}
pub(crate) use when;

/// [`when!`] for arrays of values.
macro_rules! pick {
    ($m:expr, $a:expr, $b:expr) => {{
        let m = $m;
        let x = if $crate::lanes::Mask::any(m) { Some($a) } else { None };
        let y = if $crate::lanes::Mask::all(m) { None } else { Some($b) };
        $crate::lanes::merge_array(m, x, y)
    }};
}
pub(crate) use pick;

/// [`when!`] for a pair of values ([`pick!`] of two).
macro_rules! when2 {
    ($m:expr, $a:expr, $b:expr) => {{
        let [a, b] = $crate::lanes::pick!($m, <[_; 2]>::from($a), <[_; 2]>::from($b));
        (a, b)
    }};
}
pub(crate) use when2;

/// The value of [`when!`] from its branches' values (None: not evaluated, no lane needs it).
#[inline(always)]
pub(crate) fn merge<R: Real>(m: R::Mask, x: Option<R>, y: Option<R>) -> R {
    match (x, y) {
        (Some(x), Some(y)) => R::select(m, x, y),
        (Some(x), None) => x,
        (None, Some(y)) => y,
        (None, None) => unreachable!("a mask is all set or not all set"),
    }
}

/// [`merge`] for arrays.
#[inline(always)]
pub(crate) fn merge_array<R: Real, const K: usize>(m: R::Mask, x: Option<[R; K]>, y: Option<[R; K]>) -> [R; K] {
    match (x, y) {
        (Some(x), Some(y)) => std::array::from_fn(|k| R::select(m, x[k], y[k])),
        (Some(x), None) => x,
        (None, Some(y)) => y,
        (None, None) => unreachable!("a mask is all set or not all set"),
    }
}

/// `x` clamped to [lo, hi] as `f64::clamp` does it (a NaN stays NaN, −0 stays −0).
#[inline(always)]
pub fn clamp<R: Real>(x: R, lo: f64, hi: f64) -> R {
    let x = R::select(x.lt(R::splat(lo)), R::splat(lo), x);
    R::select(x.gt(R::splat(hi)), R::splat(hi), x)
}

#[inline(always)]
fn exponent_and_mantissa(x: f64) -> (f64, f64) {
    const MANTISSA: u64 = (1 << 52) - 1;
    const TWO_52: f64 = 4_503_599_627_370_496.0;
    let bits = x.to_bits();
    let m = f64::from_bits((bits & MANTISSA) | (1023 << 52));
    // 2⁵² + the biased exponent, read back as a float, is exact; no integer-to-float instruction.
    let e = f64::from_bits((bits >> 52) | 0x4330_0000_0000_0000) - TWO_52;
    (e, m)
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn exp_m1(self) -> Self {
        f64::exp_m1(self)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn finite(self) -> bool {
        self.is_finite()
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn all(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn biased_exponent_and_mantissa(self) -> (Self, Self) {
        exponent_and_mantissa(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
}

/// N lanes of f64, structure-of-arrays.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct F64s<const N: usize>(pub [f64; N]);

impl<const N: usize> F64s<N> {
    /// Lane k is `f(k)`.
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Self(std::array::from_fn(f))
    }
    /// Lanes `a[0..N]`.
    #[inline(always)]
    pub fn load(a: &[f64]) -> Self {
        Self(std::array::from_fn(|k| a[k]))
    }
    /// Writes the lanes to `a[0..N]`.
    #[inline(always)]
    pub fn store(self, a: &mut [f64]) {
        a[..N].copy_from_slice(&self.0);
    }
    #[inline(always)]
    fn map2(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        Self(std::array::from_fn(|k| f(self.0[k], o.0[k])))
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr for F64s<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                self.map2(o, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

macro_rules! lane_scalar_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const N: usize> $tr<f64> for F64s<N> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: f64) -> Self {
                Self(self.0.map(|a| a $op o))
            }
        }
    };
}
lane_scalar_op!(Add, add, +);
lane_scalar_op!(Sub, sub, -);
lane_scalar_op!(Mul, mul, *);
lane_scalar_op!(Div, div, /);

impl<const N: usize> Neg for F64s<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(self.0.map(|a| -a))
    }
}

/// A mask of N lanes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lanes<const N: usize>(pub [bool; N]);

impl<const N: usize> BitAnd for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        Self(std::array::from_fn(|k| self.0[k] & o.0[k]))
    }
}

impl<const N: usize> BitOr for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        Self(std::array::from_fn(|k| self.0[k] | o.0[k]))
    }
}

impl<const N: usize> Not for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        Self(self.0.map(|b| !b))
    }
}

impl<const N: usize> F64s<N> {
    #[inline(always)]
    fn cmp(self, o: Self, f: impl Fn(f64, f64) -> bool) -> Lanes<N> {
        Lanes(std::array::from_fn(|k| f(self.0[k], o.0[k])))
    }
}

impl<const N: usize> Real for F64s<N> {
    type Mask = Lanes<N>;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; N])
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|k| self.0[k].mul_add(a.0[k], b.0[k])))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Self(self.0.map(f64::abs))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.map2(o, f64::max)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.map2(o, f64::min)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Self(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn exp_m1(self) -> Self {
        Self(self.0.map(f64::exp_m1))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Lanes<N> {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Lanes<N> {
        self.cmp(o, |a, b| a >= b)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Lanes<N> {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: Self) -> Lanes<N> {
        self.cmp(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn finite(self) -> Lanes<N> {
        Lanes(self.0.map(f64::is_finite))
    }
    #[inline(always)]
    fn select(m: Lanes<N>, a: Self, b: Self) -> Self {
        Self(std::array::from_fn(|k| if m.0[k] { a.0[k] } else { b.0[k] }))
    }
    #[inline(always)]
    fn all(m: Lanes<N>) -> bool {
        m.0.iter().all(|&b| b)
    }
    #[inline(always)]
    fn any(m: Lanes<N>) -> bool {
        m.0.iter().any(|&b| b)
    }
    #[inline(always)]
    fn biased_exponent_and_mantissa(self) -> (Self, Self) {
        let mut e = [0.0; N];
        let mut m = [0.0; N];
        for k in 0..N {
            (e[k], m[k]) = exponent_and_mantissa(self.0[k]);
        }
        (Self(e), Self(m))
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (mut s, mut c) = ([0.0; N], [0.0; N]);
        for k in 0..N {
            (s[k], c[k]) = self.0[k].sin_cos();
        }
        (Self(s), Self(c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponent_and_mantissa_are_exact() {
        for x in [1.0, 1.5, 2.0, 2300.0, 6.02e23, f64::MAX, f64::MIN_POSITIVE] {
            let (e, m) = x.biased_exponent_and_mantissa();
            assert!((1.0..2.0).contains(&m));
            assert_eq!(m * 2f64.powi(e as i32 - 1023), x);
        }
    }

    #[test]
    fn a_pack_computes_each_lane_as_the_scalar_does() {
        let a = F64s([1.0, -2.5, 3.0e10, 7.0]);
        let b = F64s([0.3, 4.0, -1.0e-3, 7.0]);
        let r = (a * b + a / b - b).mul_add(a, F64s::splat(0.1)).max(b.abs());
        for k in 0..4 {
            let (x, y) = (a.0[k], b.0[k]);
            assert_eq!(r.0[k].to_bits(), (x * y + x / y - y).mul_add(x, 0.1).max(y.abs()).to_bits());
        }
        let m = a.gt(b);
        assert_eq!(F64s::select(m, a, b).0, [1.0, 4.0, 3.0e10, 7.0]);
        assert_eq!((a.le(b) | a.ge(b)).0, [true; 4]);
        assert_eq!((a.lt(b) & !a.gt(b)).0, [false, true, false, false]);
        let s = F64s([2.0, f64::NAN, 1e-300, f64::INFINITY]);
        assert_eq!(s.finite().0, [true, false, true, false]);
        for k in 0..4 {
            assert_eq!(s.sqrt().0[k].to_bits(), s.0[k].sqrt().to_bits());
        }
    }
}
