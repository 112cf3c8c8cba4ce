//! The floating-point types the kernels are generic over (f32 mirrors the GPU, f64 polishes).

use std::fmt::Debug;

/// A kernel scalar: `f32` (the GPU's precision) or `f64` (the reference and the polish).
pub trait Real: num_traits::Float + num_traits::FloatConst + Debug + Default + Send + Sync + 'static {
    /// Converts a constant; exact for f64, rounded to nearest for f32.
    fn c(x: f64) -> Self;
    fn to_f64(self) -> f64;
    /// A whole number in [0, 2²³) as u32, by the float's bits (x + 2²³ puts x in the low
    /// mantissa bits; 2⁵² for f64): unlike `as`, which saturates lane by lane in scalar
    /// code, this stays vector code. Other inputs give some u32 (callers bound-check it).
    fn whole_to_u32(self) -> u32;
    /// Whether this precision samples the terrain from row cubics (f32: the GPU's form and
    /// the fast one) or from the B-spline coefficients and weights (f64: the reference the
    /// f32 kernels are checked against); see `Terrain::coeffs`.
    const ROW_CUBICS: bool;
    const NAME: &'static str;
}

impl Real for f64 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn whole_to_u32(self) -> u32 {
        (self + 4_503_599_627_370_496.0).to_bits() as u32
    }
    const ROW_CUBICS: bool = false;
    const NAME: &'static str = "f64";
}

impl Real for f32 {
    #[inline(always)]
    fn c(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn whole_to_u32(self) -> u32 {
        (self + 8_388_608.0).to_bits().wrapping_sub(0x4B00_0000)
    }
    const ROW_CUBICS: bool = true;
    const NAME: &'static str = "f32";
}
