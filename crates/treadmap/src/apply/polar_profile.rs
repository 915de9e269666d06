//! The reference inner meridian profile in polar form about a section centre.
//!
//! A tyre's inner meridian section is an arch: every ray from a point inside it (on the
//! centre plane, between bead and crown) crosses the liner once, and stays crossing it once
//! when the tyre is flattened, indented or bulged by a load. Polar coordinates (φ, distance)
//! about that centre therefore parametrise both the reference and the deformed section, and a
//! deformed surface becomes a height field `w(θ, φ)` over the reference — cheap to bin, smooth
//! and sample, which is what makes the per-frame chart fit fast.

use crate::apply::fast_math::fast_atan2;

/// Samples of the profile's polar radius per radian of φ at the crown: 4 per millimetre of
/// arc for a 70 mm crown distance is ample for a profile that is smooth on the scale of mm.
const SAMPLES_PER_MM: f64 = 4.0;

/// Why a profile cannot be put in polar form.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PolarProfileError {
    #[error("the reference profile has fewer than 3 points")]
    TooShort,
    #[error(
        "no point inside the reference meridian profile sees it as a single arch (is it a tyre liner section?)"
    )]
    NotStarShaped,
}

/// The profile `r(φ)`: distance from the section centre `(centre_rho, 0)` (meridian-plane
/// coordinates ρ = distance from the axle, z along the axle) to the reference inner surface, at
/// polar angle φ measured from the +ρ direction (towards the crown), positive towards +z.
#[derive(Clone, Debug, PartialEq)]
pub struct PolarProfile {
    pub centre_rho: f64,
    /// φ of the first sample (rad).
    pub phi_start: f64,
    /// Spacing of the samples (rad).
    pub phi_step: f64,
    /// `r(φ)` at `phi_start + k · phi_step` (mm).
    pub radius: Vec<f64>,
}

impl PolarProfile {
    /// Polar form of a profile polyline `(ρ, z)`, ordered from −z to +z. The centre is chosen
    /// on z = 0 where the profile is most evenly star-shaped.
    pub fn from_profile(profile: &[[f64; 2]]) -> Result<PolarProfile, PolarProfileError> {
        if profile.len() < 3 {
            return Err(PolarProfileError::TooShort);
        }
        let rho_max = profile.iter().map(|p| p[0]).fold(f64::MIN, f64::max);
        let rho_min = profile.iter().map(|p| p[0]).fold(f64::MAX, f64::min);
        // Candidate centres between the lowest and highest point of the arch; keep the one
        // whose polar angle grows most steadily along the profile.
        const CANDIDATES: usize = 32;
        let mut best: Option<(f64, f64)> = None;
        for k in 1..CANDIDATES {
            let centre = rho_min + (rho_max - rho_min) * k as f64 / CANDIDATES as f64;
            let angles: Vec<f64> = profile
                .iter()
                .map(|p| fast_atan2(p[1], p[0] - centre))
                .collect();
            let min_step = angles
                .windows(2)
                .map(|w| w[1] - w[0])
                .fold(f64::INFINITY, f64::min);
            if min_step > 0.0 && best.is_none_or(|(_, s)| min_step > s) {
                best = Some((centre, min_step));
            }
        }
        let (centre_rho, _) = best.ok_or(PolarProfileError::NotStarShaped)?;
        Self::about(profile, centre_rho)
    }

    /// Polar form about a given centre `(centre_rho, 0)` — the map's section pole, so that
    /// apply parametrises sections exactly as the bake did.
    pub fn about(profile: &[[f64; 2]], centre_rho: f64) -> Result<PolarProfile, PolarProfileError> {
        if profile.len() < 3 {
            return Err(PolarProfileError::TooShort);
        }
        let rho_max = profile.iter().map(|p| p[0]).fold(f64::MIN, f64::max);
        let angles: Vec<f64> = profile
            .iter()
            .map(|p| fast_atan2(p[1], p[0] - centre_rho))
            .collect();
        if angles.windows(2).any(|w| w[1] <= w[0]) {
            return Err(PolarProfileError::NotStarShaped);
        }
        let polar: Vec<(f64, f64)> = profile
            .iter()
            .map(|p| {
                let dr = p[0] - centre_rho;
                (fast_atan2(p[1], dr), dr.hypot(p[1]))
            })
            .collect();
        let (phi_first, phi_last) = (polar[0].0, polar[polar.len() - 1].0);
        let crown_radius = rho_max - centre_rho;
        let phi_step = 1.0 / (SAMPLES_PER_MM * crown_radius.max(1.0));
        let n = ((phi_last - phi_first) / phi_step).floor() as usize + 1;
        let mut radius = Vec::with_capacity(n);
        let mut seg = 0;
        for k in 0..n {
            let phi = phi_first + k as f64 * phi_step;
            while seg + 2 < polar.len() && polar[seg + 1].0 < phi {
                seg += 1;
            }
            let (a, b) = (polar[seg], polar[seg + 1]);
            let t = ((phi - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
            radius.push(a.1 + t * (b.1 - a.1));
        }
        Ok(PolarProfile {
            centre_rho,
            phi_start: phi_first,
            phi_step,
            radius,
        })
    }

    pub fn phi_end(&self) -> f64 {
        self.phi_start + (self.radius.len() - 1) as f64 * self.phi_step
    }

    /// `r(φ)` by linear interpolation; `None` outside the profile.
    #[inline]
    pub fn radius_at(&self, phi: f64) -> Option<f64> {
        let x = (phi - self.phi_start) / self.phi_step;
        if x.is_nan() || x < 0.0 {
            return None;
        }
        let k = x as usize;
        if k + 1 >= self.radius.len() {
            return (k + 1 == self.radius.len() && x == k as f64).then(|| self.radius[k]);
        }
        let t = x - k as f64;
        Some(self.radius[k] + t * (self.radius[k + 1] - self.radius[k]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A circular arch of radius 100 about (250, 0), from −120° to +120°.
    fn arch() -> Vec<[f64; 2]> {
        (0..=240)
            .map(|k| {
                let a = (k as f64 - 120.0).to_radians();
                [250.0 + 100.0 * a.cos(), 100.0 * a.sin()]
            })
            .collect()
    }

    #[test]
    fn circular_arch_has_constant_radius_about_some_centre() {
        let polar = PolarProfile::from_profile(&arch()).unwrap();
        // Whatever centre is picked, r(φ) reproduces the points.
        for p in arch().iter().step_by(7).skip(1) {
            let dr = p[0] - polar.centre_rho;
            let phi = fast_atan2(p[1], dr);
            let r = polar.radius_at(phi).unwrap();
            assert!((r - dr.hypot(p[1])).abs() < 0.05, "phi {phi}: {r}");
        }
        assert!(polar.radius_at(polar.phi_end() + 0.1).is_none());
    }

    #[test]
    fn a_profile_that_folds_is_refused() {
        let mut s = arch();
        s.extend(arch().into_iter().rev().map(|p| [p[0] - 30.0, p[1]]));
        assert_eq!(
            PolarProfile::from_profile(&s),
            Err(PolarProfileError::NotStarShaped)
        );
    }
}
