//! The scan's noise taken out of the baked map.
//!
//! A photogrammetry scan of the outer tread carries noise of 0.1–0.3 mm on every vertex, and
//! each ray hit of the bake reads it (about 0.6 of the scan's σ: a hit interpolates three
//! vertices). On the lug tops that noise is all of the estimate's roughness: on the synthetic
//! agri plates with the default 0.2 mm scan noise the estimate's top faces are rough by
//! σ 0.11 mm, against 0.002 mm from a noise-free scan. Contact can then tell a lug's top face
//! from its rounded edge only to within √(2·r·2σ) ≈ 1.2 mm (r = 3 mm), and that fringe is
//! 10–15 % of the contact area.
//!
//! The tread is smooth between its edges (faces, fillets, walls), so every measured node is
//! replaced by a robust local quadratic fit over the measured nodes within a radius:
//! quadratic, so that a fillet or the crown's curvature is not flattened; Tukey-weighted on
//! the residuals in units of the map's own noise, so that nodes beyond a wall or an edge,
//! which one quadratic cannot follow, drop out of the fit; and never moved by more than the
//! noise explains, so that where the fit fails (a sharp edge, a steep wall) a node keeps its
//! measured value. The noise is estimated from the map itself (the median residual of plain
//! fits at the node they are centred on), so a clean scan is left as it is.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{SMatrix, SVector};
use rayon::prelude::*;

/// Radius of the local plane fits (mm): small against a lug's top face (20–40 mm), large
/// enough to hold 29 nodes of 1 mm.
pub const DENOISE_RADIUS_MM: f64 = 3.0;
/// Radius of the local quadratic fits, as a share of the plane fits' radius: where the tread
/// curves (the test lug's 3 mm fillet starting off its flat face), a quadratic over 3 mm
/// moved the fillet's first mm by −0.05 mm on average; over 2 mm, with the plane over 3 mm on
/// the face, by −0.02 mm.
const QUADRATIC_SHARE: f64 = 2.0 / 3.0;
/// Tukey's biweight constant (95 % efficiency for Gaussian noise), in units of σ.
const TUKEY_C: f64 = 4.685;
/// Reweighting rounds of each fit.
const IRLS_ROUNDS: usize = 4;
/// Neighbours further from the node's own value than this many σ do not start in its fit:
/// the other side of a wall or an edge, not noise.
const START_SIGMAS: f64 = 8.0;
/// Largest change of a node where the tread curves, in σ: a quadratic that would move it
/// further is following something other than the noise (an edge it cannot take), and the
/// node keeps its value (changes up to one σ less are taken whole, linearly between).
const MAX_CHANGE_SIGMAS: f64 = 3.0;
/// Total weight (nodes) from which a fit is fully trusted: six coefficients need a margin.
const FULL_FIT_WEIGHT: f64 = 12.0;
/// Below this noise (mm) the map is left as it is: a clean scan, nothing to take out.
const MIN_NOISE_MM: f64 = 0.005;
/// The noise is estimated at every this many nodes along u and along v …
const NOISE_STRIDE: usize = 3;
/// … as this quantile of the fits' residual RMS (a quarter of the map's windows must lie
/// on smooth tread) …
const NOISE_QUANTILE: f64 = 0.25;
/// … which is this many standard deviations of a normal.
const NOISE_QUANTILE_Z: f64 = -0.674_5;
/// Least share of a window measured for its fit to count in the noise estimate.
const NOISE_MIN_WINDOW_SHARE: f64 = 0.75;
/// Quantile of the scattered points' window counts taken as a smooth window's count. With
/// the median, the windows kept on a passenger tyre's reference (4 mm lateral grooves,
/// sipes; median count 48 against 17 on its faces and sidewalls) nearly all held a wall, and
/// its 0.2 mm scan noise read 0.56 mm; the suv's 0.26, the agri's 0.23. With this quantile
/// all three read 0.21.
const SMOOTH_WINDOW_COUNT_QUANTILE: f64 = 0.25;
/// Share of the usual chart area from which a scattered point's fits weight its neighbours by
/// theirs (see [`denoise_scattered`]); below it the point is on a wall. On the suites' plate:20
/// shells, 0.5 and 0.75 gave the same RMS and contact areas (0.95 the same RMS and 0.8 % less
/// suv contact); weighting the walls' own fits too made them worse (suv plate:20, estimate
/// vertices nearest a truth wall: 0.317 → 0.321 mm RMS).
const FLAT_SHARE: f64 = 0.5;
/// Coefficients of a quadratic in two variables.
const QUADRATIC_TERMS: usize = 6;
/// The plane-against-quadratic statistic (χ² with 3 degrees of freedom on flat tread) up to
/// which a node takes the plane (its 95 % point), and from which the quadratic (99.9 %).
const PLANE_SURE: f64 = 7.81;
const CURVED_SURE: f64 = 16.27;

type Matrix6 = SMatrix<f64, 6, 6>;
type Vector6 = SVector<f64, 6>;

/// What denoising did to a map.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DenoiseSummary {
    /// The map's noise before (1σ, mm), from the residuals of plain local fits.
    pub noise_mm: f64,
    /// Radius of the local fits (mm).
    pub radius_mm: f64,
    /// Measured nodes given the fitted value, of those the ones on flat tread (a plane's
    /// value), and the nodes that kept their own.
    pub smoothed: usize,
    pub planar: usize,
    pub kept: usize,
    /// RMS of the changes (mm).
    pub rms_change_mm: f64,
}

impl DenoiseSummary {
    /// A clean scan's: nothing changed of `values` values.
    fn clean(noise_mm: f64, radius_mm: f64, values: usize) -> DenoiseSummary {
        DenoiseSummary {
            noise_mm,
            radius_mm,
            smoothed: 0,
            planar: 0,
            kept: values,
            rms_change_mm: 0.0,
        }
    }
}

impl std::fmt::Display for DenoiseSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.smoothed == 0 {
            return write!(
                f,
                "scan noise {:.3} mm: clean, nothing taken out",
                self.noise_mm
            );
        }
        write!(
            f,
            "scan noise {:.3} mm taken out (fits over {} mm): {} values smoothed, {} of them on \
             flat tread (RMS change {:.3} mm); {} at edges and walls kept as measured",
            self.noise_mm,
            self.radius_mm,
            self.smoothed,
            self.planar,
            self.rms_change_mm,
            self.kept
        )
    }
}

/// A node grid to denoise: `values` row-major, `n_v` rows of `n_u` (u periodic), spacings
/// in mm; only `measured` nodes are read or changed.
pub struct NodeField<'a> {
    pub values: &'a mut [f64],
    pub measured: &'a [bool],
    pub n_u: usize,
    pub n_v: usize,
    pub du: f64,
    pub dv: f64,
}

/// One neighbour offset of the fit window: grid steps and its quadratic design row (in units
/// of the radius, for conditioning).
#[derive(Clone, Copy, Debug)]
struct Offset {
    di: i64,
    dj: i64,
    row: Vector6,
    /// Inside the quadratic fits' radius.
    narrow: bool,
}

fn design_row(x: f64, y: f64) -> Vector6 {
    Vector6::new(1.0, x, y, x * x, x * y, y * y)
}

fn tukey(r: f64, c: f64) -> f64 {
    let t = r / c;
    if t.abs() >= 1.0 {
        0.0
    } else {
        let s = 1.0 - t * t;
        s * s
    }
}

/// The window's offsets (the centre included); `narrow` marks those within `narrow_radius`.
fn window(du: f64, dv: f64, radius: f64, narrow_radius: f64) -> Vec<Offset> {
    let (ri, rj) = ((radius / du).floor() as i64, (radius / dv).floor() as i64);
    let mut offsets = Vec::new();
    for dj in -rj..=rj {
        for di in -ri..=ri {
            let (x, y) = (di as f64 * du, dj as f64 * dv);
            if x * x + y * y <= radius * radius * (1.0 + 1e-9) {
                offsets.push(Offset {
                    di,
                    dj,
                    row: design_row(x / radius, y / radius),
                    narrow: x * x + y * y <= narrow_radius * narrow_radius * (1.0 + 1e-9),
                });
            }
        }
    }
    offsets
}

/// The weighted least squares quadratic through `samples` (design row, value, weight): its
/// level (constant coefficient), coefficients and how far its total weight can be trusted;
/// `None` when it is not determined.
fn weighted_level(samples: &[Sample]) -> Option<(f64, Vector6, f64)> {
    let mut normal = Matrix6::zeros();
    let mut rhs = Vector6::zeros();
    let mut total = 0.0;
    for (row, z, w, _) in samples {
        if *w > 0.0 {
            normal.syger(*w, row, row, 1.0);
            rhs.axpy(w * z, row, 1.0);
            total += w;
        }
    }
    if total <= QUADRATIC_TERMS as f64 {
        return None;
    }
    let coefficients = normal.cholesky()?.solve(&rhs);
    Some((coefficients[0], coefficients, fit_confidence(total)))
}

/// Trust in a fit of total weight `total`: none at six (as many as its coefficients), full
/// from [`FULL_FIT_WEIGHT`], smoothly between, so that a node's value does not jump when a
/// neighbour's weight crosses a threshold.
fn fit_confidence(total: f64) -> f64 {
    let none = QUADRATIC_TERMS as f64;
    smoothstep((total - none) / (FULL_FIT_WEIGHT - none))
}

/// `3x² − 2x³` on [0, 1], clamped.
fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The weighted plane through `samples` (weights as they are): its level, and how much worse
/// than `quadratic` it fits — the drop of the weighted residual sum of squares from plane to
/// quadratic in σ², χ² with 3 degrees of freedom where the surface is planar.
fn plane_against_quadratic(
    samples: &[Sample],
    quadratic: &Vector6,
    sigma: f64,
) -> Option<(f64, f64)> {
    let mut normal = nalgebra::Matrix3::<f64>::zeros();
    let mut rhs = nalgebra::Vector3::<f64>::zeros();
    for (row, z, w, _) in samples {
        let r3 = row.fixed_rows::<3>(0);
        normal.syger(*w, &r3, &r3, 1.0);
        rhs.axpy(w * z, &r3, 1.0);
    }
    let plane = normal.cholesky()?.solve(&rhs);
    let (mut rss_plane, mut rss_quadratic) = (0.0, 0.0);
    for (row, z, w, _) in samples {
        rss_plane += w * (z - row.fixed_rows::<3>(0).dot(&plane)).powi(2);
        rss_quadratic += w * (z - row.dot(quadratic)).powi(2);
    }
    Some((plane[0], (rss_plane - rss_quadratic) / (sigma * sigma)))
}

/// Share of the plane's level in a node's new value, from the plane-against-quadratic
/// statistic: all of it up to [`PLANE_SURE`], none from [`CURVED_SURE`], smoothly between.
/// Smoothly, so that the value does not jump with a tiny change of the data (the same scan in
/// another frame moved nodes by 0.03 mm with a hard test).
fn plane_share(statistic: f64) -> f64 {
    smoothstep((CURVED_SURE - statistic) / (CURVED_SURE - PLANE_SURE))
}

/// Share of a quadratic's change that is taken: all of it up to `MAX_CHANGE_SIGMAS − 1` σ,
/// none from `MAX_CHANGE_SIGMAS` σ, linearly between (continuous for the same reason).
fn change_share(change: f64, sigma: f64) -> f64 {
    (MAX_CHANGE_SIGMAS - change.abs() / sigma).clamp(0.0, 1.0)
}

/// How a node's new value came about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NodeFit {
    /// Mostly a plane's level: flat tread.
    Planar,
    /// Mostly a quadratic's: curved tread.
    Curved,
    /// Unchanged.
    Kept,
}

/// A measured neighbour in a fit: design row, value relative to the node's own, whether it
/// is inside the quadratic fits' radius, and the share of the chart it stands for (1 on a
/// grid; see [`denoise_scattered`]).
#[derive(Clone, Copy, Debug)]
struct Neighbour {
    row: Vector6,
    value: f64,
    narrow: bool,
    weight: f64,
}

/// Fit sample: design row, value, working weight, and the sample's own weight (its share of
/// the chart) that the working weight is a part of.
type Sample = (Vector6, f64, f64, f64);

/// Robust quadratic through `samples` (weights overwritten): a start without the values
/// beyond [`START_SIGMAS`] of the node's own, then Tukey reweighting on the residuals.
fn robust_quadratic(samples: &mut [Sample], sigma: f64) -> Option<(f64, Vector6, f64)> {
    for s in samples.iter_mut() {
        s.2 = s.3 * tukey(s.1, START_SIGMAS * sigma);
    }
    let mut fit = weighted_level(samples)?;
    for _ in 0..IRLS_ROUNDS {
        for s in samples.iter_mut() {
            s.2 = s.3 * tukey(s.1 - s.0.dot(&fit.1), TUKEY_C * sigma);
        }
        fit = weighted_level(samples)?;
    }
    Some(fit)
}

impl NodeField<'_> {
    /// Measured neighbours of node (i, j) in `offsets`: design row and value relative to the
    /// node's own.
    fn neighbours(&self, i: usize, j: usize, offsets: &[Offset], out: &mut Vec<Neighbour>) {
        out.clear();
        let centre = self.values[j * self.n_u + i];
        for o in offsets {
            let jj = j as i64 + o.dj;
            if jj < 0 || jj >= self.n_v as i64 {
                continue;
            }
            let ii = (i as i64 + o.di).rem_euclid(self.n_u as i64) as usize;
            let k = jj as usize * self.n_u + ii;
            if self.measured[k] && self.values[k].is_finite() {
                out.push(Neighbour {
                    row: o.row,
                    value: self.values[k] - centre,
                    narrow: o.narrow,
                    weight: 1.0,
                });
            }
        }
    }
}

/// The map's noise (1σ, mm), from plain quadratic fits over whole windows of `offsets` at
/// every [`NOISE_STRIDE`]-th node each way (windows at least [`NOISE_MIN_WINDOW_SHARE`]
/// measured; see [`noise_of_spreads`]). `None` without such a window.
fn estimate_noise(field: &NodeField, offsets: &[Offset]) -> Option<f64> {
    let spreads: Vec<f64> = (0..field.n_v)
        .into_par_iter()
        .step_by(NOISE_STRIDE)
        .flat_map_iter(|j| {
            let mut near = Vec::with_capacity(offsets.len());
            let mut found = Vec::new();
            for i in (0..field.n_u).step_by(NOISE_STRIDE) {
                let k = j * field.n_u + i;
                if !field.measured[k] || !field.values[k].is_finite() {
                    continue;
                }
                field.neighbours(i, j, offsets, &mut near);
                if (near.len() as f64) >= NOISE_MIN_WINDOW_SHARE * offsets.len() as f64 {
                    found.extend(window_spread(&near));
                }
            }
            found
        })
        .collect();
    noise_of_spreads(spreads)
}

/// A plain quadratic's residual RMS over one window (`RSS / (N − 6)`), scaled so that its
/// [`NOISE_QUANTILE`] quantile over many windows of noise σ is σ.
fn window_spread(near: &[Neighbour]) -> Option<f64> {
    let samples: Vec<Sample> = near.iter().map(|n| (n.row, n.value, 1.0, 1.0)).collect();
    let (_, quadratic, _) = weighted_level(&samples)?;
    let rss: f64 = samples
        .iter()
        .map(|(row, z, _, _)| (z - row.dot(&quadratic)).powi(2))
        .sum();
    let dof = (samples.len() - QUADRATIC_TERMS) as f64;
    Some((rss / dof).sqrt() / chi_quantile_share(dof, NOISE_QUANTILE_Z))
}

/// The noise from the windows' spreads: their [`NOISE_QUANTILE`] quantile. All of a window's
/// residuals count, not only the centre's: a scan's noise is correlated over about a mesh
/// edge, and the centre's residual alone would see only its finest part (0.07 mm of 0.14 on
/// the synthetic agri map). The low quantile keeps the windows that cross an edge or a wall,
/// which a quadratic cannot follow, out of it.
fn noise_of_spreads(mut spreads: Vec<f64>) -> Option<f64> {
    if spreads.is_empty() {
        return None;
    }
    let at = ((NOISE_QUANTILE * spreads.len() as f64) as usize).min(spreads.len() - 1);
    spreads.select_nth_unstable_by(at, f64::total_cmp);
    Some(spreads[at])
}

/// Buffers of one worker's fits.
#[derive(Default)]
struct FitScratch {
    near: Vec<Neighbour>,
    wide: Vec<Sample>,
    narrow: Vec<Sample>,
}

/// The change of one node's value from its neighbours `near` (relative values, see the
/// module docs), and how it came about.
fn refit(near: &[Neighbour], sigma: f64, scratch: &mut FitScratch) -> (f64, NodeFit) {
    let FitScratch { wide, narrow, .. } = scratch;
    wide.clear();
    wide.extend(near.iter().map(|n| (n.row, n.value, n.weight, n.weight)));
    let Some((wide_level, quadratic, trust)) = robust_quadratic(wide, sigma) else {
        return (0.0, NodeFit::Kept);
    };
    // Where the tread is flat (a lug's top face, a groove floor), a plane has half the
    // quadratic's noise; it is taken unless the curvature is real, and then the node's own
    // value is noise however far off it lies.
    let (plane, statistic) =
        plane_against_quadratic(wide, &quadratic, sigma).unwrap_or((0.0, f64::INFINITY));
    let share = plane_share(statistic);
    // Where it curves, the quadratic over the narrower window follows it closer, as far as
    // the noise explains.
    let curved = if share < 1.0 {
        narrow.clear();
        narrow.extend(
            near.iter()
                .filter(|n| n.narrow)
                .map(|n| (n.row, n.value, n.weight, n.weight)),
        );
        let level = robust_quadratic(narrow, sigma)
            .map_or(wide_level, |(level, _, narrow_trust)| {
                narrow_trust * level + (1.0 - narrow_trust) * wide_level
            });
        level * change_share(level, sigma)
    } else {
        0.0
    };
    // Relative to the node's own value: the levels are changes.
    let change = trust * (share * plane + (1.0 - share) * curved);
    let fit = if share >= 0.5 {
        NodeFit::Planar
    } else if change != 0.0 {
        NodeFit::Curved
    } else {
        NodeFit::Kept
    };
    (change, fit)
}

/// Applies per-value `changes` and sums them up.
fn apply_changes(
    values: &mut [f64],
    changes: impl Iterator<Item = (usize, (f64, NodeFit))>,
    measured: usize,
    noise_mm: f64,
    radius_mm: f64,
) -> DenoiseSummary {
    let (mut planar, mut curved, mut sum_sq) = (0usize, 0usize, 0.0);
    for (k, (delta, fit)) in changes {
        match fit {
            NodeFit::Planar => planar += 1,
            NodeFit::Curved => curved += 1,
            NodeFit::Kept => continue,
        }
        values[k] += delta;
        sum_sq += delta * delta;
    }
    let smoothed = planar + curved;
    DenoiseSummary {
        noise_mm,
        radius_mm,
        smoothed,
        planar,
        kept: measured - smoothed,
        rms_change_mm: if smoothed > 0 {
            (sum_sq / smoothed as f64).sqrt()
        } else {
            0.0
        },
    }
}

/// `√(χ²_ν(q) / ν)`: the q-quantile of a residual RMS with ν degrees of freedom in units of
/// σ (Wilson–Hilferty; `z` the standard normal's q-quantile).
fn chi_quantile_share(dof: f64, z: f64) -> f64 {
    let a = 2.0 / (9.0 * dof);
    (1.0 - a + z * a.sqrt()).powi(3).sqrt()
}

/// Takes the scan's noise out of the measured nodes of `field` (see the module docs), with
/// fits of `radius_mm`. `None` when no node has enough measured neighbours to tell the noise
/// from.
pub fn denoise_map(field: &mut NodeField, radius_mm: f64) -> Option<DenoiseSummary> {
    let offsets = window(field.du, field.dv, radius_mm, QUADRATIC_SHARE * radius_mm);
    let sigma = estimate_noise(field, &offsets)?;
    let measured_count = field
        .measured
        .iter()
        .zip(field.values.iter())
        .filter(|(m, v)| **m && v.is_finite())
        .count();
    if sigma < MIN_NOISE_MM {
        return Some(DenoiseSummary::clean(sigma, radius_mm, measured_count));
    }
    let reader: &NodeField = field;
    let changes: Vec<Vec<(f64, NodeFit)>> = (0..reader.n_v)
        .into_par_iter()
        .map_init(FitScratch::default, |scratch, j| {
            (0..reader.n_u)
                .map(|i| {
                    let k = j * reader.n_u + i;
                    if !reader.measured[k] || !reader.values[k].is_finite() {
                        return (0.0, NodeFit::Kept);
                    }
                    let mut near = std::mem::take(&mut scratch.near);
                    reader.neighbours(i, j, &offsets, &mut near);
                    let change = refit(&near, sigma, scratch);
                    scratch.near = near;
                    change
                })
                .collect()
        })
        .collect();
    Some(apply_changes(
        field.values,
        changes.into_iter().flatten().enumerate(),
        measured_count,
        sigma,
        radius_mm,
    ))
}

/// Takes the scan's noise out of scattered `values` at chart positions `positions` (mm; the
/// reference outer mesh's heights in shell coordinates, say), as [`denoise_map`] does for the
/// node grid, with fits of `radius_mm`. With `period_x` the first coordinate wraps (the chart's
/// u around the tyre), so a point by the seam is fitted with its neighbours across it. `None`
/// with too few points to tell the noise from.
///
/// `chart_areas`, one per value, is the share of the chart each point stands for (a third of
/// its mesh triangles' areas in the chart, say), and weights its fits. A mesh of a 3D surface
/// is not a height field: down a steep wall its vertices crowd into a strip of the chart a
/// fraction of a mm wide, and unweighted they outnumbered the top face in every window by an
/// edge, so the fits bent the face down there (suv reference, 0.2 mm scan noise: the top
/// within 2 mm of an edge 0.12 mm low on average). A point on the wall itself is still fitted
/// with every neighbour counting one (see [`FLAT_SHARE`]), and a point off the walls leaves
/// the walls' points out of its fits ([`face_weight`]). Without areas every point counts as
/// one.
pub fn denoise_scattered(
    positions: &[[f64; 2]],
    values: &mut [f64],
    chart_areas: Option<&[f64]>,
    radius_mm: f64,
    period_x: Option<f64>,
) -> Option<DenoiseSummary> {
    let usable: Vec<usize> = (0..values.len())
        .filter(|&k| values[k].is_finite() && positions[k].iter().all(|c| c.is_finite()))
        .collect();
    let weight_of = sample_weights(chart_areas, &usable, values.len());
    // The tree holds every usable point and, with a period, the images across the seam of
    // those within a radius of it; `owner` names the point each entry stands for.
    let period_x = period_x.filter(|p| p.is_finite() && *p > 2.0 * radius_mm);
    let wrapped = |k: usize| {
        let [x, y] = positions[k];
        [period_x.map_or(x, |p| x.rem_euclid(p)), y]
    };
    let mut entries: Vec<[f64; 2]> = usable.iter().map(|&k| wrapped(k)).collect();
    let mut owner = usable.clone();
    if let Some(period) = period_x {
        for &k in &usable {
            let [x, y] = wrapped(k);
            if x < radius_mm {
                entries.push([x + period, y]);
                owner.push(k);
            }
            if x > period - radius_mm {
                entries.push([x - period, y]);
                owner.push(k);
            }
        }
    }
    let tree: ImmutableKdTree<f64, 2> = ImmutableKdTree::new_from_slice(&entries).ok()?;
    let narrow_radius = QUADRATIC_SHARE * radius_mm;
    let reader: &[f64] = values;
    let neighbours = |k: usize, out: &mut Vec<Neighbour>| {
        out.clear();
        let [x, y] = wrapped(k);
        // A point standing for little of the chart lies on a wall, where its neighbours in the
        // chart are the wall's own crowded points: those count one each, as without areas.
        let by_area = weight_of[k] >= FLAT_SHARE;
        let found = tree
            .query(&[x, y])
            .within::<SquaredEuclidean<f64>>(radius_mm * radius_mm)
            .unsorted()
            .execute();
        out.extend(found.iter().map(|n| {
            let [ox, oy] = entries[n.item as usize];
            let (dx, dy) = (ox - x, oy - y);
            let other = owner[n.item as usize];
            Neighbour {
                row: design_row(dx / radius_mm, dy / radius_mm),
                value: reader[other] - reader[k],
                narrow: dx * dx + dy * dy <= narrow_radius * narrow_radius,
                weight: if by_area {
                    face_weight(weight_of[other])
                } else {
                    1.0
                },
            }
        }));
    };
    // The noise from windows as full as those on smooth surface: walls, steep in the chart,
    // crowd points into a window, and a window with many of them is no measure of the noise.
    // On a tread of small blocks most windows hold a wall, so the count of a smooth one is a
    // low quantile of the counts, not their median (see [`SMOOTH_WINDOW_COUNT_QUANTILE`]).
    let sampled: Vec<(usize, Option<f64>)> = usable
        .par_iter()
        .step_by(NOISE_STRIDE * NOISE_STRIDE)
        .map_init(Vec::new, |near, &k| {
            neighbours(k, near);
            (near.len(), window_spread(near))
        })
        .collect();
    let mut counts: Vec<usize> = sampled.iter().map(|s| s.0).collect();
    if counts.is_empty() {
        return None;
    }
    let at = ((SMOOTH_WINDOW_COUNT_QUANTILE * counts.len() as f64) as usize).min(counts.len() - 1);
    let typical = *counts.select_nth_unstable(at).1 as f64;
    let spreads: Vec<f64> = sampled
        .iter()
        .filter(|(count, _)| {
            let count = *count as f64;
            count >= NOISE_MIN_WINDOW_SHARE * typical && count <= typical / NOISE_MIN_WINDOW_SHARE
        })
        .filter_map(|s| s.1)
        .collect();
    let sigma = noise_of_spreads(spreads)?;
    if sigma < MIN_NOISE_MM {
        return Some(DenoiseSummary::clean(sigma, radius_mm, usable.len()));
    }
    let changes: Vec<(usize, (f64, NodeFit))> = usable
        .par_iter()
        .map_init(FitScratch::default, |scratch, &k| {
            let mut near = std::mem::take(&mut scratch.near);
            neighbours(k, &mut near);
            let change = refit(&near, sigma, scratch);
            scratch.near = near;
            (k, change)
        })
        .collect();
    Some(apply_changes(
        values,
        changes.into_iter(),
        usable.len(),
        sigma,
        radius_mm,
    ))
}

/// A neighbour's weight in the fit of a point off the walls (see [`FLAT_SHARE`]): its own,
/// and none when it lies on a wall. A drafted wall's points crowd into the chart under a
/// face's last mm, each standing for a share of it, and weighted by that share they still
/// pulled the face's edge down: in the test of a drafted wall by 0.07–0.08 mm (0.02–0.04
/// without them), on the suv's reference (0.2 mm scan noise) by 0.095 mm within 2 mm of an
/// edge (0.069 without them; the rest is still unexplained, BENCHMARKS stop 36).
fn face_weight(weight: f64) -> f64 {
    if weight >= FLAT_SHARE { weight } else { 0.0 }
}

/// Each point's fit weight: its chart area over the median of the usable points', at most one
/// (so that a point of the mesh's usual spacing weighs one, as a grid node does, a fit's trust
/// still counts nodes, and a point standing alone for more of the chart does not outweigh the
/// rest with its own noise), or one for all without areas. A point without a finite, positive
/// area weighs nothing.
fn sample_weights(chart_areas: Option<&[f64]>, usable: &[usize], n: usize) -> Vec<f64> {
    let Some(areas) = chart_areas else {
        return vec![1.0; n];
    };
    assert_eq!(areas.len(), n, "one chart area per value");
    let mut positive: Vec<f64> = usable
        .iter()
        .map(|&k| areas[k])
        .filter(|a| a.is_finite() && *a > 0.0)
        .collect();
    if positive.is_empty() {
        return vec![1.0; n];
    }
    let mid = positive.len() / 2;
    let median = *positive.select_nth_unstable_by(mid, f64::total_cmp).1;
    areas
        .iter()
        .map(|&a| {
            if a.is_finite() && a > 0.0 {
                (a / median).min(1.0)
            } else {
                0.0
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// A lug across the grid: flat top 40 mm thick over |x| ≤ 10 mm, rounded into the wall
    /// with radius 3 mm, a wall dropping 28 mm over 7 mm, groove floor 12 mm (x across u).
    fn lug(x: f64) -> f64 {
        const TOP: f64 = 40.0;
        const HALF_TOP: f64 = 10.0;
        const R: f64 = 3.0;
        let d = x.abs() - HALF_TOP;
        if d <= 0.0 {
            TOP
        } else if d <= R * std::f64::consts::FRAC_1_SQRT_2 {
            TOP - (R - (R * R - d * d).sqrt())
        } else {
            // 45° tangent from the fillet, then steep to the floor.
            let d0 = R * std::f64::consts::FRAC_1_SQRT_2;
            let z0 = TOP - (R - (R * R - d0 * d0).sqrt());
            let z = z0 - (d - d0) * 4.0;
            z.max(12.0)
        }
    }

    fn grid(n_u: usize, n_v: usize, noise: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let truth: Vec<f64> = (0..n_u * n_v)
            .map(|k| {
                let (i, j) = (k % n_u, k / n_u);
                // A gentle crown along v, and the lug across u.
                lug(i as f64 - 30.0) - 0.001 * (j as f64 - 20.0).powi(2)
            })
            .collect();
        let noisy = truth
            .iter()
            .map(|t| t + noise * normal.sample(&mut rng))
            .collect();
        (truth, noisy)
    }

    /// Denoises a 1 mm grid with the default radius.
    fn denoise_grid(
        values: &mut [f64],
        measured: &[bool],
        n_u: usize,
        n_v: usize,
    ) -> DenoiseSummary {
        let mut field = NodeField {
            values,
            measured,
            n_u,
            n_v,
            du: 1.0,
            dv: 1.0,
        };
        denoise_map(&mut field, DENOISE_RADIUS_MM).unwrap()
    }

    fn rms(a: &[f64], b: &[f64], keep: impl Fn(usize) -> bool) -> f64 {
        let (s, n) = a
            .iter()
            .zip(b)
            .enumerate()
            .filter(|(k, _)| keep(*k))
            .fold((0.0, 0), |(s, n), (_, (x, y))| (s + (x - y).powi(2), n + 1));
        (s / n as f64).sqrt()
    }

    #[test]
    fn noise_on_a_lug_is_taken_out_without_moving_its_edges() {
        let (n_u, n_v) = (60, 40);
        let noise = 0.12;
        let (truth, mut values) = grid(n_u, n_v, noise, 7);
        let before = values.clone();
        let measured = vec![true; n_u * n_v];
        let summary = denoise_grid(&mut values, &measured, n_u, n_v);
        assert!(
            (summary.noise_mm - noise).abs() < 0.15 * noise,
            "{summary:?}"
        );
        // Away from the rows the window cuts (the top and bottom two).
        let inner_rows = |k: usize| (3..n_v - 3).contains(&(k / n_u));
        let x_of = |k: usize| (k % n_u) as f64 - 30.0;
        let on_top = |k: usize| inner_rows(k) && x_of(k).abs() <= 10.0;
        let on_fillet = |k: usize| inner_rows(k) && (10.0..12.0).contains(&x_of(k).abs());
        let top_before = rms(&before, &truth, on_top);
        let top_after = rms(&values, &truth, on_top);
        assert!(top_after < 0.4 * top_before, "{top_before} → {top_after}");
        // The fillet, where a plain smoother rounds the edge, stays at least as good.
        let fillet_before = rms(&before, &truth, on_fillet);
        let fillet_after = rms(&values, &truth, on_fillet);
        assert!(
            fillet_after < fillet_before,
            "{fillet_before} → {fillet_after}"
        );
        // Its mean does not move: the face's edge is where it was (bias well under the noise).
        let bias = |keep: &dyn Fn(usize) -> bool| {
            let (s, n) = (0..truth.len())
                .filter(|&k| keep(k))
                .fold((0.0, 0), |(s, n), k| (s + values[k] - truth[k], n + 1));
            s / n as f64
        };
        for d in [9.0, 10.0, 11.0] {
            let b = bias(&|k| inner_rows(k) && x_of(k).abs() == d);
            assert!(b.abs() < 0.03, "bias {b} at {d} mm from the centre");
        }
    }

    #[test]
    fn a_scans_correlated_noise_is_taken_out_too() {
        // A scan's noise sits on its vertices (here every 1.35 mm) and each ray hit
        // interpolates it, so neighbouring 1 mm nodes share it.
        const VERTEX_SPACING: f64 = 1.35;
        let (n_u, n_v) = (60, 40);
        let (truth, _) = grid(n_u, n_v, 0.0, 0);
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let normal = Normal::new(0.0, 0.2).unwrap();
        let (lu, lv) = (
            (n_u as f64 / VERTEX_SPACING) as usize + 2,
            (n_v as f64 / VERTEX_SPACING) as usize + 2,
        );
        let lattice: Vec<f64> = (0..lu * lv).map(|_| normal.sample(&mut rng)).collect();
        let mut values: Vec<f64> = (0..n_u * n_v)
            .map(|k| {
                let (x, y) = (
                    (k % n_u) as f64 / VERTEX_SPACING,
                    (k / n_u) as f64 / VERTEX_SPACING,
                );
                let (a, b) = (x.floor() as usize, y.floor() as usize);
                let (s, t) = (x.fract(), y.fract());
                let at = |i: usize, j: usize| lattice[j * lu + i];
                truth[k]
                    + at(a, b) * (1.0 - s) * (1.0 - t)
                    + at(a + 1, b) * s * (1.0 - t)
                    + at(a, b + 1) * (1.0 - s) * t
                    + at(a + 1, b + 1) * s * t
            })
            .collect();
        let before = values.clone();
        let measured = vec![true; n_u * n_v];
        let summary = denoise_grid(&mut values, &measured, n_u, n_v);
        let inner_rows = |k: usize| (3..n_v - 3).contains(&(k / n_u));
        let on_top = |k: usize| inner_rows(k) && ((k % n_u) as f64 - 30.0).abs() <= 10.0;
        let top_before = rms(&before, &truth, on_top);
        let top_after = rms(&values, &truth, on_top);
        // The noise is the map's marginal one, not only its finest part.
        assert!(
            (summary.noise_mm - top_before).abs() < 0.25 * top_before,
            "{summary:?} vs {top_before}"
        );
        assert!(top_after < 0.6 * top_before, "{top_before} → {top_after}");
    }

    #[test]
    fn scattered_values_are_denoised_like_the_grid() {
        // The lug sampled at jittered points (a mesh's vertices), about one per 1.2 mm².
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        let noise = Normal::new(0.0, 0.12).unwrap();
        let (mut positions, mut truth) = (Vec::new(), Vec::new());
        for j in 0..36 {
            for i in 0..55 {
                let x = i as f64 * 1.1 + rng.random::<f64>() * 0.8;
                let y = j as f64 * 1.1 + rng.random::<f64>() * 0.8;
                positions.push([x, y]);
                truth.push(lug(x - 30.0));
            }
        }
        let mut values: Vec<f64> = truth.iter().map(|t| t + noise.sample(&mut rng)).collect();
        let before = values.clone();
        let summary =
            denoise_scattered(&positions, &mut values, None, DENOISE_RADIUS_MM, None).unwrap();
        assert!((summary.noise_mm - 0.12).abs() < 0.03, "{summary:?}");
        let inside = |k: usize| {
            let [x, y] = positions[k];
            (4.0..36.0).contains(&y) && (x - 30.0).abs() <= 10.0 && (4.0..56.0).contains(&x)
        };
        let top_before = rms(&before, &truth, inside);
        let top_after = rms(&values, &truth, inside);
        assert!(top_after < 0.45 * top_before, "{top_before} → {top_after}");
        // The walls keep their shape: nothing there moves by more than the noise explains.
        let on_wall = |k: usize| {
            let d = (positions[k][0] - 30.0).abs();
            (12.5..18.0).contains(&d)
        };
        let wall_after = rms(&values, &truth, on_wall);
        let wall_before = rms(&before, &truth, on_wall);
        assert!(
            wall_after <= wall_before * 1.05,
            "{wall_before} → {wall_after}"
        );
    }

    /// Points jittered about a 1.1 mm lattice of `cols` × `rows` (a mesh's vertices, about
    /// one per 1.2 mm²), each valued `surface` there plus `noise`; drawn point by point, x, y,
    /// then the noise.
    fn jittered(
        rng: &mut ChaCha8Rng,
        cols: usize,
        rows: usize,
        noise: &Normal<f64>,
        surface: impl Fn(f64, f64) -> f64,
    ) -> (Vec<[f64; 2]>, Vec<f64>) {
        let (mut positions, mut values) = (Vec::new(), Vec::new());
        for j in 0..rows {
            for i in 0..cols {
                let x = i as f64 * 1.1 + rng.random::<f64>() * 0.8;
                let y = j as f64 * 1.1 + rng.random::<f64>() * 0.8;
                positions.push([x, y]);
                values.push(surface(x, y) + noise.sample(rng));
            }
        }
        (positions, values)
    }

    /// Blocks at `pitch`, their faces `top` wide from each pitch's start, walls `wall_mm`
    /// wide in the chart on both sides of each gap: `points` abscissae spread down each wall
    /// of `pitches` blocks (a 3D mesh's vertices on them, one row's worth).
    fn wall_abscissae(
        pitches: usize,
        pitch: f64,
        top: f64,
        wall_mm: f64,
        points: usize,
    ) -> impl Iterator<Item = f64> {
        (0..pitches).flat_map(move |n| {
            [top, pitch - wall_mm].into_iter().flat_map(move |start| {
                (0..points).map(move |k| {
                    n as f64 * pitch + start + (k as f64 + 0.5) / points as f64 * wall_mm
                })
            })
        })
    }

    /// Mean of `out − truth` over the face points within `reach` of a block's edge (blocks as
    /// in [`wall_abscissae`]), away from the 73 × 40 mm patch's own borders.
    fn face_edge_bias(
        positions: &[[f64; 2]],
        out: &[f64],
        truth: &[f64],
        (pitch, top, reach): (f64, f64, f64),
    ) -> f64 {
        let by_edge = |[x, y]: [f64; 2]| {
            let d = x.rem_euclid(pitch);
            (5.0..39.0).contains(&y)
                && (5.0..75.0).contains(&x)
                && (d < reach || (top - reach..top).contains(&d))
        };
        let (sum, n) = (0..out.len())
            .filter(|&k| by_edge(positions[k]))
            .fold((0.0, 0), |(s, n), k| (s + out[k] - truth[k], n + 1));
        sum / n as f64
    }

    #[test]
    fn a_tread_of_small_blocks_does_not_raise_the_noise() {
        // A mesh's vertices over the chart: a smooth band (a sidewall) beside narrow blocks
        // 8 mm high, 5 mm wide at 8 mm pitch, whose steep walls put a column of vertices into
        // a strip 0.6 mm wide. Every window over the blocks holds a wall, and they are two
        // thirds of the windows (a passenger tyre's reference in the camera's view: a third
        // on its sidewalls): the noise must still be read on smooth surface.
        const PITCH: f64 = 8.0;
        const TOP: f64 = 5.0;
        const HEIGHT: f64 = 8.0;
        const WALL_MM: f64 = 0.6;
        const BAND_MM: f64 = 30.0;
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let noise = Normal::new(0.0, 0.12).unwrap();
        let block = |x: f64| {
            if x.rem_euclid(PITCH) < TOP {
                HEIGHT
            } else {
                0.0
            }
        };
        let (mut positions, mut values) = jittered(&mut rng, 55, 50, &noise, |x, y| {
            if y < BAND_MM { 0.02 * x } else { block(x) }
        });
        for j in 0..22 {
            let y = BAND_MM + 1.0 + j as f64 * 1.1;
            for pitch in 0..8 {
                for (edge, falling) in [(TOP, true), (PITCH, false)] {
                    for k in 1..5 {
                        let t = k as f64 / 5.0;
                        let x = pitch as f64 * PITCH + edge + t * WALL_MM;
                        let truth = HEIGHT * if falling { 1.0 - t } else { t };
                        positions.push([x, y + rng.random::<f64>() * 0.5]);
                        values.push(truth + noise.sample(&mut rng));
                    }
                }
            }
        }
        let summary =
            denoise_scattered(&positions, &mut values, None, DENOISE_RADIUS_MM, None).unwrap();
        assert!((summary.noise_mm - 0.12).abs() < 0.03, "{summary:?}");
    }

    #[test]
    fn a_face_by_a_crowded_wall_is_not_bent_down_when_points_are_weighted_by_chart_area() {
        // Blocks 12 mm wide at 20 mm pitch, 8 mm high, their walls 0.6 mm wide in the chart
        // with five extra points down each (a 3D mesh's vertices on a steep wall), jittered
        // mesh vertices elsewhere, 0.12 mm of noise. Weighted by the chart area each point
        // stands for, the top face next to an edge keeps its level; counted one each, the
        // wall's points pull it down.
        const PITCH: f64 = 20.0;
        const TOP: f64 = 12.0;
        const HEIGHT: f64 = 8.0;
        const WALL_MM: f64 = 0.6;
        const WALL_POINTS: usize = 5;
        const LATTICE_AREA: f64 = 1.1 * 1.1;
        let surface = |x: f64| {
            let d = x.rem_euclid(PITCH);
            if d < TOP {
                HEIGHT
            } else if d < TOP + WALL_MM {
                HEIGHT * (1.0 - (d - TOP) / WALL_MM)
            } else if d > PITCH - WALL_MM {
                HEIGHT * (d - (PITCH - WALL_MM)) / WALL_MM
            } else {
                0.0
            }
        };
        for seed in [41, 42, 43] {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let noise = Normal::new(0.0, 0.12).unwrap();
            let (mut positions, mut values) = jittered(&mut rng, 73, 40, &noise, |x, _| surface(x));
            let mut truth: Vec<f64> = positions.iter().map(|p| surface(p[0])).collect();
            let mut areas = vec![LATTICE_AREA; positions.len()];
            for j in 0..40 {
                for x in wall_abscissae(4, PITCH, TOP, WALL_MM, WALL_POINTS) {
                    positions.push([x, j as f64 * 1.1 + rng.random::<f64>() * 0.8]);
                    truth.push(surface(x));
                    values.push(surface(x) + noise.sample(&mut rng));
                    areas.push(WALL_MM / WALL_POINTS as f64 * 1.1);
                }
            }
            // Top points within 1.5 mm of an edge.
            let bias = |areas: Option<&[f64]>| {
                let mut out = values.clone();
                denoise_scattered(&positions, &mut out, areas, DENOISE_RADIUS_MM, None).unwrap();
                face_edge_bias(&positions, &out, &truth, (PITCH, TOP, 1.5))
            };
            let counted = bias(None);
            let weighted = bias(Some(&areas));
            assert!(
                weighted.abs() < 0.04,
                "seed {seed}, weighted: {weighted} mm"
            );
            assert!(
                counted < -0.05,
                "seed {seed}, counted one each: {counted} mm"
            );
        }
    }

    #[test]
    fn a_face_by_a_drafted_wall_is_not_pulled_down_by_the_wall_s_points() {
        // Blocks as above with 1 mm rounded edges and walls drafted over 2.7 mm of the chart,
        // six points down each row of a wall (a 3D mesh's vertices, each standing for 0.4 of
        // a face point's chart area), 0.2 mm of noise along the surface's normal as a scan's.
        // Weighted by those shares, the wall's upper points pulled the face's last 2 mm down
        // by 0.07–0.08 mm; left out of the faces' fits, 0.02–0.04 mm is left (the rounding's
        // own points, which belong to the face's fits).
        const PITCH: f64 = 20.0;
        const TOP: f64 = 12.0;
        const HEIGHT: f64 = 8.0;
        const RADIUS: f64 = 1.0;
        const WALL_MM: f64 = 2.7;
        const WALL_POINTS: usize = 6;
        const LATTICE: f64 = 1.1;
        const SLOPE: f64 = (HEIGHT - RADIUS) / WALL_MM;
        // Height and unit normal (x, h) at x.
        let surface = |x: f64| -> (f64, [f64; 2]) {
            let d = x.rem_euclid(PITCH);
            let (h, slope) = if d < TOP {
                // e: into the face from its nearer edge; the rounding's circle, then flat.
                let e = d.min(TOP - d);
                let (h, s) = if e >= RADIUS {
                    (HEIGHT, 0.0)
                } else {
                    let drop = RADIUS - (RADIUS * RADIUS - (RADIUS - e).powi(2)).sqrt();
                    let sine = ((RADIUS - e) / RADIUS).clamp(0.0, 1.0);
                    (HEIGHT - drop, sine.asin().tan().min(SLOPE))
                };
                (h, if d < TOP / 2.0 { s } else { -s })
            } else if d < TOP + WALL_MM {
                (HEIGHT - RADIUS - SLOPE * (d - TOP), -SLOPE)
            } else if d > PITCH - WALL_MM {
                ((d - (PITCH - WALL_MM)) * SLOPE, SLOPE)
            } else {
                (0.0, 0.0)
            };
            let norm = (1.0 + slope * slope).sqrt();
            (h, [-slope / norm, 1.0 / norm])
        };
        let on_wall = |x: f64| {
            let d = x.rem_euclid(PITCH);
            (TOP..TOP + WALL_MM).contains(&d) || d > PITCH - WALL_MM
        };
        for seed in [51, 52, 53] {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let noise = Normal::new(0.0, 0.2).unwrap();
            let (mut positions, mut values, mut truth, mut areas) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            let mut scan = |x: f64, y: f64, area: f64, rng: &mut ChaCha8Rng| {
                let (h, normal) = surface(x);
                let e = noise.sample(rng);
                positions.push([x + e * normal[0], y]);
                values.push(h + e * normal[1]);
                truth.push(h);
                areas.push(area);
            };
            for j in 0..40 {
                for i in 0..73 {
                    let x = i as f64 * LATTICE + rng.random::<f64>() * 0.8;
                    let y = j as f64 * LATTICE + rng.random::<f64>() * 0.8;
                    if !on_wall(x) {
                        scan(x, y, LATTICE * LATTICE, &mut rng);
                    }
                }
                for x in wall_abscissae(4, PITCH, TOP, WALL_MM, WALL_POINTS) {
                    let y = j as f64 * LATTICE + rng.random::<f64>() * 0.8;
                    scan(x, y, WALL_MM / WALL_POINTS as f64 * LATTICE, &mut rng);
                }
            }
            // The face's points within 2 mm of an edge.
            let mut out = values.clone();
            denoise_scattered(&positions, &mut out, Some(&areas), DENOISE_RADIUS_MM, None).unwrap();
            let bias = face_edge_bias(&positions, &out, &truth, (PITCH, TOP, 2.0));
            assert!(
                bias.abs() < 0.05,
                "seed {seed}: the face's edge {bias} mm off"
            );
        }
    }

    #[test]
    fn a_periodic_chart_has_no_seam() {
        // A ring of jittered points, 66 mm round, a lug straddling the seam at u = 0: cut at
        // u = 0 or half way round, the fits see the same neighbours and give the same values.
        const PERIOD: f64 = 66.0;
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        let noise = Normal::new(0.0, 0.12).unwrap();
        let (positions, values) = jittered(&mut rng, 60, 30, &noise, |x, _| {
            lug(if x > PERIOD / 2.0 { x - PERIOD } else { x })
        });
        let shifted: Vec<[f64; 2]> = positions
            .iter()
            .map(|[x, y]| [(x + PERIOD / 2.0).rem_euclid(PERIOD), *y])
            .collect();
        let denoised = |positions: &[[f64; 2]], period: Option<f64>| {
            let mut out = values.clone();
            denoise_scattered(positions, &mut out, None, DENOISE_RADIUS_MM, period).unwrap();
            out
        };
        let at_seam = denoised(&positions, Some(PERIOD));
        let half_way = denoised(&shifted, Some(PERIOD));
        let worst = at_seam
            .iter()
            .zip(&half_way)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "the seam shows: {worst} mm");
        // Without the period the points by the seam are fitted from one side only.
        let cut = denoised(&positions, None);
        let worst_cut = cut
            .iter()
            .zip(&half_way)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst_cut > 1e-3, "{worst_cut}");
    }

    #[test]
    fn a_clean_map_is_left_as_it_is() {
        let (n_u, n_v) = (60, 40);
        let (truth, mut values) = grid(n_u, n_v, 0.0, 1);
        let measured = vec![true; n_u * n_v];
        let summary = denoise_grid(&mut values, &measured, n_u, n_v);
        assert_eq!(summary.smoothed, 0, "{summary:?}");
        assert_eq!(values, truth);
    }

    #[test]
    fn unmeasured_nodes_are_neither_read_nor_changed() {
        let (n_u, n_v) = (60, 40);
        let (_, mut values) = grid(n_u, n_v, 0.12, 3);
        let measured: Vec<bool> = (0..n_u * n_v).map(|k| k % 7 != 0).collect();
        for k in (0..n_u * n_v).filter(|k| k % 7 == 0) {
            values[k] = 1e6;
        }
        let before = values.clone();
        let summary = denoise_grid(&mut values, &measured, n_u, n_v);
        assert!(summary.smoothed > 0);
        for k in (0..n_u * n_v).filter(|k| k % 7 == 0) {
            assert_eq!(values[k], before[k]);
        }
        assert!(
            values
                .iter()
                .all(|v| v.is_finite() && *v < 1e3 || *v == 1e6)
        );
    }
}
