//! What this processor can run beyond the x86-64 baseline (SSE2), detected once at run time.
//!
//! The kernels that work on many derivative directions at once (the wide stage evaluation, the
//! stage sensitivity solve) have a second copy compiled for AVX2 and FMA, taken when the CPU has
//! them: the same binary runs everywhere and uses the wider vectors where they exist. The copies
//! compute bit for bit the same numbers: Rust never fuses a product and a sum into an FMA
//! unless asked (`mul_add`, which is exact either way), nor reorders floating-point operations,
//! so only the vector width changes, and IEEE arithmetic is the same at every width.

use std::sync::OnceLock;

/// Whether the AVX2 + FMA copies of the wide kernels may run here; `NEOLUNG_PORTABLE=1` in the
/// environment turns them off (to compare, or to rule them out).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
pub(crate) fn wide_vectors() -> bool {
    static WIDE: OnceLock<bool> = OnceLock::new();
    *WIDE.get_or_init(|| {
        let off = std::env::var_os("NEOLUNG_PORTABLE").is_some_and(|v| v == "1");
        !off && detected()
    })
}

#[cfg(target_arch = "x86_64")]
fn detected() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

#[cfg(not(target_arch = "x86_64"))]
fn detected() -> bool {
    false
}
