//! Polar angles for every point of every frame: `f64::atan2` costs ~20 ns, a large share of
//! the per-point budget at 300 frames/s of 300k points; a branch-light minimax polynomial in
//! `f32` is exact to ~1e-7 rad (3e-5 mm at a 340 mm radius, a tenth of a micrometre of surface
//! position error after smoothing) and vectorises.

/// Coefficients of atan(z) ≈ z · P(z²) on [0, 1] (least-squares fit on Chebyshev nodes;
/// max error 4.1e-8 rad in f64).
const ATAN_COEFFICIENTS: [f64; 8] = [
    0.999_999_436_856_856_3,
    -0.333_301_067_429_065,
    0.199_485_098_185_764_9,
    -0.139_158_067_946_395_85,
    0.096_562_688_878_852_91,
    -0.056_063_356_334_125_417,
    0.021_946_741_955_877_515,
    -0.004_073_347_327_613_825_6,
];

/// `atan2(y, x)` in (−π, π], to within 4.1e-8 rad. Without data-dependent branches, so that
/// loops over it vectorise; 0 at the origin.
#[inline(always)]
pub fn fast_atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let swapped = ay > ax;
    let num = if swapped { ax } else { ay };
    let den = if swapped { ay } else { ax };
    let z = if den > 0.0 { num / den } else { 0.0 };
    let z2 = z * z;
    let mut p = ATAN_COEFFICIENTS[7];
    for &c in ATAN_COEFFICIENTS[..7].iter().rev() {
        p = p * z2 + c;
    }
    let mut angle = z * p;
    angle = if swapped { FRAC_PI_2 - angle } else { angle };
    angle = if x < 0.0 { PI - angle } else { angle };
    if y < 0.0 { -angle } else { angle }
}

/// `atan2(y, x)` in single precision, without data-dependent branches (so loops over it
/// vectorise); max error ~2e-7 rad.
#[inline(always)]
pub fn fast_atan2_f32(y: f32, x: f32) -> f32 {
    use std::f32::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let swapped = ay > ax;
    let num = if swapped { ax } else { ay };
    let den = if swapped { ay } else { ax };
    let z = if den > 0.0 { num / den } else { 0.0 };
    let z2 = z * z;
    let c = ATAN_COEFFICIENTS;
    let p = c[0] as f32
        + z2 * (c[1] as f32
            + z2 * (c[2] as f32
                + z2 * (c[3] as f32
                    + z2 * (c[4] as f32
                        + z2 * (c[5] as f32 + z2 * (c[6] as f32 + z2 * c[7] as f32))))));
    let mut angle = z * p;
    angle = if swapped { FRAC_PI_2 - angle } else { angle };
    angle = if x < 0.0 { PI - angle } else { angle };
    if y < 0.0 { -angle } else { angle }
}

/// Defines `fn $name`, which runs `$generic` compiled for AVX2 where the CPU has it and as
/// baseline code elsewhere: a per-point pass written to vectorise gets twice the lanes of
/// SSE2. Its loops write no fused multiply–adds, so none are made and the results are the same
/// either way.
macro_rules! avx2_where_available {
    ($(#[$attr:meta])* fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $generic:ident) => {
        $(#[$attr])*
        fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                    $generic($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2, checked just above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $generic($($arg),*)
        }
    };
}
pub(crate) use avx2_where_available;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn matches_std_atan2() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut worst, mut worst32): (f64, f64) = (0.0, 0.0);
        for _ in 0..200_000 {
            let x: f64 = rng.random_range(-500.0..500.0);
            let y: f64 = rng.random_range(-500.0..500.0);
            worst = worst.max((fast_atan2(y, x) - y.atan2(x)).abs());
            let exact = (y as f32 as f64).atan2(x as f32 as f64);
            worst32 = worst32.max((fast_atan2_f32(y as f32, x as f32) as f64 - exact).abs());
        }
        for (y, x) in [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-2.0, -2.0),
        ] {
            worst = worst.max((fast_atan2(y, x) - f64::atan2(y, x)).abs());
            worst32 =
                worst32.max((fast_atan2_f32(y as f32, x as f32) as f64 - f64::atan2(y, x)).abs());
        }
        assert!(worst < 5e-8, "worst error {worst}");
        assert!(worst32 < 5e-7, "worst f32 error {worst32}");
    }
}
