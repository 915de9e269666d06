//! Section points from a surface: a mesh is cut exactly by the half-plane of each section;
//! a cloud contributes the points in a thin slab around it, turned about the axle into the
//! plane. Both in the wheel frame.

use super::section::{SectionPoint, SectionPole, SectionSamples};
use crate::geometry::{Point, TriangleMesh};
use std::f64::consts::TAU;

/// Triangles spanning more than this angle about the axle are not tyre surface (they would
/// have to pass near the axle) and are skipped.
const MAX_TRIANGLE_SPAN_RAD: f64 = 0.5;
/// Triangle spans are widened by this (rad) so that a section through a vertex also sees
/// the triangles that end there (their cut is that vertex).
const SPAN_PAD_RAD: f64 = 1e-9;

/// The inner surface a chart is fitted to, in the wheel frame (mm).
#[derive(Clone, Copy, Debug)]
pub enum ChartSurface<'a> {
    /// A triangle mesh (reference scans): sections are exact plane cuts.
    Mesh(&'a TriangleMesh),
    /// A point cloud (reference scans without faces, measured patches).
    Cloud(&'a [Point]),
}

impl ChartSurface<'_> {
    pub fn positions(&self) -> &[Point] {
        match self {
            ChartSurface::Mesh(m) => m.positions(),
            ChartSurface::Cloud(p) => p,
        }
    }
}

/// Which triangles (mesh) or points (cloud) may touch each section angle.
#[derive(Clone, Debug, Default)]
pub struct SectorIndex {
    /// Section angles, sorted, in [0, 2π).
    pub angles: Vec<f64>,
    offsets: Vec<usize>,
    items: Vec<u32>,
}

/// Calls `f(k)` for every sorted angle index `k` with angle in `[lo, lo + span]` (mod 2π).
fn for_angles_in(angles: &[f64], lo: f64, span: f64, mut f: impl FnMut(usize)) {
    let lo = lo.rem_euclid(TAU);
    let hi = lo + span;
    let first = angles.partition_point(|&a| a < lo);
    for (k, &a) in angles.iter().enumerate().skip(first) {
        if a > hi {
            break;
        }
        f(k);
    }
    if hi >= TAU {
        for (k, &a) in angles.iter().enumerate() {
            if a > hi - TAU {
                break;
            }
            f(k);
        }
    }
}

fn wrap_pi(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI
}

impl SectorIndex {
    /// Buckets the surface's triangles or points by the section angles they can touch.
    /// `slab_half_width_mm` is the half thickness of a cloud's section slab.
    pub fn build(surface: &ChartSurface, angles: &[f64], slab_half_width_mm: f64) -> SectorIndex {
        let mut sorted: Vec<f64> = angles.iter().map(|a| a.rem_euclid(TAU)).collect();
        sorted.sort_by(f64::total_cmp);
        let spans: Vec<(f64, f64)> = match surface {
            ChartSurface::Mesh(mesh) => {
                let theta: Vec<f64> = mesh.positions().iter().map(|p| p.y.atan2(p.x)).collect();
                mesh.faces
                    .iter()
                    .map(|f| {
                        let a = theta[f[0] as usize];
                        let db = wrap_pi(theta[f[1] as usize] - a);
                        let dc = wrap_pi(theta[f[2] as usize] - a);
                        let lo = 0f64.min(db).min(dc) - SPAN_PAD_RAD;
                        let hi = 0f64.max(db).max(dc) + SPAN_PAD_RAD;
                        (a + lo, hi - lo)
                    })
                    .collect()
            }
            ChartSurface::Cloud(points) => points
                .iter()
                .map(|p| {
                    let rho = p.x.hypot(p.y);
                    if rho <= slab_half_width_mm {
                        return (0.0, f64::INFINITY);
                    }
                    let half = slab_half_width_mm / rho;
                    (p.y.atan2(p.x) - half, 2.0 * half)
                })
                .collect(),
        };
        let mut counts = vec![0usize; sorted.len() + 1];
        for &(lo, span) in &spans {
            if span <= MAX_TRIANGLE_SPAN_RAD {
                for_angles_in(&sorted, lo, span, |k| counts[k + 1] += 1);
            }
        }
        for k in 1..counts.len() {
            counts[k] += counts[k - 1];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; *counts.last().unwrap_or(&0)];
        for (i, &(lo, span)) in spans.iter().enumerate() {
            if span <= MAX_TRIANGLE_SPAN_RAD {
                for_angles_in(&sorted, lo, span, |k| {
                    items[fill[k]] = i as u32;
                    fill[k] += 1;
                });
            }
        }
        SectorIndex {
            angles: sorted,
            offsets: counts,
            items,
        }
    }

    pub fn len(&self) -> usize {
        self.angles.len()
    }

    pub fn is_empty(&self) -> bool {
        self.angles.is_empty()
    }

    fn items(&self, k: usize) -> &[u32] {
        &self.items[self.offsets[k]..self.offsets[k + 1]]
    }

    /// The section points at sorted angle `k`, in polar form about `pole`, only those with
    /// z inside `z_window` when given. For a mesh, `spans` receives the φ interval of every
    /// cut segment (its coverage).
    #[allow(clippy::too_many_arguments)]
    pub fn gather(
        &self,
        surface: &ChartSurface,
        k: usize,
        pole: &SectionPole,
        slab_half_width_mm: f64,
        z_window: Option<(f64, f64)>,
        samples: &mut SectionSamples,
        spans: &mut Vec<(f64, f64)>,
    ) {
        let (z_lo, z_hi) = z_window.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
        samples.clear();
        spans.clear();
        let alpha = self.angles[k];
        let (s, c) = alpha.sin_cos();
        match surface {
            ChartSurface::Mesh(mesh) => {
                let p = mesh.positions();
                for &t in self.items(k) {
                    let f = mesh.faces[t as usize];
                    let v = [p[f[0] as usize], p[f[1] as usize], p[f[2] as usize]];
                    let d = v.map(|q| -q.x * s + q.y * c);
                    let mut cut = [SectionPoint { rho: 0.0, z: 0.0 }; 2];
                    let mut n = 0;
                    for e in 0..3 {
                        let (a, b) = (e, (e + 1) % 3);
                        if (d[a] >= 0.0) != (d[b] >= 0.0) && n < 2 {
                            let t = d[a] / (d[a] - d[b]);
                            let q = v[a] + (v[b] - v[a]) * t;
                            cut[n] = SectionPoint {
                                rho: q.x * c + q.y * s,
                                z: q.z,
                            };
                            n += 1;
                        }
                    }
                    // A triangle touching the plane at one vertex cuts to a point: no segment.
                    let in_window = |p: &SectionPoint| p.z >= z_lo && p.z <= z_hi;
                    if n == 2
                        && cut[0] != cut[1]
                        && cut[0].rho > 0.0
                        && cut[1].rho > 0.0
                        && (in_window(&cut[0]) || in_window(&cut[1]))
                    {
                        let before = samples.len();
                        samples.push(pole, cut[0]);
                        samples.push(pole, cut[1]);
                        if samples.len() == before + 2 {
                            spans.push((samples.phi[before], samples.phi[before + 1]));
                        }
                    }
                }
            }
            ChartSurface::Cloud(points) => {
                for &i in self.items(k) {
                    let q = points[i as usize];
                    let rho = q.x.hypot(q.y);
                    // Distance from the section half-plane along the circumference.
                    let along = wrap_pi(q.y.atan2(q.x) - alpha) * rho;
                    if along.abs() <= slab_half_width_mm
                        && (q.x * c + q.y * s) > 0.0
                        && q.z >= z_lo
                        && q.z <= z_hi
                    {
                        samples.push(pole, SectionPoint { rho, z: q.z });
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::PointCloud;

    #[test]
    fn angle_ranges_wrap() {
        let angles = [0.1, 1.0, 3.0, 6.2];
        let mut hit = Vec::new();
        for_angles_in(&angles, 6.0, 0.5, |k| hit.push(k));
        assert_eq!(hit, vec![3, 0]);
        hit.clear();
        for_angles_in(&angles, -0.2, 0.35, |k| hit.push(k));
        assert_eq!(hit, vec![3, 0]);
        hit.clear();
        for_angles_in(&angles, 0.5, 0.6, |k| hit.push(k));
        assert_eq!(hit, vec![1]);
    }

    #[test]
    fn a_cylinder_mesh_cuts_to_its_radius() {
        // Cylinder of radius 300 about z, 64 around × 5 along.
        let (n, m) = (64usize, 5usize);
        let mut pts = Vec::new();
        for i in 0..n {
            let a = i as f64 * TAU / n as f64;
            for j in 0..m {
                pts.push(Point::new(
                    300.0 * a.cos(),
                    300.0 * a.sin(),
                    j as f64 * 10.0,
                ));
            }
        }
        let mut faces = Vec::new();
        for i in 0..n {
            let i2 = (i + 1) % n;
            for j in 0..m - 1 {
                let (a, b, c, d) = (i * m + j, i2 * m + j, i2 * m + j + 1, i * m + j + 1);
                faces.push([a as u32, b as u32, c as u32]);
                faces.push([a as u32, c as u32, d as u32]);
            }
        }
        let mesh = TriangleMesh::new(PointCloud::from_positions(pts), faces);
        let surface = ChartSurface::Mesh(&mesh);
        let angle = 0.5 * TAU / n as f64; // mid-facet
        let index = SectorIndex::build(&surface, &[angle, 3.0], 0.5);
        let pole = SectionPole {
            rho: 200.0,
            z: 20.0,
        };
        let mut samples = SectionSamples::default();
        let mut spans = Vec::new();
        index.gather(&surface, 0, &pole, 0.5, None, &mut samples, &mut spans);
        assert_eq!(samples.len(), 2 * 2 * (m - 1));
        let chord = 300.0 * (0.5 * TAU / n as f64).cos();
        for (&phi, &r) in samples.phi.iter().zip(&samples.r) {
            assert!((pole.rho + r * phi.cos() - chord).abs() < 1e-9);
        }
    }
}
