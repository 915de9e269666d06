//! Separating a single photogrammetry mesh of the whole tyre into its inner and outer
//! surfaces, for labs that scan the tyre in one piece.
//!
//! A face belongs to the inner surface when it can be seen from inside the cavity: the
//! straight line from the cavity's centre in the face's meridian section (the chart's
//! section pole, placed from the tags' frame) reaches the face before any other face.
//! The outer surface, tread grooves included, lies behind the inner liner. Visibility does
//! not depend on how the faces are oriented, which photogrammetry meshes often get wrong.
//! Isolated faces that disagree with their neighbours (grazing lines of sight) are then
//! relabelled by majority.

use crate::bake::RayMesh;
use crate::chart::{ChartSurface, estimate_pole};
use crate::frame::{FrameError, FrameParams, WheelFrame, fit_wheel_frame};
use crate::geometry::{Point, PointCloud, TagSet, TriangleMesh, Vector};
use rayon::prelude::*;
use std::collections::HashMap;

/// A face whose centroid is at most this much behind the first hit on the line of sight
/// still counts as seen (mm): neighbouring faces of a smooth liner graze the line.
const VISIBILITY_TOLERANCE_MM: f64 = 0.5;
/// Rounds of relabelling faces that disagree with most of their edge neighbours.
const CLEANUP_ROUNDS: usize = 3;
/// Fewer inner faces than this fraction: the tags are not inside this tyre.
const MIN_INNER_FRACTION: f64 = 0.02;

/// Why a scan could not be split.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SplitError {
    #[error(transparent)]
    Frame(#[from] FrameError),
    #[error("the scan has no faces; split needs the photogrammetry mesh, not a point cloud")]
    NoFaces,
    #[error(
        "only {inner} of {total} faces can be seen from inside the tyre; is this a full-tyre mesh, \
         and do the tags lie on its inner centreline (same frame, mm)?"
    )]
    NoCavity { inner: usize, total: usize },
}

impl SplitError {
    /// Whether the error is about the tags (else about the mesh).
    pub fn is_about_tags(&self) -> bool {
        matches!(self, SplitError::Frame(_))
    }
}

/// The two surfaces of a full-tyre scan, in the scan's own frame.
#[derive(Clone, Debug)]
pub struct TyreSplit {
    pub inner: TriangleMesh,
    pub outer: TriangleMesh,
    /// Per face of the input: seen from the cavity.
    pub face_is_inner: Vec<bool>,
    pub frame: WheelFrame,
}

/// The faces of `mesh` listed in `keep`, with only the vertices they use (fields kept).
pub fn submesh(mesh: &TriangleMesh, keep: &[bool]) -> TriangleMesh {
    let mut new_index = vec![u32::MAX; mesh.vertices.len()];
    let mut used = Vec::new();
    let mut faces = Vec::new();
    for (face, _) in mesh.faces.iter().zip(keep).filter(|(_, k)| **k) {
        let mapped = face.map(|v| {
            let slot = &mut new_index[v as usize];
            if *slot == u32::MAX {
                *slot = used.len() as u32;
                used.push(v as usize);
            }
            *slot
        });
        faces.push(mapped);
    }
    let vertices: PointCloud = mesh.vertices.select(&used);
    TriangleMesh::new(vertices, faces)
}

/// Labels each face by what most of its edge neighbours are, where they disagree with it.
fn smooth_labels(faces: &[[u32; 3]], labels: &mut [bool]) {
    let mut edges: HashMap<(u32, u32), [u32; 2]> = HashMap::with_capacity(faces.len() * 2);
    for (f, face) in faces.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (face[e], face[(e + 1) % 3]);
            let key = (a.min(b), a.max(b));
            edges
                .entry(key)
                .and_modify(|pair| pair[1] = f as u32)
                .or_insert([f as u32, u32::MAX]);
        }
    }
    let mut neighbours = vec![[u32::MAX; 3]; faces.len()];
    for (f, face) in faces.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (face[e], face[(e + 1) % 3]);
            let pair = edges[&(a.min(b), a.max(b))];
            let other = if pair[0] == f as u32 {
                pair[1]
            } else {
                pair[0]
            };
            neighbours[f][e] = other;
        }
    }
    for _ in 0..CLEANUP_ROUNDS {
        let next: Vec<bool> = (0..faces.len())
            .into_par_iter()
            .map(|f| {
                let known: Vec<bool> = neighbours[f]
                    .iter()
                    .filter(|&&n| n != u32::MAX)
                    .map(|&n| labels[n as usize])
                    .collect();
                let agree = known.iter().filter(|&&l| l == labels[f]).count();
                if known.len() >= 2 && agree * 2 < known.len() {
                    !labels[f]
                } else {
                    labels[f]
                }
            })
            .collect();
        let changed = next.iter().zip(labels.iter()).any(|(a, b)| a != b);
        labels.copy_from_slice(&next);
        if !changed {
            break;
        }
    }
}

/// Splits a full-tyre scan (scanner frame, mm) into inner and outer surfaces.
pub fn split_full_tyre(mesh: &TriangleMesh, tags: &TagSet) -> Result<TyreSplit, SplitError> {
    let frame = fit_wheel_frame(tags, &FrameParams::default())?;
    if mesh.faces.is_empty() {
        return Err(SplitError::NoFaces);
    }
    let mut wheel = mesh.clone();
    wheel.vertices.transform(&frame.wheel_from_scanner);
    let pole = estimate_pole(&ChartSurface::Mesh(&wheel), frame.centreline_radius);
    let ray_mesh = RayMesh::new(&wheel).map_err(|_| SplitError::NoFaces)?;
    let sight: Vec<(Point, Vector, f64)> = (0..wheel.faces.len())
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = wheel.triangle(f);
            let centre = Point::from((a.coords + b.coords + c.coords) / 3.0);
            let theta = centre.y.atan2(centre.x);
            let eye = Point::new(pole.rho * theta.cos(), pole.rho * theta.sin(), pole.z);
            let d = centre - eye;
            let length = d.norm();
            (eye, d / length.max(f64::MIN_POSITIVE), length)
        })
        .collect();
    let rays: Vec<(Point, Vector)> = sight.iter().map(|&(o, d, _)| (o, d)).collect();
    let longest = sight.iter().map(|s| s.2).fold(0.0, f64::max);
    let hits = ray_mesh.first_hits(&rays, longest + VISIBILITY_TOLERANCE_MM);
    let mut labels: Vec<bool> = hits
        .iter()
        .zip(&sight)
        .map(|(hit, &(_, _, length))| {
            hit.is_none_or(|h| h.distance >= length - VISIBILITY_TOLERANCE_MM)
        })
        .collect();
    smooth_labels(&mesh.faces, &mut labels);
    let inner_count = labels.iter().filter(|&&l| l).count();
    if (inner_count as f64) < MIN_INNER_FRACTION * labels.len() as f64
        || inner_count == labels.len()
    {
        return Err(SplitError::NoCavity {
            inner: inner_count,
            total: labels.len(),
        });
    }
    let outer_labels: Vec<bool> = labels.iter().map(|l| !l).collect();
    Ok(TyreSplit {
        inner: submesh(mesh, &labels),
        outer: submesh(mesh, &outer_labels),
        face_is_inner: labels,
        frame,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chart::testkit::{circle_profile, revolve, ring_tags};
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    #[test]
    fn full_tyre_mesh_splits_into_liner_and_tread() {
        // Liner (facing the cavity) and tread with lugs (facing out), one mesh, in a
        // scanner frame; faces shuffled by interleaving so order does not give it away.
        let profile = circle_profile(300.0, 120.0, 0.6 * std::f64::consts::PI, 200);
        let inner = revolve(&profile, 300, 0.0, false, |_, _| 0.0);
        let outer = revolve(&profile, 300, 0.0, true, |i, j| {
            let lug = (i / 6) % 2 == 0 && (60..140).contains(&j);
            12.0 + if lug { 25.0 } else { 0.0 }
        });
        let offset = inner.vertices.len() as u32;
        let mut positions = inner.vertices.positions.clone();
        positions.extend(outer.vertices.positions.iter().copied());
        let mut faces = Vec::new();
        let mut truth = Vec::new();
        for k in 0..inner.faces.len().max(outer.faces.len()) {
            if let Some(f) = inner.faces.get(k) {
                faces.push(*f);
                truth.push(true);
            }
            if let Some(f) = outer.faces.get(k) {
                faces.push(f.map(|v| v + offset));
                truth.push(false);
            }
        }
        let mut full = TriangleMesh::new(PointCloud::from_positions(positions), faces);
        let mut tags = ring_tags(420.0, 40, 0.0, &[]);
        let pose = Isometry3::from_parts(
            Translation3::new(100.0, 2000.0, -300.0),
            UnitQuaternion::from_euler_angles(1.0, 0.2, -0.4),
        );
        full.vertices.transform(&pose);
        tags.transform(&pose);
        let split = split_full_tyre(&full, &tags).unwrap();
        let agree = split
            .face_is_inner
            .iter()
            .zip(&truth)
            .filter(|(a, b)| a == b)
            .count();
        let fraction = agree as f64 / truth.len() as f64;
        assert!(fraction > 0.999, "{fraction}");
        assert_eq!(
            split.inner.faces.len() + split.outer.faces.len(),
            full.faces.len()
        );
        assert!(split.inner.vertices.len() <= inner.vertices.len() + 10);
    }

    #[test]
    fn a_mesh_without_a_cavity_is_refused() {
        let profile = circle_profile(300.0, 120.0, 0.6 * std::f64::consts::PI, 50);
        let outer = revolve(&profile, 100, 0.0, true, |_, _| 0.0);
        // One surface only: every face is seen from the cavity, nothing is outer.
        let tags = ring_tags(420.0, 20, 0.0, &[]);
        let err = split_full_tyre(&outer, &tags).unwrap_err();
        assert!(matches!(err, SplitError::NoCavity { .. }), "{err}");
    }
}
