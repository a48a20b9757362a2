//! The instruction set the numeric kernels are compiled for, detected once per process.
//!
//! Hot loops (the segmented lines) are written once and instantiated inside `target_feature`
//! functions for AVX2 + FMA and for AVX-512F beside the portable build; the caller branches on
//! [`detected`] once per call of the whole loop nest, never per element. Every instruction the
//! kernels use is exactly rounded (IEEE add, multiply, divide, square root, fused multiply-add
//! through `mul_add`) and Rust never contracts or reorders floating-point operations, so all
//! three builds give the same bits; `SOFTPNEU_ISA=portable|avx2|avx512` pins one (read at the
//! first call) so that the digests of the three can be compared on one machine.

use std::sync::atomic::{AtomicU8, Ordering};

/// An instruction-set level of the numeric kernels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// The target's baseline (SSE2 on x86-64; `mul_add` through the libm `fma`).
    Portable = 1,
    /// AVX2 with FMA (4 lanes of f64).
    Avx2 = 2,
    /// AVX-512F with AVX2 and FMA (8 lanes of f64).
    Avx512 = 3,
}

static DETECTED: AtomicU8 = AtomicU8::new(0);

/// The widest level this CPU supports, or the one `SOFTPNEU_ISA` pins (never wider than the CPU
/// supports). Detected at the first call, then one relaxed atomic load.
#[inline]
pub fn detected() -> Isa {
    match DETECTED.load(Ordering::Relaxed) {
        1 => Isa::Portable,
        2 => Isa::Avx2,
        3 => Isa::Avx512,
        _ => detect(),
    }
}

#[cold]
fn detect() -> Isa {
    let cpu = supported();
    let isa = match std::env::var("SOFTPNEU_ISA").as_deref() {
        Ok("portable") => Isa::Portable,
        Ok("avx2") if cpu as u8 >= Isa::Avx2 as u8 => Isa::Avx2,
        _ => cpu,
    };
    DETECTED.store(isa as u8, Ordering::Relaxed);
    isa
}

/// The widest level the CPU supports.
pub fn supported() -> Isa {
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma");
        if avx2 && std::arch::is_x86_feature_detected!("avx512f") {
            return Isa::Avx512;
        }
        if avx2 {
            return Isa::Avx2;
        }
    }
    Isa::Portable
}

/// Defines, inside an `impl` block, a method `$name` that runs the `#[inline(always)]` method
/// `$body` (same arguments) compiled for the level [`detected`] returns, and the two
/// `target_feature` instantiations it dispatches to (`$avx2`, `$avx512`). The one source of the
/// kernels' per-instruction-set entry points.
#[macro_export]
macro_rules! isa_dispatch {
    ($(#[$doc:meta])* $vis:vis fn $name:ident / $avx2:ident / $avx512:ident = $body:ident(&self $(, $arg:ident: $ty:ty)*) $(-> $ret:ty)?) => {
        $(#[$doc])*
        $vis fn $name(&self $(, $arg: $ty)*) $(-> $ret)? {
            match $crate::isa::detected() {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the CPU has AVX-512F, AVX2 and FMA (detected).
                $crate::isa::Isa::Avx512 => unsafe { self.$avx512($($arg),*) },
                #[cfg(target_arch = "x86_64")]
                // SAFETY: the CPU has AVX2 and FMA (detected).
                $crate::isa::Isa::Avx2 => unsafe { self.$avx2($($arg),*) },
                _ => self.$body($($arg),*),
            }
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        fn $avx2(&self $(, $arg: $ty)*) $(-> $ret)? {
            self.$body($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx2,fma")]
        fn $avx512(&self $(, $arg: $ty)*) $(-> $ret)? {
            self.$body($($arg),*)
        }
    };
}
