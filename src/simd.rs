//! Whether the AVX2 loops run: the CPU has AVX2 and `IBLBAKE_PORTABLE` is not set. Both
//! paths sum in the same order, so they give the same bits; the variable lets a test (or a
//! user chasing a difference) run the portable loops on an AVX2 machine.

/// True when the AVX2 loops may run here (checked once a process).
#[inline]
pub fn avx2() -> bool {
    use std::sync::OnceLock;
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        let has = std::arch::is_x86_feature_detected!("avx2");
        #[cfg(not(target_arch = "x86_64"))]
        let has = false;
        has && std::env::var_os("IBLBAKE_PORTABLE").is_none()
    })
}
