//! The per-node results of a frame, as the chart finds them and the frame hands them on.
//!
//! The deformed chart, the carrying to finer nodes and the frame's estimate all hold the same
//! eight per-node vectors, and each of their parallel passes writes all eight row by row.
//! Kept together here, a pass takes one [`NodeSlices`] per task instead of zipping eight
//! vectors, and the estimator hands a frame its chart's results in one swap.

use crate::geometry::{Point, Vector};
use rayon::prelude::*;
use std::ops::Range;

/// Per-node results, row-major (`columns` nodes per station). Like every field but `valid`
/// and `thickness`, a node's values are only meaningful where it is `valid`: the frame loop
/// does not spend time clearing the rest, which hold whatever an earlier frame left.
#[derive(Clone, Debug, Default)]
pub struct NodeBuffers {
    /// Inner surface node (mm).
    pub inner: Vec<Point>,
    /// The node offset along its normal by its thickness: the outer surface (mm).
    pub outer: Vec<Point>,
    /// Unit surface normal, inner → outer (the u × v direction of the grid).
    pub normals: Vec<Vector>,
    /// Thickness applied at the node (mm; NaN where none).
    pub thickness: Vec<f32>,
    /// Whether the node is part of the estimate (on measured or bridged surface).
    pub valid: Vec<bool>,
    /// A bridged gap: no points in the node's grid cell.
    pub bridged: Vec<bool>,
    /// The node lies beyond a hole its section was carried over (its arc length from the
    /// centreline rests on the bridge across the hole).
    pub beyond_hole: Vec<bool>,
    /// RMS residual of the cloud in the node's grid cell (mm; NaN in bridged gaps).
    pub quality: Vec<f32>,
}

impl NodeBuffers {
    pub fn len(&self) -> usize {
        self.inner.len()
    }

    pub fn is_empty(&self) -> bool {
        self.inner.is_empty()
    }

    /// `n` nodes; the ones added are not valid and have no thickness.
    pub fn resize(&mut self, n: usize) {
        self.inner.resize(n, Point::origin());
        self.outer.resize(n, Point::origin());
        self.normals.resize(n, Vector::zeros());
        self.thickness.resize(n, f32::NAN);
        self.valid.resize(n, false);
        self.bridged.resize(n, false);
        self.beyond_hole.resize(n, false);
        self.quality.resize(n, f32::NAN);
    }

    /// All eight vectors in chunks of `chunk` nodes, for a parallel pass.
    pub(crate) fn par_chunks_mut(
        &mut self,
        chunk: usize,
    ) -> impl IndexedParallelIterator<Item = NodeSlices<'_>> {
        self.inner
            .par_chunks_mut(chunk)
            .zip(self.outer.par_chunks_mut(chunk))
            .zip(self.normals.par_chunks_mut(chunk))
            .zip(self.thickness.par_chunks_mut(chunk))
            .zip(self.valid.par_chunks_mut(chunk))
            .zip(self.bridged.par_chunks_mut(chunk))
            .zip(self.beyond_hole.par_chunks_mut(chunk))
            .zip(self.quality.par_chunks_mut(chunk))
            .map(
                |(
                    ((((((inner, outer), normals), thickness), valid), bridged), beyond_hole),
                    quality,
                )| NodeSlices {
                    inner,
                    outer,
                    normals,
                    thickness,
                    valid,
                    bridged,
                    beyond_hole,
                    quality,
                },
            )
    }
}

/// One run of nodes of a [`NodeBuffers`], to write.
pub(crate) struct NodeSlices<'a> {
    pub inner: &'a mut [Point],
    pub outer: &'a mut [Point],
    pub normals: &'a mut [Vector],
    pub thickness: &'a mut [f32],
    pub valid: &'a mut [bool],
    pub bridged: &'a mut [bool],
    pub beyond_hole: &'a mut [bool],
    pub quality: &'a mut [f32],
}

impl NodeSlices<'_> {
    pub fn len(&self) -> usize {
        self.inner.len()
    }

    /// The nodes in `range` of this run.
    pub fn range(&mut self, range: Range<usize>) -> NodeSlices<'_> {
        NodeSlices {
            inner: &mut self.inner[range.clone()],
            outer: &mut self.outer[range.clone()],
            normals: &mut self.normals[range.clone()],
            thickness: &mut self.thickness[range.clone()],
            valid: &mut self.valid[range.clone()],
            bridged: &mut self.bridged[range.clone()],
            beyond_hole: &mut self.beyond_hole[range.clone()],
            quality: &mut self.quality[range],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_every_node_once_in_order() {
        let mut nodes = NodeBuffers::default();
        nodes.resize(10);
        nodes
            .par_chunks_mut(4)
            .enumerate()
            .for_each(|(chunk, mut run)| {
                let len = run.len();
                let tail = run.range(1..len);
                for (k, q) in tail.quality.iter_mut().enumerate() {
                    *q = (chunk * 4 + k + 1) as f32;
                }
                run.quality[0] = (chunk * 4) as f32;
                run.valid.fill(true);
            });
        assert_eq!(nodes.quality, (0..10).map(|k| k as f32).collect::<Vec<_>>());
        assert!(nodes.valid.iter().all(|&v| v));
        assert!(nodes.thickness.iter().all(|t| t.is_nan()));
    }
}
