//! An analytic pressed tread with an exact contact area, for tests and benchmarks of the
//! contact measurement (the synthetic-tyre generator gives realistic cases; this one gives
//! exact answers).
//!
//! In its own frame the obstacle is the plane z = 0 and the tyre is above it. The tread's
//! envelope is a crown `x²/(2 Rx) + y²/(2 Ry)` pressed flat by `deflection`, optionally with a
//! bulge of `centre_lift` in the middle (an overloaded tyre); blocks stand on it, separated by
//! transverse grooves (along y) and a central longitudinal groove, all `groove_depth` deep with
//! vertical walls, their top edges rounded with `edge_radius` (0: sharp). The rubber touching
//! the obstacle is the flat block tops inside the ellipse where the crown is below the
//! deflection.

use super::print::PrintScan;
use super::raster::ClearanceRaster;
use crate::geometry::{Point, PointCloud, ScalarField, ScalarType, TriangleMesh, Vector};
use nalgebra::Isometry3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Simpson steps per block in the exact integral.
const INTEGRATION_STEPS: usize = 2000;

/// The analytic tread (all lengths mm).
#[derive(Clone, Debug, PartialEq)]
pub struct PressedTread {
    /// Crown radius along the rolling direction x and across it (y).
    pub crown_radius_x: f64,
    pub crown_radius_y: f64,
    pub deflection: f64,
    pub groove_depth: f64,
    /// Block pitch along x and block length along x (grooves are the rest).
    pub pitch: f64,
    pub block_length: f64,
    /// Width of the central longitudinal groove.
    pub centre_groove: f64,
    /// Height of a centre bulge with half-axes `lift_half_axes` (0: none).
    pub centre_lift: f64,
    pub lift_half_axes: [f64; 2],
    /// Radius of the rounded top edges of the blocks (0: sharp). The flat top of a block is
    /// the block less this all round.
    pub edge_radius: f64,
    /// The surface covers |x| ≤ half_extent[0], |y| ≤ half_extent[1].
    pub half_extent: [f64; 2],
    /// Grid spacing of the mesh; pitch, block length and groove width should be multiples of
    /// it so that the block edges lie on grid lines.
    pub spacing: f64,
}

impl PressedTread {
    /// An agricultural-like patch at `deflection`: 400 mm crown, 600 mm across, 30 mm deep
    /// grooves, 40 mm blocks every 70 mm, a 20 mm centre groove.
    pub fn agricultural(deflection: f64) -> PressedTread {
        PressedTread {
            crown_radius_x: 400.0,
            crown_radius_y: 600.0,
            deflection,
            groove_depth: 30.0,
            pitch: 70.0,
            block_length: 40.0,
            centre_groove: 20.0,
            centre_lift: 0.0,
            lift_half_axes: [60.0, 40.0],
            edge_radius: 0.0,
            half_extent: [200.0, 160.0],
            spacing: 1.0,
        }
    }

    fn is_block(&self, x: f64, y: f64) -> bool {
        let eps = 1e-9 * self.spacing;
        let along = (x + 0.5 * self.block_length).rem_euclid(self.pitch);
        along <= self.block_length + eps && y.abs() >= 0.5 * self.centre_groove - eps
    }

    /// How far a block's surface at (x, y) drops below its flat top: 0 on the flat top, a
    /// quarter circle of `edge_radius` towards the block's edges (its corners rounded the
    /// same way). Only meaningful on a block.
    fn edge_drop(&self, x: f64, y: f64) -> f64 {
        let r = self.edge_radius;
        if r <= 0.0 {
            return 0.0;
        }
        let along = (x + 0.5 * self.block_length).rem_euclid(self.pitch);
        let into_x = along.min(self.block_length - along).max(0.0);
        let into_y = (y.abs() - 0.5 * self.centre_groove).max(0.0);
        let q = (r - into_x).max(0.0).hypot((r - into_y).max(0.0));
        r - (r * r - q * q).max(0.0).sqrt()
    }

    fn on_flat_top(&self, x: f64, y: f64) -> bool {
        self.is_block(x, y) && self.edge_drop(x, y) == 0.0
    }

    fn crown(&self, x: f64, y: f64) -> f64 {
        x * x / (2.0 * self.crown_radius_x) + y * y / (2.0 * self.crown_radius_y)
    }

    /// Height of the outer surface above the obstacle at (x, y).
    pub fn clearance(&self, x: f64, y: f64) -> f64 {
        let [lx, ly] = self.lift_half_axes;
        let bulge = self.centre_lift * (1.0 - (x / lx).powi(2) - (y / ly).powi(2)).max(0.0);
        let envelope = (self.crown(x, y) - self.deflection).max(0.0) + bulge;
        envelope
            + if self.is_block(x, y) {
                self.edge_drop(x, y)
            } else {
                self.groove_depth
            }
    }

    /// Whether flat block top at (x, y) has envelope clearance ≤ `band` (no bulge).
    pub fn in_contact(&self, x: f64, y: f64, band: f64) -> bool {
        x.abs() <= self.half_extent[0]
            && y.abs() <= self.half_extent[1]
            && self.on_flat_top(x, y)
            && self.crown(x, y) <= self.deflection + band
    }

    /// A scanned ink print of the real contact (band 0), see [`scan_print`].
    pub fn render_print(&self, print: &PrintRendering) -> PrintScan {
        let a = (2.0 * self.crown_radius_x * self.deflection).sqrt();
        let b = (2.0 * self.crown_radius_y * self.deflection).sqrt();
        scan_print([0.0, 0.0], 2.0 * a.max(b), print, |x, y| {
            self.in_contact(x, y, 0.0)
        })
    }

    /// The exact area of flat block top with envelope clearance ≤ `band` (mm², no bulge).
    pub fn contact_area(&self, band: f64) -> f64 {
        let level = self.deflection + band;
        let a = (2.0 * self.crown_radius_x * level).sqrt();
        let b = (2.0 * self.crown_radius_y * level).sqrt();
        let r = self.edge_radius.max(0.0);
        let half_groove = 0.5 * self.centre_groove + r;
        // Lateral extent of the ellipse outside the centre groove, both sides.
        let strip = |x: f64| {
            let half = b * (1.0 - (x / a).powi(2)).max(0.0).sqrt();
            2.0 * (half.min(self.half_extent[1]) - half_groove).max(0.0)
        };
        let mut total = 0.0;
        let first = (-a / self.pitch).floor() as i64 - 1;
        let last = (a / self.pitch).ceil() as i64 + 1;
        for k in first..=last {
            let x0 = (k as f64 * self.pitch - 0.5 * self.block_length + r)
                .max(-a)
                .max(-self.half_extent[0]);
            let x1 = (k as f64 * self.pitch + 0.5 * self.block_length - r)
                .min(a)
                .min(self.half_extent[0]);
            if x1 <= x0 {
                continue;
            }
            // x = a sin t removes the square-root end point singularity.
            let (t0, t1) = ((x0 / a).asin(), (x1 / a).asin());
            let h = (t1 - t0) / INTEGRATION_STEPS as f64;
            let f = |t: f64| strip(a * t.sin()) * a * t.cos();
            let mut sum = f(t0) + f(t1);
            for i in 1..INTEGRATION_STEPS {
                sum += f(t0 + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
            }
            total += sum * h / 3.0;
        }
        total
    }

    /// The outer surface as a grid mesh in the tread's own frame, with `u` (= x + 1000),
    /// `v` (= y) and `thickness` fields, faces facing the obstacle.
    pub fn mesh(&self) -> TriangleMesh {
        let nx = (2.0 * self.half_extent[0] / self.spacing).round() as usize + 1;
        let ny = (2.0 * self.half_extent[1] / self.spacing).round() as usize + 1;
        let mut positions = Vec::with_capacity(nx * ny);
        let mut u = Vec::with_capacity(nx * ny);
        let mut v = Vec::with_capacity(nx * ny);
        let mut thickness = Vec::with_capacity(nx * ny);
        for i in 0..nx {
            for j in 0..ny {
                let x = -self.half_extent[0] + i as f64 * self.spacing;
                let y = -self.half_extent[1] + j as f64 * self.spacing;
                positions.push(Point::new(x, y, self.clearance(x, y)));
                u.push(x + 1000.0);
                v.push(y);
                thickness.push(if self.is_block(x, y) {
                    12.0 + self.groove_depth
                } else {
                    12.0
                });
            }
        }
        let mut faces = Vec::with_capacity(2 * (nx - 1) * (ny - 1));
        for i in 0..nx - 1 {
            for j in 0..ny - 1 {
                let a = (i * ny + j) as u32;
                let (b, c, d) = (a + ny as u32, a + 1, a + ny as u32 + 1);
                // Normals towards −z, the obstacle.
                faces.push([a, c, b]);
                faces.push([c, d, b]);
            }
        }
        let mut cloud = PointCloud::from_positions(positions);
        cloud.set_field(ScalarField::new("u", ScalarType::F32, u));
        cloud.set_field(ScalarField::new("v", ScalarType::F32, v));
        cloud.set_field(ScalarField::new("thickness", ScalarType::F32, thickness));
        TriangleMesh::new(cloud, faces)
    }

    /// The mesh moved into a camera-like frame by `camera_from_tread`, and the obstacle plane
    /// there as [A, B, C, D] (tyre on the positive side).
    pub fn mesh_in(&self, camera_from_tread: &Isometry3<f64>) -> (TriangleMesh, [f64; 4]) {
        let mut mesh = self.mesh();
        mesh.vertices.transform(camera_from_tread);
        let normal = camera_from_tread.rotation * Vector::z();
        let offset = -normal.dot(&camera_from_tread.translation.vector);
        (mesh, [normal.x, normal.y, normal.z, offset])
    }
}

/// A scanned ink print of the region where `in_contact(x, y)` (plane coordinates, mm) holds,
/// as a scanner would give it: ink 0.15 on paper 0.92, the print turned by `rotation_deg` on a
/// square sheet of side `size` + 2 × margin centred on `centre`, Gaussian grey noise, ink
/// texture (paper showing through in single pixels) and a smudge beside the print.
pub fn scan_print(
    centre: [f64; 2],
    size: f64,
    print: &PrintRendering,
    in_contact: impl Fn(f64, f64) -> bool,
) -> PrintScan {
    const INK: f64 = 0.15;
    const PAPER: f64 = 0.92;
    const SMUDGE: f64 = 0.3;
    const TEXTURE_FRACTION: f64 = 0.02;
    let side = size + 2.0 * print.margin_mm;
    let pixel = 25.4 / print.dpi;
    let n = (side / pixel).ceil() as usize;
    let middle = 0.5 * n as f64 * pixel;
    let (s, c) = print.rotation_deg.to_radians().sin_cos();
    let mut rng = ChaCha8Rng::seed_from_u64(print.seed);
    let noise = Normal::new(0.0, print.noise.max(1e-12)).expect("finite σ");
    let smudge_centre = [0.85 * n as f64 * pixel, 0.2 * n as f64 * pixel];
    let mut luminance = Vec::with_capacity(n * n);
    for row in 0..n {
        for col in 0..n {
            let q = [(col as f64 + 0.5) * pixel, ((n - row) as f64 - 0.5) * pixel];
            let (dx, dy) = (q[0] - middle, q[1] - middle);
            let (mut x, y) = (c * dx + s * dy, -s * dx + c * dy);
            if print.mirrored {
                x = -x;
            }
            let mut level = if in_contact(centre[0] + x, centre[1] + y) {
                if rng.random::<f64>() < TEXTURE_FRACTION {
                    PAPER
                } else {
                    INK
                }
            } else {
                PAPER
            };
            let (sx, sy) = (q[0] - smudge_centre[0], q[1] - smudge_centre[1]);
            if print.smudge_mm > 0.0 && sx * sx + 0.3 * sy * sy < print.smudge_mm.powi(2) {
                level = SMUDGE;
            }
            if print.noise > 0.0 {
                level += noise.sample(&mut rng);
            }
            luminance.push(level.clamp(0.0, 1.0) as f32);
        }
    }
    PrintScan {
        width: n,
        height: n,
        luminance,
    }
}

/// A scanned print of a footprint `mask` over the cells of `raster` (see [`scan_print`]).
pub fn scan_footprint(
    raster: &ClearanceRaster,
    mask: &[bool],
    print: &PrintRendering,
) -> PrintScan {
    let width = raster.cols as f64 * raster.resolution_mm;
    let height = raster.rows as f64 * raster.resolution_mm;
    let centre = [raster.x0 + 0.5 * width, raster.y0 + 0.5 * height];
    scan_print(centre, width.max(height), print, |x, y| {
        raster
            .cell_at([x, y])
            .is_some_and(|(col, row)| mask[row * raster.cols + col])
    })
}

/// How [`scan_print`] scans the print.
#[derive(Clone, Debug, PartialEq)]
pub struct PrintRendering {
    pub dpi: f64,
    /// Turn of the print on the sheet (degrees, counter-clockwise).
    pub rotation_deg: f64,
    /// Seen from the tyre side (as a print on paper is) rather than from the obstacle.
    pub mirrored: bool,
    /// Grey-level noise σ (0 to 1 scale).
    pub noise: f64,
    /// Half-length of an ink smudge beside the print (mm, 0 for none).
    pub smudge_mm: f64,
    /// Paper around the print (mm).
    pub margin_mm: f64,
    pub seed: u64,
}

impl Default for PrintRendering {
    fn default() -> Self {
        PrintRendering {
            dpi: 100.0,
            rotation_deg: 3.0,
            mirrored: true,
            noise: 0.06,
            smudge_mm: 6.0,
            margin_mm: 30.0,
            seed: 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_area_against_counting() {
        // Fine point count over the plane against the integral, with sharp and rounded edges.
        for edge_radius in [0.0, 3.0] {
            let tread = PressedTread {
                edge_radius,
                ..PressedTread::agricultural(20.0)
            };
            let step = 0.1;
            let mut count = 0usize;
            let n = (200.0 / step) as i64;
            for i in -n..n {
                for j in -n..n {
                    let (x, y) = ((i as f64 + 0.5) * step, (j as f64 + 0.5) * step);
                    if tread.in_contact(x, y, 0.5) {
                        count += 1;
                    }
                }
            }
            let counted = count as f64 * step * step;
            let exact = tread.contact_area(0.5);
            assert!(
                (counted - exact).abs() < 1e-3 * exact,
                "edge radius {edge_radius}: {counted} vs {exact}"
            );
        }
        // The rounded edge drops by the radius at the block's edge, not at all on its top.
        let tread = PressedTread {
            edge_radius: 3.0,
            ..PressedTread::agricultural(20.0)
        };
        let top = tread.clearance(0.0, 50.0);
        assert!((tread.clearance(20.0, 50.0) - top - 3.0).abs() < 1e-9);
        assert!((tread.clearance(17.0, 50.0) - top).abs() < 1e-9);
    }
}
