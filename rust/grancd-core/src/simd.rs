//! Wider vector instructions for the hot kernels, chosen at run time (docs/method.md#vector-width).
//!
//! The portable build targets baseline x86-64 (SSE2), which leaves most of a modern core idle in
//! the contact sweeps and the element loops. The few kernels that dominate a step are compiled
//! three times (as built, for AVX2 and for AVX-512), and the widest copy the CPU can run is used.
//! The arithmetic does not change with the width: Rust never fuses a multiply and an add, nor
//! reorders floating-point operations, so every copy performs the same IEEE operations in the
//! same order and gives the same bits (checked by `tests/simd_kernels.rs`).

use std::sync::atomic::{AtomicU8, Ordering};

use crate::error::{GrancdError, Result};

/// Vector instruction sets the kernels have copies for, narrowest first.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum VectorWidth {
    /// As built (SSE2 on x86-64).
    Baseline = 1,
    Avx2 = 2,
    Avx512 = 3,
}

impl VectorWidth {
    pub const ALL: [VectorWidth; 3] = [
        VectorWidth::Baseline,
        VectorWidth::Avx2,
        VectorWidth::Avx512,
    ];

    pub fn name(self) -> &'static str {
        match self {
            VectorWidth::Baseline => "baseline",
            VectorWidth::Avx2 => "avx2",
            VectorWidth::Avx512 => "avx512",
        }
    }

    pub fn from_name(name: &str) -> Result<VectorWidth> {
        VectorWidth::ALL
            .into_iter()
            .find(|w| w.name() == name)
            .ok_or_else(|| {
                GrancdError::invalid_parameter("vector_width", name, "baseline, avx2 or avx512")
            })
    }
}

/// 0 until the first kernel call decides.
static STATE: AtomicU8 = AtomicU8::new(0);

/// The widest copy this CPU can run.
pub fn widest_supported() -> VectorWidth {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") {
            return VectorWidth::Avx512;
        }
        if std::is_x86_feature_detected!("avx2") {
            return VectorWidth::Avx2;
        }
    }
    VectorWidth::Baseline
}

/// The copy the kernels run.
#[inline]
pub fn vector_width() -> VectorWidth {
    match STATE.load(Ordering::Relaxed) {
        0 => {
            let w = widest_supported();
            STATE.store(w as u8, Ordering::Relaxed);
            w
        }
        // the discriminants are 1, 2, 3 in the order of `ALL`
        s => VectorWidth::ALL[usize::from(s) - 1],
    }
}

/// Use at most `limit` from now on, process-wide (the default is the widest the CPU has);
/// returns the width that will run. For tests and benchmarks: the results are the same either
/// way.
pub fn set_vector_width(limit: VectorWidth) -> VectorWidth {
    let w = limit.min(widest_supported());
    STATE.store(w as u8, Ordering::Relaxed);
    w
}

/// Define a function or method `$name` with the body given, run in the copy compiled for
/// [`vector_width`]. `$imp` names the body (an `#[inline(always)]` function with the same
/// signature) and `$avx2`, `$avx512` its wide copies.
macro_rules! wide_dispatch {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident (&$this:tt $(, $arg:ident : $ty:ty)* $(,)?) -> $ret:ty
            => ($imp:ident, $avx2:ident, $avx512:ident) $body:block
    ) => {
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn $imp(&$this $(, $arg: $ty)*) -> $ret $body

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $avx2(&$this $(, $arg: $ty)*) -> $ret {
            $this.$imp($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $avx512(&$this $(, $arg: $ty)*) -> $ret {
            $this.$imp($($arg),*)
        }

        $(#[$meta])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name(&$this $(, $arg: $ty)*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            match $crate::simd::vector_width() {
                // SAFETY: `vector_width` never exceeds what the CPU has.
                $crate::simd::VectorWidth::Avx512 => return unsafe { $this.$avx512($($arg),*) },
                $crate::simd::VectorWidth::Avx2 => return unsafe { $this.$avx2($($arg),*) },
                $crate::simd::VectorWidth::Baseline => {}
            }
            $this.$imp($($arg),*)
        }
    };
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident ($($arg:ident : $ty:ty),* $(,)?)
            => ($imp:ident, $avx2:ident, $avx512:ident) $body:block
    ) => {
        #[inline(always)]
        #[allow(clippy::too_many_arguments)]
        fn $imp($($arg: $ty),*) $body

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $avx2($($arg: $ty),*) {
            $imp($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        #[allow(clippy::too_many_arguments)]
        unsafe fn $avx512($($arg: $ty),*) {
            $imp($($arg),*)
        }

        $(#[$meta])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            match $crate::simd::vector_width() {
                // SAFETY: `vector_width` never exceeds what the CPU has.
                $crate::simd::VectorWidth::Avx512 => return unsafe { $avx512($($arg),*) },
                $crate::simd::VectorWidth::Avx2 => return unsafe { $avx2($($arg),*) },
                $crate::simd::VectorWidth::Baseline => {}
            }
            $imp($($arg),*)
        }
    };
}
pub(crate) use wide_dispatch;
