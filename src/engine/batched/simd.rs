//! Arithmetic of the batched kernels: scalar multiply-adds and 4-lane f64 vectors, per
//! instruction set ([`Isa`]).
//!
//! Owns: the [`Simd`] trait and its two implementations (AVX2+FMA, portable), and runtime
//! detection of the instruction set: the [`Avx2`] token, whose constructor is the one place
//! that checks the CPU, so the kernels' intrinsics are sound wherever a token reaches them.
//! Every kernel takes its multiply-adds and vectors from here, so a kernel's rounding is fixed
//! by its instruction set alone (the same on every lane and in every block). It must not know
//! about systems, tracks or runs.

/// An instruction set: scalar multiply-add and 4-lane f64 vectors. A value of the type is a
/// token: every method takes it, so code holding an [`Avx2`] can only exist where the CPU has
/// the instructions (the pattern of the `pulp` crate).
pub(super) trait Simd: Copy {
    type V: Copy;
    /// a·b + c, scalar.
    fn fma(self, a: f64, b: f64, c: f64) -> f64;
    fn splat(self, a: f64) -> Self::V;
    /// Lanes p[0..4].
    fn load(self, p: &[f64]) -> Self::V;
    fn store(self, v: Self::V, p: &mut [f64]);
    /// a·b + c, lane by lane.
    fn vfma(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    fn vmul(self, a: Self::V, b: Self::V) -> Self::V;
    fn vsub(self, a: Self::V, b: Self::V) -> Self::V;
    /// ⌊a⌋, lane by lane.
    fn vfloor(self, a: Self::V) -> Self::V;
    /// b where x > y, else a, lane by lane.
    fn select_gt(self, x: Self::V, y: Self::V, a: Self::V, b: Self::V) -> Self::V;
    /// The AVX2 token when this is one (for code that compiles a `#[target_feature]` twin of
    /// itself); `None` for other instruction sets.
    #[cfg(target_arch = "x86_64")]
    fn avx2(self) -> Option<Avx2>;
}

/// AVX2 vectors with FMA (one rounding per multiply-add): a token that proves the CPU has both.
/// Its field is private, so [`Avx2::new`], which checks, is the only way to get one.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub(super) struct Avx2(());

#[cfg(target_arch = "x86_64")]
impl Avx2 {
    /// The token, if this CPU has AVX2 and FMA.
    #[inline]
    pub(super) fn new() -> Option<Self> {
        if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
            Some(Self(()))
        } else {
            None
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl Simd for Avx2 {
    type V = std::arch::x86_64::__m256d;
    // SAFETY (every `unsafe` below): the intrinsics need AVX (AVX2 includes it) and FMA, which
    // the CPU has because `self` exists: an `Avx2` is only made by `Avx2::new`, after
    // `is_x86_feature_detected!` found both. The unaligned loads and stores touch four lanes
    // of a slice whose length is asserted to be at least 4.
    #[inline(always)]
    fn fma(self, a: f64, b: f64, c: f64) -> f64 {
        a.mul_add(b, c)
    }
    #[inline(always)]
    fn splat(self, a: f64) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_set1_pd(a) }
    }
    #[inline(always)]
    fn load(self, p: &[f64]) -> Self::V {
        assert!(p.len() >= 4);
        unsafe { std::arch::x86_64::_mm256_loadu_pd(p.as_ptr()) }
    }
    #[inline(always)]
    fn store(self, v: Self::V, p: &mut [f64]) {
        assert!(p.len() >= 4);
        unsafe { std::arch::x86_64::_mm256_storeu_pd(p.as_mut_ptr(), v) }
    }
    #[inline(always)]
    fn vfma(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_fmadd_pd(a, b, c) }
    }
    #[inline(always)]
    fn vmul(self, a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_mul_pd(a, b) }
    }
    #[inline(always)]
    fn vsub(self, a: Self::V, b: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_sub_pd(a, b) }
    }
    #[inline(always)]
    fn vfloor(self, a: Self::V) -> Self::V {
        unsafe { std::arch::x86_64::_mm256_floor_pd(a) }
    }
    #[inline(always)]
    fn select_gt(self, x: Self::V, y: Self::V, a: Self::V, b: Self::V) -> Self::V {
        use std::arch::x86_64::{_mm256_blendv_pd, _mm256_cmp_pd, _CMP_GT_OQ};
        unsafe { _mm256_blendv_pd(a, b, _mm256_cmp_pd::<_CMP_GT_OQ>(x, y)) }
    }
    #[inline(always)]
    fn avx2(self) -> Option<Avx2> {
        Some(self)
    }
}

/// Plain Rust, 4 lanes as an array: fused multiply-add where the build target has FMA, else
/// multiply then add. Needs nothing of the CPU, so anyone may make one.
#[derive(Debug, Clone, Copy)]
pub(super) struct Portable;

impl Portable {
    #[inline(always)]
    fn madd(a: f64, b: f64, c: f64) -> f64 {
        if cfg!(any(target_feature = "fma", target_arch = "aarch64")) {
            a.mul_add(b, c)
        } else {
            a * b + c
        }
    }
}

impl Simd for Portable {
    type V = [f64; 4];
    #[inline(always)]
    fn fma(self, a: f64, b: f64, c: f64) -> f64 {
        Self::madd(a, b, c)
    }
    #[inline(always)]
    fn splat(self, a: f64) -> Self::V {
        [a; 4]
    }
    #[inline(always)]
    fn load(self, p: &[f64]) -> Self::V {
        [p[0], p[1], p[2], p[3]]
    }
    #[inline(always)]
    fn store(self, v: Self::V, p: &mut [f64]) {
        p[..4].copy_from_slice(&v);
    }
    #[inline(always)]
    fn vfma(self, a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        [
            Self::madd(a[0], b[0], c[0]),
            Self::madd(a[1], b[1], c[1]),
            Self::madd(a[2], b[2], c[2]),
            Self::madd(a[3], b[3], c[3]),
        ]
    }
    #[inline(always)]
    fn vmul(self, a: Self::V, b: Self::V) -> Self::V {
        [a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]]
    }
    #[inline(always)]
    fn vsub(self, a: Self::V, b: Self::V) -> Self::V {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
    }
    #[inline(always)]
    fn vfloor(self, a: Self::V) -> Self::V {
        [a[0].floor(), a[1].floor(), a[2].floor(), a[3].floor()]
    }
    #[inline(always)]
    fn select_gt(self, x: Self::V, y: Self::V, a: Self::V, b: Self::V) -> Self::V {
        let pick = |l: usize| if x[l] > y[l] { b[l] } else { a[l] };
        [pick(0), pick(1), pick(2), pick(3)]
    }
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn avx2(self) -> Option<Avx2> {
        None
    }
}

/// Instruction sets the kernels are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// x86-64 AVX2 with FMA (runtime-detected).
    Avx2Fma,
    /// Whatever the build targets (FMA only where the target has it).
    Portable,
}

impl Isa {
    /// The best one this CPU has.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if Avx2::new().is_some() {
            return Isa::Avx2Fma;
        }
        Isa::Portable
    }

    pub(super) fn label(self) -> &'static str {
        match self {
            Isa::Avx2Fma => "AVX2+FMA",
            Isa::Portable => "portable",
        }
    }
}
