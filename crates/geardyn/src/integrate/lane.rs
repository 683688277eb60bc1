//! The arithmetic of the kernel on one simulation (`f64`) or on four side by
//! side ([`X4`]). Every operation on [`X4`] is the `f64` operation lane by lane,
//! so a lane's results equal a single run's bit for bit; the four lanes are
//! written out, so that inside the AVX copy of the loop each operation can
//! become one vector instruction.
//!
//! Why not `simba` or `wide`: the loop's vector copy is compiled with
//! `#[target_feature(enable = "avx,fma")]` and chosen at run time, so that one
//! binary runs on any x86-64 processor. `wide::f64x4` picks its instructions
//! by `cfg(target_feature)` at compile time (SSE2 pairs in a default build),
//! and `simba`'s stable SIMD types wrap `wide`'s. The kernel also needs what
//! neither offers: a multiply-add whose rounding follows the copy of the loop
//! ([`MulAdd`]: fused in the FMA copy, separate in the other, the same in
//! every lane as in a single run), and a table row gathered per lane
//! ([`Lane::rows`]). The lane type is the interface the loop needs and no more.

use crate::fastmath::MulAdd;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// A truth value per lane.
pub(crate) trait Mask: Copy {
    /// Every lane true.
    fn yes() -> Self;
    /// Every lane false.
    fn no() -> Self;
    /// Lane by lane and.
    fn and(self, o: Self) -> Self;
    /// Lane by lane or.
    fn or(self, o: Self) -> Self;
    /// Lane by lane not.
    fn not(self) -> Self;
    /// Whether every lane is true.
    fn all(self) -> bool;
    /// Whether any lane is true.
    fn any(self) -> bool;
    /// Lane `l`.
    fn test(self, l: usize) -> bool;
    /// Sets lane `l`.
    fn put(&mut self, l: usize, b: bool);
    /// `a` where true, `b` elsewhere.
    fn pick(self, a: Self, b: Self) -> Self;
}

impl Mask for bool {
    #[inline(always)]
    fn yes() -> Self {
        true
    }
    #[inline(always)]
    fn no() -> Self {
        false
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        self & o
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        self | o
    }
    #[inline(always)]
    fn not(self) -> Self {
        !self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn test(self, _l: usize) -> bool {
        self
    }
    #[inline(always)]
    fn put(&mut self, _l: usize, b: bool) {
        *self = b;
    }
    #[inline(always)]
    fn pick(self, a: Self, b: Self) -> Self {
        if self {
            a
        } else {
            b
        }
    }
}

/// One number per lane, with the operations the kernel needs.
pub(crate) trait Lane:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The truth values of a comparison.
    type M: Mask;
    /// Number of lanes.
    const N: usize;
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// Lane `l`.
    fn get(self, l: usize) -> f64;
    /// Sets lane `l`.
    fn put(&mut self, l: usize, x: f64);
    /// a * b + c by `A`, lane by lane.
    fn fma<A: MulAdd>(a: Self, b: Self, c: Self) -> Self;
    /// |x|.
    fn abs(self) -> Self;
    /// sqrt(x).
    fn sqrt(self) -> Self;
    /// `f64::max`, lane by lane.
    fn max(self, o: Self) -> Self;
    /// self <= o.
    fn le(self, o: Self) -> Self::M;
    /// self < o.
    fn lt(self, o: Self) -> Self::M;
    /// self > o.
    fn gt(self, o: Self) -> Self::M;
    /// self >= o.
    fn ge(self, o: Self) -> Self::M;
    /// `f64::min`, lane by lane.
    fn min_of(self, o: Self) -> Self;
    /// Whether not a number.
    fn is_nan(self) -> Self::M;
    /// Whether finite.
    fn is_finite(self) -> Self::M;
    /// `a` where `m`, `b` elsewhere.
    fn select(m: Self::M, a: Self, b: Self) -> Self;
    /// The integer part (towards zero).
    fn trunc(self) -> Self;
    /// Row `idx` of `table` for each lane, as four columns.
    ///
    /// # Safety
    ///
    /// Every lane of `idx` holds an integer in 0..table.len().
    unsafe fn rows(table: &[[f64; 4]], idx: Self) -> [Self; 4];
}

impl Lane for f64 {
    type M = bool;
    const N: usize = 1;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn get(self, _l: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn put(&mut self, _l: usize, x: f64) {
        *self = x;
    }
    #[inline(always)]
    fn fma<A: MulAdd>(a: Self, b: Self, c: Self) -> Self {
        A::mul_add(a, b, c)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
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
    fn min_of(self, o: Self) -> Self {
        f64::min(self, o)
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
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
    fn trunc(self) -> Self {
        f64::trunc(self)
    }
    #[inline(always)]
    unsafe fn rows(table: &[[f64; 4]], idx: Self) -> [Self; 4] {
        // SAFETY: idx is an integer in 0..table.len() (the caller's promise).
        unsafe { *table.get_unchecked(idx.to_int_unchecked::<usize>()) }
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
use avx::M4;
#[cfg(target_arch = "x86_64")]
pub(crate) use avx::X4;
#[cfg(all(test, not(target_arch = "x86_64")))]
use portable::M4;
#[cfg(not(target_arch = "x86_64"))]
pub(crate) use portable::X4;

/// Four lanes as arrays (where there are no AVX registers; compiled for the
/// tests everywhere, which check it against the AVX lanes on x86-64).
#[cfg(any(test, not(target_arch = "x86_64")))]
mod portable {
    use super::{Lane, Mask};
    use crate::fastmath::MulAdd;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    /// Four truth values.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub(crate) struct M4(pub [bool; 4]);

    macro_rules! each4 {
        ($f:expr) => {
            [($f)(0), ($f)(1), ($f)(2), ($f)(3)]
        };
    }

    impl Mask for M4 {
        #[inline(always)]
        fn yes() -> Self {
            M4([true; 4])
        }
        #[inline(always)]
        fn no() -> Self {
            M4([false; 4])
        }
        #[inline(always)]
        fn and(self, o: Self) -> Self {
            M4(each4!(|l: usize| self.0[l] & o.0[l]))
        }
        #[inline(always)]
        fn or(self, o: Self) -> Self {
            M4(each4!(|l: usize| self.0[l] | o.0[l]))
        }
        #[inline(always)]
        fn not(self) -> Self {
            M4(each4!(|l: usize| !self.0[l]))
        }
        #[inline(always)]
        fn all(self) -> bool {
            self.0[0] & self.0[1] & self.0[2] & self.0[3]
        }
        #[inline(always)]
        fn any(self) -> bool {
            self.0[0] | self.0[1] | self.0[2] | self.0[3]
        }
        #[inline(always)]
        fn test(self, l: usize) -> bool {
            self.0[l]
        }
        #[inline(always)]
        fn put(&mut self, l: usize, b: bool) {
            self.0[l] = b;
        }
        #[inline(always)]
        fn pick(self, a: Self, b: Self) -> Self {
            M4(each4!(|l: usize| if self.0[l] { a.0[l] } else { b.0[l] }))
        }
    }

    /// Four numbers, one per simulation of a batch.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(crate) struct X4(pub [f64; 4]);

    macro_rules! binop {
        ($tr:ident, $f:ident, $op:tt) => {
            impl $tr for X4 {
                type Output = X4;
                #[inline(always)]
                fn $f(self, o: X4) -> X4 {
                    X4(each4!(|l: usize| self.0[l] $op o.0[l]))
                }
            }
        };
    }
    binop!(Add, add, +);
    binop!(Sub, sub, -);
    binop!(Mul, mul, *);
    binop!(Div, div, /);

    impl Neg for X4 {
        type Output = X4;
        #[inline(always)]
        fn neg(self) -> X4 {
            X4(each4!(|l: usize| -self.0[l]))
        }
    }

    impl Lane for X4 {
        type M = M4;
        const N: usize = 4;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            X4([x; 4])
        }
        #[inline(always)]
        fn get(self, l: usize) -> f64 {
            self.0[l]
        }
        #[inline(always)]
        fn put(&mut self, l: usize, x: f64) {
            self.0[l] = x;
        }
        #[inline(always)]
        fn fma<A: MulAdd>(a: Self, b: Self, c: Self) -> Self {
            X4(each4!(|l: usize| A::mul_add(a.0[l], b.0[l], c.0[l])))
        }
        #[inline(always)]
        fn abs(self) -> Self {
            X4(each4!(|l: usize| self.0[l].abs()))
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            X4(each4!(|l: usize| self.0[l].sqrt()))
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            X4(each4!(|l: usize| self.0[l].max(o.0[l])))
        }
        #[inline(always)]
        fn le(self, o: Self) -> M4 {
            M4(each4!(|l: usize| self.0[l] <= o.0[l]))
        }
        #[inline(always)]
        fn lt(self, o: Self) -> M4 {
            M4(each4!(|l: usize| self.0[l] < o.0[l]))
        }
        #[inline(always)]
        fn gt(self, o: Self) -> M4 {
            M4(each4!(|l: usize| self.0[l] > o.0[l]))
        }
        #[inline(always)]
        fn ge(self, o: Self) -> M4 {
            M4(each4!(|l: usize| self.0[l] >= o.0[l]))
        }
        #[inline(always)]
        fn min_of(self, o: Self) -> Self {
            X4(each4!(|l: usize| self.0[l].min(o.0[l])))
        }
        #[inline(always)]
        fn is_nan(self) -> M4 {
            M4(each4!(|l: usize| self.0[l].is_nan()))
        }
        #[inline(always)]
        fn is_finite(self) -> M4 {
            M4(each4!(|l: usize| self.0[l].is_finite()))
        }
        #[inline(always)]
        fn select(m: M4, a: Self, b: Self) -> Self {
            X4(each4!(|l: usize| if m.0[l] { a.0[l] } else { b.0[l] }))
        }
        #[inline(always)]
        fn trunc(self) -> Self {
            X4(each4!(|l: usize| self.0[l].trunc()))
        }
        #[inline(always)]
        unsafe fn rows(table: &[[f64; 4]], idx: Self) -> [Self; 4] {
            let r = each4!(|l: usize| table[idx.0[l] as usize]);
            [0, 1, 2, 3].map(|k| X4(each4!(|l: usize| r[l][k])))
        }
    }
    impl X4 {
        /// The lanes as an array.
        #[cfg(test)]
        pub(crate) fn lanes(self) -> [f64; 4] {
            self.0
        }
        /// The lanes from an array.
        #[cfg(test)]
        pub(crate) fn of(a: [f64; 4]) -> Self {
            X4(a)
        }
    }

    impl M4 {
        /// The lanes as an array.
        #[cfg(test)]
        pub(crate) fn lanes(self) -> [bool; 4] {
            self.0
        }
    }
}

/// Four lanes in an AVX register. Only for code that runs where the
/// processor has AVX and FMA (`simulate_batch` checks): every operation is an
/// intrinsic, inlined into the AVX copy of the loop.
#[cfg(target_arch = "x86_64")]
mod avx {
    use super::{Lane, Mask};
    use crate::fastmath::MulAdd;
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    /// Four truth values: all bits set in a true lane.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct M4(pub __m256d);

    /// Four numbers, one per simulation of a batch.
    #[derive(Debug, Clone, Copy)]
    #[repr(transparent)]
    pub(crate) struct X4(pub __m256d);

    #[inline]
    #[target_feature(enable = "avx,fma")]
    fn bits(m: __m256d) -> i32 {
        _mm256_movemask_pd(m)
    }

    #[cfg(test)]
    #[inline]
    #[target_feature(enable = "avx,fma")]
    fn to_array(x: __m256d) -> [f64; 4] {
        let mut a = [0.0; 4];
        // SAFETY: `a` holds four f64.
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), x) };
        a
    }

    #[cfg(test)]
    #[inline]
    #[target_feature(enable = "avx,fma")]
    fn from_array(a: [f64; 4]) -> __m256d {
        // SAFETY: `a` holds four f64.
        unsafe { _mm256_loadu_pd(a.as_ptr()) }
    }

    #[inline]
    #[target_feature(enable = "avx,fma")]
    fn mask_of(b: [bool; 4]) -> __m256d {
        let t = f64::from_bits(u64::MAX);
        let f = |x: bool| if x { t } else { 0.0 };
        _mm256_set_pd(f(b[3]), f(b[2]), f(b[1]), f(b[0]))
    }

    // SAFETY (every `unsafe` block below): X4 and M4 exist only in code that
    // runs where AVX and FMA are present.
    impl Mask for M4 {
        #[inline(always)]
        fn yes() -> Self {
            unsafe { M4(mask_of([true; 4])) }
        }
        #[inline(always)]
        fn no() -> Self {
            unsafe { M4(_mm256_setzero_pd()) }
        }
        #[inline(always)]
        fn and(self, o: Self) -> Self {
            unsafe { M4(_mm256_and_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn or(self, o: Self) -> Self {
            unsafe { M4(_mm256_or_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn not(self) -> Self {
            unsafe { M4(_mm256_xor_pd(self.0, mask_of([true; 4]))) }
        }
        #[inline(always)]
        fn all(self) -> bool {
            unsafe { bits(self.0) == 0xF }
        }
        #[inline(always)]
        fn any(self) -> bool {
            unsafe { bits(self.0) != 0 }
        }
        #[inline(always)]
        fn test(self, l: usize) -> bool {
            unsafe { (bits(self.0) >> l) & 1 == 1 }
        }
        #[inline(always)]
        fn put(&mut self, l: usize, b: bool) {
            unsafe {
                let m = bits(self.0);
                let mut a = [m & 1 == 1, m & 2 == 2, m & 4 == 4, m & 8 == 8];
                a[l] = b;
                self.0 = mask_of(a);
            }
        }
        #[inline(always)]
        fn pick(self, a: Self, b: Self) -> Self {
            unsafe { M4(_mm256_blendv_pd(b.0, a.0, self.0)) }
        }
    }

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for X4 {
                type Output = X4;
                #[inline(always)]
                fn $f(self, o: X4) -> X4 {
                    unsafe { X4($intr(self.0, o.0)) }
                }
            }
        };
    }
    binop!(Add, add, _mm256_add_pd);
    binop!(Sub, sub, _mm256_sub_pd);
    binop!(Mul, mul, _mm256_mul_pd);
    binop!(Div, div, _mm256_div_pd);

    impl Neg for X4 {
        type Output = X4;
        #[inline(always)]
        fn neg(self) -> X4 {
            unsafe { X4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
        }
    }

    impl Lane for X4 {
        type M = M4;
        const N: usize = 4;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            unsafe { X4(_mm256_set1_pd(x)) }
        }
        #[inline(always)]
        fn get(self, l: usize) -> f64 {
            // SAFETY: __m256d and [f64; 4] have the same size, and every bit
            // pattern is valid for both. (No intrinsic: this runs outside the
            // AVX copy of the loop too, in the code the loop calls.)
            let a: [f64; 4] = unsafe { std::mem::transmute(self.0) };
            a[l]
        }
        #[inline(always)]
        fn put(&mut self, l: usize, x: f64) {
            // SAFETY: X4 is a transparent __m256d, 32 bytes aligned to 32, so
            // it is also four f64 (size 32, alignment 8).
            let a = unsafe { &mut *(self as *mut X4).cast::<[f64; 4]>() };
            a[l] = x;
        }
        #[inline(always)]
        fn fma<A: MulAdd>(a: Self, b: Self, c: Self) -> Self {
            unsafe {
                if A::FUSED {
                    X4(_mm256_fmadd_pd(a.0, b.0, c.0))
                } else {
                    X4(_mm256_add_pd(_mm256_mul_pd(a.0, b.0), c.0))
                }
            }
        }
        #[inline(always)]
        fn abs(self) -> Self {
            unsafe { X4(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { X4(_mm256_sqrt_pd(self.0)) }
        }
        #[inline(always)]
        fn max(self, o: Self) -> Self {
            // f64::max: the other operand where one is NaN (maxpd gives the
            // second operand where either is).
            unsafe {
                let r = _mm256_max_pd(self.0, o.0);
                X4(_mm256_blendv_pd(
                    r,
                    self.0,
                    _mm256_cmp_pd::<_CMP_UNORD_Q>(o.0, o.0),
                ))
            }
        }
        #[inline(always)]
        fn le(self, o: Self) -> M4 {
            unsafe { M4(_mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn lt(self, o: Self) -> M4 {
            unsafe { M4(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn gt(self, o: Self) -> M4 {
            unsafe { M4(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn ge(self, o: Self) -> M4 {
            unsafe { M4(_mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0)) }
        }
        #[inline(always)]
        fn min_of(self, o: Self) -> Self {
            // f64::min: the other operand where one is NaN.
            unsafe {
                let r = _mm256_min_pd(self.0, o.0);
                X4(_mm256_blendv_pd(
                    r,
                    self.0,
                    _mm256_cmp_pd::<_CMP_UNORD_Q>(o.0, o.0),
                ))
            }
        }
        #[inline(always)]
        fn is_nan(self) -> M4 {
            unsafe { M4(_mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0)) }
        }
        #[inline(always)]
        fn is_finite(self) -> M4 {
            unsafe {
                M4(_mm256_cmp_pd::<_CMP_LT_OQ>(
                    self.abs().0,
                    _mm256_set1_pd(f64::INFINITY),
                ))
            }
        }
        #[inline(always)]
        fn select(m: M4, a: Self, b: Self) -> Self {
            unsafe { X4(_mm256_blendv_pd(b.0, a.0, m.0)) }
        }
        #[inline(always)]
        fn trunc(self) -> Self {
            unsafe { X4(_mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(self.0)) }
        }
        #[inline(always)]
        unsafe fn rows(table: &[[f64; 4]], idx: Self) -> [Self; 4] {
            unsafe {
                let mut i = [0i32; 4];
                _mm_storeu_si128(i.as_mut_ptr().cast(), _mm256_cvttpd_epi32(idx.0));
                // The callers clamp idx to the rows; check it where it is cheap.
                debug_assert!(i.iter().all(|&k| k >= 0 && (k as usize) < table.len()));
                let r = [
                    _mm256_loadu_pd(table.get_unchecked(i[0] as usize).as_ptr()),
                    _mm256_loadu_pd(table.get_unchecked(i[1] as usize).as_ptr()),
                    _mm256_loadu_pd(table.get_unchecked(i[2] as usize).as_ptr()),
                    _mm256_loadu_pd(table.get_unchecked(i[3] as usize).as_ptr()),
                ];
                // Transpose the four rows into four columns.
                let t0 = _mm256_unpacklo_pd(r[0], r[1]);
                let t1 = _mm256_unpackhi_pd(r[0], r[1]);
                let t2 = _mm256_unpacklo_pd(r[2], r[3]);
                let t3 = _mm256_unpackhi_pd(r[2], r[3]);
                [
                    X4(_mm256_permute2f128_pd::<0x20>(t0, t2)),
                    X4(_mm256_permute2f128_pd::<0x20>(t1, t3)),
                    X4(_mm256_permute2f128_pd::<0x31>(t0, t2)),
                    X4(_mm256_permute2f128_pd::<0x31>(t1, t3)),
                ]
            }
        }
    }

    impl X4 {
        /// The lanes as an array.
        #[cfg(test)]
        pub(crate) fn lanes(self) -> [f64; 4] {
            unsafe { to_array(self.0) }
        }
        /// The lanes from an array.
        #[cfg(test)]
        pub(crate) fn of(a: [f64; 4]) -> Self {
            unsafe { X4(from_array(a)) }
        }
    }

    impl M4 {
        /// The lanes as an array.
        #[cfg(test)]
        pub(crate) fn lanes(self) -> [bool; 4] {
            [0, 1, 2, 3].map(|l| self.test(l))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fastmath::Separate;

    #[test]
    fn four_lanes_do_what_one_lane_does() {
        #[cfg(target_arch = "x86_64")]
        if !(std::arch::is_x86_feature_detected!("avx")
            && std::arch::is_x86_feature_detected!("fma"))
        {
            eprintln!("no AVX and FMA here: the four-lane arithmetic is not used");
            return;
        }
        let (xa, xb, xc) = (
            [1.5, -2.0, f64::NAN, 3e-300],
            [0.25, 7.0, 1.0, -1e300],
            [-1.0, 0.5, 2.0, 4.0],
        );
        let (a, b, c) = (X4::of(xa), X4::of(xb), X4::of(xc));
        let same = |p: f64, q: f64| p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan());
        let r = X4::fma::<Separate>(a, b, c).lanes();
        let m = a.gt(b);
        let s = X4::select(m, a, b).lanes();
        for l in 0..4 {
            let (x, y, z) = (xa[l], xb[l], xc[l]);
            assert!(same(r[l], f64::fma::<Separate>(x, y, z)));
            assert!(same((a / b).lanes()[l], x / y) && same((a - b).lanes()[l], x - y));
            assert!(same(a.max(b).lanes()[l], x.max(y)), "max lane {l}");
            assert!(same((-a).abs().lanes()[l], x.abs()) && same(b.sqrt().lanes()[l], y.sqrt()));
            assert_eq!(m.lanes()[l], x > y);
            assert!(same(s[l], if x > y { x } else { y }));
            assert_eq!(a.is_finite().lanes()[l], x.is_finite());
            assert_eq!(a.is_nan().lanes()[l], x.is_nan());
        }
        let tr = X4::of([2.7, -2.7, -0.5, 1e300]).trunc().lanes();
        assert_eq!(tr, [2.0, -2.0, -0.0, 1e300]);
        let table = [
            [1.0, 2.0, 3.0, 4.0],
            [5.0, 6.0, 7.0, 8.0],
            [9.0, 10.0, 11.0, 12.0],
        ];
        // SAFETY: the rows exist.
        let cols = unsafe { X4::rows(&table, X4::of([2.0, 0.0, 1.0, 2.0])) };
        for (k, col) in cols.iter().enumerate() {
            assert_eq!(
                col.lanes(),
                [table[2][k], table[0][k], table[1][k], table[2][k]]
            );
        }
        let mut k = M4::no();
        k.put(2, true);
        assert_eq!(k.lanes(), [false, false, true, false]);
        assert!(k.any() && !k.all() && M4::yes().all() && !k.not().test(2));
    }

    #[test]
    fn portable_lanes_do_what_one_lane_does() {
        use super::portable::{M4 as P4, X4 as Y4};
        let (xa, xb, xc) = (
            [1.5, -2.7, f64::NAN, -0.5],
            [0.25, 7.0, 1.0, -1e300],
            [-1.0, 0.5, 2.0, 4.0],
        );
        let (a, b, c) = (Y4::of(xa), Y4::of(xb), Y4::of(xc));
        let same = |p: f64, q: f64| p.to_bits() == q.to_bits() || (p.is_nan() && q.is_nan());
        let r = Y4::fma::<Separate>(a, b, c).lanes();
        let m = a.gt(b);
        for l in 0..4 {
            let (x, y, z) = (xa[l], xb[l], xc[l]);
            assert!(same(r[l], f64::fma::<Separate>(x, y, z)));
            assert!(same((a / b).lanes()[l], x / y) && same(a.max(b).lanes()[l], x.max(y)));
            assert!(
                same(a.min_of(b).lanes()[l], x.min(y)) && same(a.trunc().lanes()[l], x.trunc())
            );
            assert!(same(
                Y4::select(m, a, b).lanes()[l],
                if x > y { x } else { y }
            ));
            assert_eq!(a.ge(b).lanes()[l], x >= y);
        }
        let table = [[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]];
        // SAFETY: the rows exist.
        let cols = unsafe { Y4::rows(&table, Y4::of([1.0, 0.0, 1.0, 0.0])) };
        assert_eq!(cols[3].lanes(), [8.0, 4.0, 8.0, 4.0]);
        let mut k = P4::no();
        k.put(1, true);
        assert!(k.any() && !k.all() && k.test(1) && P4::yes().all());
    }
}
