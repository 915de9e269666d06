use nalgebra::Point2;

/// A cross-section curve: points in order along the curve (mm, in the section plane).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curve2 {
    pub points: Vec<Point2<f64>>,
}

impl Curve2 {
    pub fn new(points: Vec<Point2<f64>>) -> Self {
        Curve2 { points }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Length of the polyline through the points (mm).
    pub fn polyline_length(&self) -> f64 {
        self.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
    }
}
