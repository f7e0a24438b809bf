//! Flush-to-zero and denormals-are-zero for the current thread.
//!
//! Adam's moments and small gradients drift into subnormal range during training, where each
//! operation costs ~100 cycles (DESIGN.md measured 2.3x on the whole update). Training always
//! runs in this mode, on every worker, so its numbers do not depend on who called it.

/// While alive, the thread's SSE/AVX arithmetic flushes subnormals to zero; dropping it
/// restores the previous mode.
#[derive(Debug)]
pub struct FlushDenormals {
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    saved: u32,
}

#[cfg(target_arch = "x86_64")]
#[allow(deprecated)] // _mm_getcsr/_mm_setcsr are the documented way to reach MXCSR.
impl FlushDenormals {
    const FTZ_DAZ: u32 = 0x8040;

    /// Turns FTZ and DAZ on for this thread.
    pub fn enable() -> Self {
        use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
        // SAFETY: setting MXCSR's FTZ/DAZ bits only changes how subnormals round.
        unsafe {
            let saved = _mm_getcsr();
            _mm_setcsr(saved | Self::FTZ_DAZ);
            Self { saved }
        }
    }

    /// True if FTZ and DAZ are on in this thread.
    pub fn active() -> bool {
        // SAFETY: reading MXCSR has no side effect.
        unsafe { std::arch::x86_64::_mm_getcsr() & Self::FTZ_DAZ == Self::FTZ_DAZ }
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(deprecated)]
impl Drop for FlushDenormals {
    fn drop(&mut self) {
        // SAFETY: restores the mode saved by `enable`.
        unsafe { std::arch::x86_64::_mm_setcsr(self.saved) }
    }
}

#[cfg(not(target_arch = "x86_64"))]
impl FlushDenormals {
    /// No-op on other architectures.
    pub fn enable() -> Self {
        Self { saved: 0 }
    }

    /// Always false on other architectures.
    pub fn active() -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flushes_subnormals_and_restores() {
        let tiny = std::hint::black_box(f32::MIN_POSITIVE);
        let half = std::hint::black_box(0.5f32);
        assert!((tiny * half) > 0.0, "subnormal result without FTZ");
        {
            let _guard = FlushDenormals::enable();
            if cfg!(target_arch = "x86_64") {
                assert!(FlushDenormals::active());
                assert_eq!(std::hint::black_box(tiny) * std::hint::black_box(half), 0.0);
            }
        }
        assert!((tiny * half) > 0.0);
    }
}
