//! Analytic cross-sections with known answers, for tests, benchmarks and demonstrations:
//!
//! - a circular ring: constant thickness, so the exact answer is known everywhere;
//! - a tyre meridian section (bead to bead, SUV-like: crown, shoulders, sidewalls, beads) with
//!   a lug step pattern with drafted walls, and the same section pressed flat at the tread by
//!   a model that is *not* the method's assumption: the section bends about a neutral line
//!   inside the carcass that keeps its length, material lines stay normal to that line, so the
//!   inner liner stretches by (depth × change of curvature). The beads stay on the rim (same
//!   position and tangent), the crown is flat over the contact and the sidewalls bulge.
//! - an anti-aliased picture of a painted section, like a flat-bed scan.
//!
//! The meridian section's neutral line is given by its curvature as a smooth function of arc
//! length σ from the crown centre (symmetric), and integrated numerically; the deformed one
//! adds a curvature change whose three amplitudes are solved so that the bead keeps its
//! tangent and lateral position and the crown rises by the requested deflection.

use super::extract::{GreyImage, gaussian_blur};
use crate::Curve2;
use nalgebra::{Matrix3, Point2, Rotation2, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;

/// A section's inner and outer curves and its reference point.
#[derive(Clone, Debug, PartialEq)]
pub struct SectionCurves {
    pub inner: Curve2,
    pub outer: Curve2,
    /// A point on the inner curve: the reference dot.
    pub origin: Point2<f64>,
}

/// A circular ring arc: inner radius `inner_radius`, constant `thickness`, centred on the
/// origin and spanning `half_angle` radians either side of straight down (−y), the inner
/// sampled every `inner_step` radians and the outer densely enough (chord sagitta < 1e-7 mm)
/// that its polyline is the circle to well below 1e-6 mm.
pub fn ring(inner_radius: f64, thickness: f64, half_angle: f64, inner_step: f64) -> SectionCurves {
    const OUTER_SAGITTA_MM: f64 = 1e-7;
    let outer_radius = inner_radius + thickness;
    let outer_step = (8.0 * OUTER_SAGITTA_MM / outer_radius).sqrt();
    let arc = |radius: f64, step: f64| {
        let n = (2.0 * half_angle / step).ceil() as usize;
        Curve2::new(
            (0..=n)
                .map(|i| {
                    let a = -0.5 * PI - half_angle + 2.0 * half_angle * i as f64 / n as f64;
                    Point2::new(radius * a.cos(), radius * a.sin())
                })
                .collect(),
        )
    };
    SectionCurves {
        inner: arc(inner_radius, inner_step),
        outer: arc(outer_radius, outer_step),
        origin: Point2::new(0.0, -inner_radius),
    }
}

/// Gauss–Legendre 5-point nodes and weights on [0, 1].
const GL_NODES: [f64; 5] = [
    0.046_910_077_030_668,
    0.230_765_344_947_158,
    0.5,
    0.769_234_655_052_842,
    0.953_089_922_969_332,
];
const GL_WEIGHTS: [f64; 5] = [
    0.118_463_442_528_095,
    0.239_314_335_249_683,
    0.284_444_444_444_444,
    0.239_314_335_249_683,
    0.118_463_442_528_095,
];

/// Integration step along the neutral line (mm).
const NEUTRAL_STEP_MM: f64 = 0.1;

/// C¹ ramp from 0 (u ≤ −½) to 1 (u ≥ ½).
fn ramp(u: f64) -> f64 {
    if u <= -0.5 {
        0.0
    } else if u >= 0.5 {
        1.0
    } else {
        0.5 + 0.5 * (PI * u).sin()
    }
}

/// C¹ bump: 1 at `centre`, 0 beyond `half_width`.
fn bump(s: f64, centre: f64, half_width: f64) -> f64 {
    let u = (s - centre) / half_width;
    if u.abs() >= 1.0 {
        0.0
    } else {
        0.5 + 0.5 * (PI * u).cos()
    }
}

/// The shape of a meridian section and of its load.
#[derive(Clone, Debug, PartialEq)]
pub struct MeridianSpec {
    /// Neutral-line curvature pieces from the crown centre: (σ where it starts, curvature
    /// 1/mm); positive bends towards the axle.
    pub curvature: Vec<(f64, f64)>,
    /// Length over which one curvature blends into the next (mm).
    pub blend: f64,
    /// Neutral line from the crown centre to each bead (mm).
    pub half_length: f64,
    /// Depth of the neutral line outside the inner liner in the tread and in the sidewall (mm),
    /// and the σ range over which one changes into the other.
    pub neutral_depth_tread: f64,
    pub neutral_depth_sidewall: f64,
    pub depth_change: (f64, f64),
    /// Carcass thickness under the tread, in the sidewall and at the bead (mm), and where they
    /// change (σ ranges).
    pub carcass_tread: f64,
    pub carcass_sidewall: f64,
    pub carcass_bead: f64,
    pub carcass_change: (f64, f64),
    pub bead_change: (f64, f64),
    /// Lug pattern: height, period, top width, groove bottom width and wall run along σ (mm);
    /// lugs only where |σ| < `tread_half_width`. A block is centred on σ = 0.
    pub lug_height: f64,
    pub lug_period: f64,
    pub lug_top: f64,
    pub lug_wall_run: f64,
    pub tread_half_width: f64,
    /// Load: the crown is flat over |σ| < `contact_half_length` (blending over `blend`) and
    /// rises by `deflection` relative to the beads.
    pub contact_half_length: f64,
    pub deflection: f64,
    /// Centre and half width of the three curvature-change bumps the solve uses (shoulder,
    /// upper and lower sidewall).
    pub bumps: [(f64, f64); 3],
}

impl MeridianSpec {
    /// An SUV all-terrain tyre (265/70R17-like: about 265 mm wide, 185 mm section height), the
    /// kind of tyre the paper scanned, with 12 mm blocks and 14° drafted walls.
    pub fn suv(deflection: f64) -> MeridianSpec {
        MeridianSpec {
            curvature: vec![
                (0.0, 1.0 / 300.0),
                (80.0, 1.0 / 28.0),
                (114.0, 1.0 / 85.0),
                (212.0, -1.0 / 50.0),
                (236.0, 1.0 / 40.0),
            ],
            blend: 8.0,
            half_length: 250.0,
            neutral_depth_tread: 5.0,
            neutral_depth_sidewall: 3.0,
            depth_change: (100.0, 130.0),
            carcass_tread: 10.0,
            carcass_sidewall: 7.0,
            carcass_bead: 18.0,
            carcass_change: (105.0, 130.0),
            bead_change: (215.0, 245.0),
            lug_height: 12.0,
            lug_period: 30.0,
            lug_top: 18.0,
            lug_wall_run: 3.0,
            tread_half_width: 102.0,
            contact_half_length: 70.0,
            deflection,
            bumps: [(100.0, 25.0), (145.0, 35.0), (190.0, 30.0)],
        }
    }

    fn reference_curvature(&self, s: f64) -> f64 {
        let s = s.abs();
        let mut k = self.curvature[0].1;
        for w in self.curvature.windows(2) {
            k += (w[1].1 - w[0].1) * ramp((s - w[1].0) / self.blend);
        }
        k
    }

    /// Flattening of the crown over the contact: 1 inside, 0 outside.
    fn contact_weight(&self, s: f64) -> f64 {
        1.0 - ramp((s.abs() - self.contact_half_length) / self.blend)
    }

    fn deformed_curvature(&self, s: f64, amplitudes: &Vector3<f64>) -> f64 {
        let a = s.abs();
        let mut k = self.reference_curvature(s) * (1.0 - self.contact_weight(s));
        for (i, &(centre, half)) in self.bumps.iter().enumerate() {
            k += amplitudes[i] * bump(a, centre, half);
        }
        k
    }

    /// Depth of the neutral line outside the inner liner at σ (mm).
    pub fn neutral_depth(&self, s: f64) -> f64 {
        let (from, to) = self.depth_change;
        let u = (s.abs() - 0.5 * (from + to)) / (to - from);
        self.neutral_depth_tread
            + (self.neutral_depth_sidewall - self.neutral_depth_tread) * ramp(u)
    }

    /// Lug height at σ: a step pattern with drafted walls (piecewise linear, kinks at the
    /// edges listed by [`Self::lug_edges`]).
    fn lug(&self, s: f64) -> f64 {
        let a = s.abs();
        if a >= self.tread_half_width {
            return 0.0;
        }
        // Distance from the nearest block centre.
        let d = (a - self.lug_period * (a / self.lug_period).round()).abs();
        let top = 0.5 * self.lug_top;
        if d <= top {
            self.lug_height
        } else if d <= top + self.lug_wall_run {
            self.lug_height * (1.0 - (d - top) / self.lug_wall_run)
        } else {
            0.0
        }
    }

    /// σ of every lug edge (top and bottom of each wall), where the outer curve has a corner.
    fn lug_edges(&self) -> Vec<f64> {
        let top = 0.5 * self.lug_top;
        let mut edges = Vec::new();
        let blocks = (self.tread_half_width / self.lug_period).ceil() as i64 + 1;
        for k in -blocks..=blocks {
            let c = k as f64 * self.lug_period;
            for e in [
                c - top - self.lug_wall_run,
                c - top,
                c + top,
                c + top + self.lug_wall_run,
            ] {
                if e.abs() < self.tread_half_width {
                    edges.push(e);
                }
            }
        }
        edges
    }

    /// Total thickness inner to outer along the material normal at σ (mm).
    pub fn thickness(&self, s: f64) -> f64 {
        let a = s.abs();
        let mid = |(from, to): (f64, f64)| (a - 0.5 * (from + to)) / (to - from);
        let carcass = self.carcass_tread
            + (self.carcass_sidewall - self.carcass_tread) * ramp(mid(self.carcass_change))
            + (self.carcass_bead - self.carcass_sidewall) * ramp(mid(self.bead_change));
        carcass + self.lug(s)
    }
}

/// A neutral line integrated from its curvature: tangent angle and position every
/// [`NEUTRAL_STEP_MM`] from the crown centre (σ ≥ 0; the other half is its mirror image).
struct NeutralLine<F: Fn(f64) -> f64> {
    curvature: F,
    table: Vec<(f64, Vector2<f64>)>,
}

impl<F: Fn(f64) -> f64> NeutralLine<F> {
    fn new(curvature: F, half_length: f64) -> Self {
        let steps = (half_length / NEUTRAL_STEP_MM).ceil() as usize;
        let mut table = Vec::with_capacity(steps + 1);
        let mut state = (0.0, Vector2::zeros());
        table.push(state);
        for j in 0..steps {
            state = advance(
                &curvature,
                j as f64 * NEUTRAL_STEP_MM,
                state,
                NEUTRAL_STEP_MM,
            );
            table.push(state);
        }
        NeutralLine { curvature, table }
    }

    /// Tangent angle and position at σ (either sign).
    fn at(&self, s: f64) -> (f64, Vector2<f64>) {
        let a = s.abs();
        let j = ((a / NEUTRAL_STEP_MM) as usize).min(self.table.len() - 1);
        let from = j as f64 * NEUTRAL_STEP_MM;
        let (angle, p) = advance(&self.curvature, from, self.table[j], a - from);
        if s < 0.0 {
            (-angle, Vector2::new(-p.x, p.y))
        } else {
            (angle, p)
        }
    }

    /// Point at σ offset by `h` along the outward (right-hand) normal.
    fn offset_point(&self, s: f64, h: f64) -> Point2<f64> {
        let (angle, p) = self.at(s);
        let outward = Vector2::new(angle.sin(), -angle.cos());
        Point2::from(p + outward * h)
    }
}

/// Why a synthetic section could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SyntheticError {
    #[error(
        "the bending model did not converge for a deflection of {deflection} mm (residual \
{residual:.2e}); ask for a smaller deflection"
    )]
    NotConverged { deflection: f64, residual: f64 },
}

/// Newton iterations for the curvature-change amplitudes.
const SOLVE_ITERATIONS: usize = 40;
const SOLVE_TOLERANCE: f64 = 1e-10;
const SOLVE_DIFFERENCE: f64 = 1e-7;

/// The reference and the pressed meridian section, with what the test needs to know.
#[derive(Clone, Debug, PartialEq)]
pub struct MeridianPair {
    pub reference: SectionCurves,
    /// The pressed section, in its own frame (`deformed_from_reference` applied).
    pub deformed: SectionCurves,
    /// The solved curvature-change amplitudes (1/mm) of the shoulder and sidewall bumps.
    pub curvature_amplitudes: [f64; 3],
    /// The rigid motion placing the deformed section in its own frame.
    pub deformed_from_reference: (Rotation2<f64>, Vector2<f64>),
}

/// How densely to sample the curves (mm along the neutral line).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sampling {
    pub inner_step: f64,
    pub outer_step: f64,
}

/// Makes the reference and the pressed section. The deformed curves are moved by
/// `deformed_from_reference` so that nothing depends on the two sharing a frame.
pub fn meridian_pair(
    spec: &MeridianSpec,
    sampling: Sampling,
    deformed_from_reference: (Rotation2<f64>, Vector2<f64>),
) -> Result<MeridianPair, SyntheticError> {
    let reference = NeutralLine::new(|s| spec.reference_curvature(s), spec.half_length);
    let amplitudes = solve_amplitudes(spec, &reference)?;
    let deformed = NeutralLine::new(
        |s| spec.deformed_curvature(s, &amplitudes),
        spec.half_length,
    );
    let (rotation, shift) = deformed_from_reference;
    // Both neutral lines start at the crown centre; lifting the pressed one by the deflection
    // puts its beads back where the reference's are.
    let lift = Vector2::new(0.0, spec.deflection);
    let curves = |line: &dyn Fn(f64, f64) -> Point2<f64>, moved: bool| {
        let place = |p: Point2<f64>| {
            if moved {
                rotation * (p + lift) + shift
            } else {
                p
            }
        };
        let inner = sample_along(spec.half_length, sampling.inner_step, &[])
            .into_iter()
            .map(|s| place(line(s, -spec.neutral_depth(s))))
            .collect();
        let outer = sample_along(spec.half_length, sampling.outer_step, &spec.lug_edges())
            .into_iter()
            .map(|s| place(line(s, spec.thickness(s) - spec.neutral_depth(s))))
            .collect();
        SectionCurves {
            inner: Curve2::new(inner),
            outer: Curve2::new(outer),
            origin: place(line(0.0, -spec.neutral_depth(0.0))),
        }
    };
    Ok(MeridianPair {
        reference: curves(&|s, h| reference.offset_point(s, h), false),
        deformed: curves(&|s, h| deformed.offset_point(s, h), true),
        curvature_amplitudes: [amplitudes[0], amplitudes[1], amplitudes[2]],
        deformed_from_reference,
    })
}

/// σ from −half to +half every `step`, with `extra` σ values (corners) added in order.
fn sample_along(half: f64, step: f64, extra: &[f64]) -> Vec<f64> {
    let n = (2.0 * half / step).round() as i64;
    let mut s: Vec<f64> = (0..=n)
        .map(|i| -half + 2.0 * half * i as f64 / n as f64)
        .collect();
    s.extend_from_slice(extra);
    s.sort_by(f64::total_cmp);
    s.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    s
}

/// The three curvature-change amplitudes that keep the bead's tangent and lateral position
/// and lift the crown by the deflection (Newton, finite-difference Jacobian).
fn solve_amplitudes<F: Fn(f64) -> f64>(
    spec: &MeridianSpec,
    reference: &NeutralLine<F>,
) -> Result<Vector3<f64>, SyntheticError> {
    let (ref_angle, ref_bead) = reference.at(spec.half_length);
    let residual = |a: &Vector3<f64>| {
        let (angle, bead) = advance_whole(&|s| spec.deformed_curvature(s, a), spec.half_length);
        Vector3::new(
            angle - ref_angle,
            bead.x - ref_bead.x,
            bead.y - ref_bead.y + spec.deflection,
        )
    };
    let mut a = Vector3::zeros();
    let mut r = residual(&a);
    for _ in 0..SOLVE_ITERATIONS {
        if r.norm() < SOLVE_TOLERANCE {
            return Ok(a);
        }
        let mut jacobian = Matrix3::zeros();
        for i in 0..3 {
            let mut step = a;
            step[i] += SOLVE_DIFFERENCE;
            jacobian.set_column(i, &((residual(&step) - r) / SOLVE_DIFFERENCE));
        }
        let Some(inverse) = jacobian.try_inverse() else {
            break;
        };
        a -= inverse * r;
        r = residual(&a);
    }
    if r.norm() < SOLVE_TOLERANCE {
        Ok(a)
    } else {
        Err(SyntheticError::NotConverged {
            deflection: spec.deflection,
            residual: r.norm(),
        })
    }
}

/// Angle and position at σ = `half_length` without keeping a table.
fn advance_whole<C: Fn(f64) -> f64>(curvature: &C, half_length: f64) -> (f64, Vector2<f64>) {
    let steps = (half_length / NEUTRAL_STEP_MM).ceil() as usize;
    let mut state = (0.0, Vector2::zeros());
    for j in 0..steps {
        let s = j as f64 * NEUTRAL_STEP_MM;
        state = advance(curvature, s, state, NEUTRAL_STEP_MM.min(half_length - s));
    }
    state
}

/// Angle and position `h` further on from `(angle, position)` at σ = `s`.
fn advance<C: Fn(f64) -> f64>(
    curvature: &C,
    s: f64,
    (angle, position): (f64, Vector2<f64>),
    h: f64,
) -> (f64, Vector2<f64>) {
    let angle_at = |u: f64| {
        angle
            + GL_NODES
                .iter()
                .zip(GL_WEIGHTS)
                .map(|(x, w)| w * curvature(s + u * x))
                .sum::<f64>()
                * u
    };
    let mut step = Vector2::zeros();
    for (x, w) in GL_NODES.iter().zip(GL_WEIGHTS) {
        let a = angle_at(h * x);
        step += Vector2::new(a.cos(), a.sin()) * w;
    }
    (angle_at(h), position + step * h)
}

/// A curve as sampled by hand from a picture: points every `step` mm along it, each off by
/// isotropic Gaussian noise of `sigma` mm (the paper's hand sampling was good to 0.7 mm).
pub fn hand_sampled(curve: &Curve2, step: f64, sigma: f64, seed: u64) -> Curve2 {
    let points: Vec<Vector2<f64>> = curve.points.iter().map(|p| p.coords).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma.max(0.0)).expect("a non-negative sigma");
    Curve2::new(
        super::extract::resample_open(&points, step)
            .into_iter()
            .map(|p| {
                let jitter = if sigma > 0.0 {
                    Vector2::new(noise.sample(&mut rng), noise.sample(&mut rng))
                } else {
                    Vector2::zeros()
                };
                Point2::from(p + jitter)
            })
            .collect(),
    )
}

/// How a painted section is pictured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScanLook {
    pub dpi: f64,
    /// Grey of the background and of the paint, in [0, 1].
    pub background: f32,
    pub paint: f32,
    /// Gaussian blur of the scanner's optics (pixels; 0: none).
    pub blur_px: f64,
    /// Gaussian noise (grey levels, in [0, 1] units; 0: none).
    pub noise: f64,
    pub seed: u64,
}

/// A section moved into a picture, and the picture.
#[derive(Clone, Debug, PartialEq)]
pub struct ScannedSection {
    /// The section as placed on the scanner bed (mm, picture coordinates as in
    /// [`render_painted_section`]): the truth to compare extracted curves with.
    pub placed: SectionCurves,
    pub image: GreyImage,
}

/// Lays a section on the scanner bed `margin` mm from the picture's edges and scans it.
pub fn scan_section(section: &SectionCurves, look: &ScanLook, margin: f64) -> ScannedSection {
    let all = || section.inner.points.iter().chain(&section.outer.points);
    let (x0, y0) = all().fold((f64::MAX, f64::MAX), |(x, y), p| (x.min(p.x), y.min(p.y)));
    let (x1, y1) = all().fold((f64::MIN, f64::MIN), |(x, y), p| (x.max(p.x), y.max(p.y)));
    let shift = Vector2::new(margin - x0, margin - y0);
    let moved = |c: &Curve2| Curve2::new(c.points.iter().map(|p| p + shift).collect());
    let placed = SectionCurves {
        inner: moved(&section.inner),
        outer: moved(&section.outer),
        origin: section.origin + shift,
    };
    let px_per_mm = look.dpi / 25.4;
    let width = ((x1 - x0 + 2.0 * margin) * px_per_mm).ceil() as usize;
    let height = ((y1 - y0 + 2.0 * margin) * px_per_mm).ceil() as usize;
    let image = render_painted_section(&placed.inner, &placed.outer, width, height, look);
    ScannedSection { placed, image }
}

impl ScanLook {
    /// A flat-bed scan at `dpi`: dark grey background (0.1), light paint (0.9), optics blur
    /// of 0.8 pixel and 2 % grey noise.
    pub fn flatbed(dpi: f64, seed: u64) -> ScanLook {
        ScanLook {
            dpi,
            background: 0.1,
            paint: 0.9,
            blur_px: 0.8,
            noise: 0.02,
            seed,
        }
    }
}

/// Sub-scanlines per pixel row in the coverage rasteriser: coverage is exact along a row and
/// resolved to 1/16 pixel across rows.
const SUBSCANLINES: usize = 16;

/// Renders the painted section closed by the two bead faces (the outer curve, then the inner
/// backwards) as a scanner sees it, anti-aliased by exact area coverage. Image coordinates
/// follow `section extract`: x_mm = column × 25.4/dpi, y_mm = (height − row) × 25.4/dpi, with
/// pixel centres at half-integers, so curves must lie in [0, width] × [0, height] pixels.
pub fn render_painted_section(
    inner: &Curve2,
    outer: &Curve2,
    width: usize,
    height: usize,
    look: &ScanLook,
) -> GreyImage {
    let px_per_mm = look.dpi / 25.4;
    let to_px = |p: &Point2<f64>| Vector2::new(p.x * px_per_mm, height as f64 - p.y * px_per_mm);
    let polygon: Vec<Vector2<f64>> = outer
        .points
        .iter()
        .chain(inner.points.iter().rev())
        .map(to_px)
        .collect();
    let mut grey = GreyImage {
        width,
        height,
        pixels: coverage(&polygon, width, height)
            .into_iter()
            .map(|c| c as f32)
            .collect(),
    };
    if look.blur_px > 0.0 {
        grey = gaussian_blur(&grey, look.blur_px);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(look.seed);
    let noise = Normal::new(0.0, look.noise.max(0.0)).expect("a non-negative sigma");
    let pixels = grey
        .pixels
        .iter()
        .map(|&c| {
            let v = look.background as f64 + (look.paint - look.background) as f64 * c as f64;
            let v = if look.noise > 0.0 {
                v + noise.sample(&mut rng)
            } else {
                v
            };
            v.clamp(0.0, 1.0) as f32
        })
        .collect();
    GreyImage {
        width,
        height,
        pixels,
    }
}

/// Fraction of each pixel inside the polygon (even–odd rule).
fn coverage(polygon: &[Vector2<f64>], width: usize, height: usize) -> Vec<f64> {
    let mut cover = vec![0.0; width * height];
    let n = polygon.len();
    // Edges listed under every row they touch.
    let mut rows: Vec<Vec<usize>> = vec![Vec::new(); height];
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        let (lo, hi) = (a.y.min(b.y), a.y.max(b.y));
        let first = lo.floor().max(0.0) as usize;
        let last = (hi.floor().max(0.0) as usize).min(height.saturating_sub(1));
        if hi < 0.0 || lo >= height as f64 {
            continue;
        }
        for row in rows.iter_mut().take(last + 1).skip(first) {
            row.push(i);
        }
    }
    let weight = 1.0 / SUBSCANLINES as f64;
    let mut crossings = Vec::new();
    for (y, edges) in rows.iter().enumerate() {
        let line = &mut cover[y * width..(y + 1) * width];
        for k in 0..SUBSCANLINES {
            let yy = y as f64 + (k as f64 + 0.5) * weight;
            crossings.clear();
            for &i in edges {
                let (a, b) = (polygon[i], polygon[(i + 1) % n]);
                if (a.y <= yy) != (b.y <= yy) {
                    crossings.push(a.x + (yy - a.y) / (b.y - a.y) * (b.x - a.x));
                }
            }
            crossings.sort_by(f64::total_cmp);
            for span in crossings.chunks_exact(2) {
                add_span(line, span[0], span[1], weight);
            }
        }
    }
    cover
}

/// Adds `weight` × the covered fraction of each pixel of a row for the span [x0, x1].
fn add_span(line: &mut [f64], x0: f64, x1: f64, weight: f64) {
    let w = line.len() as f64;
    let (x0, x1) = (x0.clamp(0.0, w), x1.clamp(0.0, w));
    if x1 <= x0 {
        return;
    }
    let (i0, i1) = (x0.floor() as usize, x1.floor() as usize);
    if i0 == i1 {
        line[i0.min(line.len() - 1)] += weight * (x1 - x0);
        return;
    }
    line[i0] += weight * (i0 as f64 + 1.0 - x0);
    for v in &mut line[i0 + 1..i1] {
        *v += weight;
    }
    if i1 < line.len() {
        line[i1] += weight * (x1 - i1 as f64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_points_are_on_their_circles() {
        let ring = ring(100.0, 12.0, 1.5, 0.02);
        for p in &ring.inner.points {
            assert!((p.coords.norm() - 100.0).abs() < 1e-9);
        }
        assert!(ring.outer.len() > 10_000);
        assert_eq!(ring.origin, Point2::new(0.0, -100.0));
    }

    #[test]
    fn pressed_section_keeps_its_neutral_line_and_beads() {
        let spec = MeridianSpec::suv(20.0);
        let sampling = Sampling {
            inner_step: 0.5,
            outer_step: 0.5,
        };
        let pair =
            meridian_pair(&spec, sampling, (Rotation2::identity(), Vector2::zeros())).unwrap();
        let (r, d) = (&pair.reference, &pair.deformed);
        // Beads in place: the ends of the inner curves coincide up to the tangent change (none).
        let (r0, d0) = (r.inner.points[0], d.inner.points[0]);
        assert!((r0 - d0).norm() < 1e-6, "{r0} {d0}");
        // The crown rose by the deflection.
        assert!((d.origin.y - r.origin.y - 20.0).abs() < 1e-6);
        // The inner liner stretched where the crown flattened (neutral line outside it) and the
        // whole inner length changed by far less than the local stretch.
        let total = |c: &Curve2| c.polyline_length();
        let change = (total(&d.inner) - total(&r.inner)) / total(&r.inner);
        assert!(change.abs() < 1e-3, "total change {change}");
        // The crown is flat: lug tops in the contact lie on one line.
        let tops: Vec<_> = d
            .outer
            .points
            .iter()
            .filter(|p| p.x.abs() < 40.0 && p.y < d.origin.y - 21.0)
            .collect();
        assert!(tops.len() > 10);
        let (lo, hi) = tops
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p.y), h.max(p.y))
            });
        assert!(hi - lo < 1e-6, "flat lug tops {lo} {hi}");
    }

    #[test]
    fn coverage_of_a_square_is_its_area() {
        let square = [
            Vector2::new(2.25, 3.5),
            Vector2::new(7.75, 3.5),
            Vector2::new(7.75, 8.0),
            Vector2::new(2.25, 8.0),
        ];
        let cover = coverage(&square, 12, 12);
        let area: f64 = cover.iter().sum();
        assert!((area - 5.5 * 4.5).abs() < 1e-9, "{area}");
        assert!((cover[3 * 12 + 2] - 0.75 * 0.5).abs() < 1e-9);
    }
}
