/// Why a contact patch could not be measured. Messages say what to change; the caller adds the
/// file name.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ContactError {
    #[error("{points} points are too few for a surface (at least 3 not on a line are needed)")]
    TooFewPoints { points: usize },
    #[error(
        "no plane has the estimate on one side and part of it within {tolerance_mm} mm \
(best candidate: {best_inliers} of {sample} sampled points); is this the loaded region of a \
tyre? Pass the obstacle with --plane A,B,C,D, or a larger --tolerance"
    )]
    NoPlaneFound {
        tolerance_mm: f64,
        best_inliers: usize,
        sample: usize,
    },
    #[error(
        "no part of the estimate is within {tolerance_mm} mm of the plane (the closest is \
{closest_mm:.3} mm away); check --plane (it must be in the estimate's frame, in mm)"
    )]
    NothingNearPlane { closest_mm: f64, tolerance_mm: f64 },
    #[error(
        "the plane cuts through the estimate: {above_percent:.1} % of it lies on one side and \
{beyond_percent:.1} % on the other, more than {tolerance_mm} mm away; an obstacle has the whole \
tyre on one side (check --plane, or use --plane auto)"
    )]
    TyreOnBothSides {
        above_percent: f64,
        beyond_percent: f64,
        tolerance_mm: f64,
    },
    #[error(
        "the estimate cannot be triangulated in the plane (its {points} points project onto a \
line or a point)"
    )]
    CannotTriangulate { points: usize },
    #[error(
        "the footprint raster would need {cells} cells at {resolution_mm} mm; use a coarser \
--resolution"
    )]
    RasterTooLarge { cells: u64, resolution_mm: f64 },
}

/// Why a scanned print could not be used. The caller adds the file name.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum PrintError {
    #[error("the image has no pixels")]
    Empty,
    #[error(
        "there is no print on it: the image is uniform (grey levels {low:.3} … {high:.3} of 1)"
    )]
    Uniform { low: f64, high: f64 },
    #[error(
        "there is no print on it: ink and paper differ by only {contrast:.3} of full scale after \
automatic thresholding (at least {min_contrast} is needed); is this the right scan?"
    )]
    NoContrast { contrast: f64, min_contrast: f64 },
    #[error(
        "there is no print on it: after removing specks under {speck_mm2} mm² no ink is left \
(check --print-dpi: at {dpi} dpi a pixel is {pixel_mm:.3} mm)"
    )]
    NoInk {
        speck_mm2: f64,
        dpi: f64,
        pixel_mm: f64,
    },
    #[error("the estimated footprint is empty, so there is nothing to align the print to")]
    NoFootprint,
    #[error(
        "no ink lies near the estimated footprint however the print is placed ({regions} blobs, \
{stray_mm2:.0} mm², all farther than the margin from its outline); is this the print of this \
contact, and is --print-dpi right?"
    )]
    NoInkNearFootprint { stray_mm2: f64, regions: usize },
}
