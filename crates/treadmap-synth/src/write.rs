//! Files in the synth layout (SPEC §5):
//!
//! ```text
//! DIR/reference/{inner.ply, outer.ply, tags.csv, truth.json}
//! DIR/<scenario with : as _>/{inner.ply, tags.csv, outer_measured.ply, outer_truth.ply, truth.json}
//! DIR/<loaded scenario>/obstacle.ply
//! ```
//!
//! Scans are binary little-endian PLY with single-precision coordinates, as photogrammetry
//! and DIC software write them; `outer_truth.ply` keeps double precision and its fields.
//! Everything is written into a hidden staging folder inside `DIR` and moved into place only
//! when the whole run succeeded, replacing folders of the same name; a failed run leaves
//! `DIR` as it was.

use crate::error::SynthError;
use crate::generate::{Case, Reference, SynthOptions, generate_case, generate_reference};
use crate::model::TyreModel;
use crate::scenario::Scenario;
use rayon::prelude::*;
use std::path::Path;
use treadmap::ScalarType;
use treadmap_io::{
    PlyEncoding, StagedOutput, WriteOptions, write_bytes_atomically, write_scan, write_tags,
};

/// Name of the reference's folder.
pub const REFERENCE_FOLDER: &str = "reference";
/// A loaded case's obstacle as a mesh (camera frame).
pub const OBSTACLE_FILE: &str = "obstacle.ply";
/// The tyre's description in the reference folder: what `synth --tyre-spec` reads back, so a
/// built-in tyre's is where another tyre starts from.
pub const TYRE_SPEC_FILE: &str = "tyre.json";

fn scan_options(comment: String) -> WriteOptions {
    WriteOptions {
        ply_encoding: PlyEncoding::BinaryLittleEndian,
        position_type: ScalarType::F32,
        normal_type: ScalarType::F32,
        comments: vec![comment],
        obj_info: Vec::new(),
    }
}

/// The staged output's error as ours.
fn output(e: treadmap_io::StagingError) -> SynthError {
    SynthError::Output {
        path: e.path,
        problem: e.problem,
    }
}

fn output_error(path: &Path, problem: impl std::fmt::Display) -> SynthError {
    SynthError::Output {
        path: path.to_path_buf(),
        problem: problem.to_string(),
    }
}

fn json(path: &Path, value: &impl serde::Serialize) -> Result<(), SynthError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| output_error(path, e))?;
    text.push('\n');
    write_bytes_atomically(path, text.as_bytes())?;
    Ok(())
}

fn make_dir(dir: &Path) -> Result<(), SynthError> {
    std::fs::create_dir_all(dir).map_err(|e| output_error(dir, format!("cannot create: {e}")))
}

/// Writes the reference into `dir` (created if needed).
pub fn write_reference(dir: &Path, reference: &Reference) -> Result<(), SynthError> {
    make_dir(dir)?;
    let t = &reference.truth;
    let comment = format!(
        "treadmap synth reference: {} seed {}, scanner frame, mm",
        t.tyre, t.seed
    );
    write_scan(
        &dir.join("inner.ply"),
        &reference.inner,
        &scan_options(comment.clone()),
    )?;
    write_scan(
        &dir.join("outer.ply"),
        &reference.outer,
        &scan_options(comment),
    )?;
    write_tags(&dir.join("tags.csv"), &reference.tags)?;
    json(&dir.join("truth.json"), &reference.truth)
}

/// Writes a case into `dir` (created if needed).
pub fn write_case(dir: &Path, case: &Case) -> Result<(), SynthError> {
    make_dir(dir)?;
    let t = &case.truth;
    let comment = format!(
        "treadmap synth {} {} seed {}, camera frame, mm",
        t.tyre, t.scenario, t.seed
    );
    write_scan(
        &dir.join("inner.ply"),
        &treadmap::TriangleMesh::from_cloud(case.inner_cloud.clone()),
        &scan_options(comment.clone()),
    )?;
    write_tags(&dir.join("tags.csv"), &case.tags)?;
    write_scan(
        &dir.join("outer_measured.ply"),
        &case.outer_measured,
        &scan_options(comment.clone()),
    )?;
    let mut exact = scan_options(format!("{comment}; exact loaded outer surface"));
    exact.position_type = ScalarType::F64;
    write_scan(&dir.join("outer_truth.ply"), &case.outer_truth, &exact)?;
    if let Some(mesh) = case.obstacle_mesh_in_camera() {
        write_scan(
            &dir.join(OBSTACLE_FILE),
            &mesh,
            &scan_options(format!("{comment}; the obstacle")),
        )?;
    }
    json(&dir.join("truth.json"), &case.truth)
}

/// What one generated folder holds.
#[derive(Clone, Debug, PartialEq)]
pub struct FolderSummary {
    pub folder: String,
    pub files: Vec<&'static str>,
    /// A line for people: points, faces, key truth figures.
    pub description: String,
}

/// Generates the reference and every scenario into `out` (SPEC layout). Cases are built and
/// written in parallel, one folder per task; `on_done` is told about each folder as it is
/// finished. Nothing appears in `out` unless everything succeeded.
pub fn write_suite(
    model: &TyreModel,
    scenarios: &[Scenario],
    options: &SynthOptions,
    seed: u64,
    out: &Path,
    pictures: bool,
    on_done: impl Fn(&FolderSummary) + Sync,
) -> Result<Vec<FolderSummary>, SynthError> {
    options.validate()?;
    let stage = StagedOutput::new(out, ".treadmap-synth-", "the output").map_err(output)?;
    enum Job<'a> {
        Reference,
        Case(&'a Scenario),
    }
    let jobs: Vec<Job> = std::iter::once(Job::Reference)
        .chain(scenarios.iter().map(Job::Case))
        .collect();
    let summaries: Vec<FolderSummary> = jobs
        .par_iter()
        .map(|job| match job {
            Job::Reference => {
                let reference = generate_reference(model, &options.reference, seed)?;
                let dir = stage.path(REFERENCE_FOLDER);
                write_reference(&dir, &reference)?;
                json(&dir.join(TYRE_SPEC_FILE), model.spec())?;
                let mut files = vec![
                    "inner.ply",
                    "outer.ply",
                    "tags.csv",
                    "truth.json",
                    TYRE_SPEC_FILE,
                ];
                if pictures {
                    crate::render::reference_pictures(model, &reference, &dir)?;
                    files.extend(["tread_map.png", "tread_below.png"]);
                }
                let summary = FolderSummary {
                    folder: REFERENCE_FOLDER.into(),
                    files,
                    description: format!(
                        "inner {} triangles, outer {} triangles, {} tags",
                        reference.inner.faces.len(),
                        reference.outer.faces.len(),
                        reference.tags.len()
                    ),
                };
                on_done(&summary);
                Ok(summary)
            }
            Job::Case(scenario) => {
                let case = generate_case(model, scenario, options, seed)?;
                let folder = scenario.folder_name();
                let dir = stage.path(&folder);
                write_case(&dir, &case)?;
                let mut files = vec![
                    "inner.ply",
                    "tags.csv",
                    "outer_measured.ply",
                    "outer_truth.ply",
                    "truth.json",
                ];
                if case.obstacle.is_some() {
                    files.push(OBSTACLE_FILE);
                }
                if pictures {
                    crate::render::case_pictures(model, &case, &dir)?;
                    files.extend([
                        "outer_below.png",
                        "inner_displacement.png",
                        "inner_strain.png",
                    ]);
                }
                let t = &case.truth;
                let summary = FolderSummary {
                    folder,
                    files,
                    description: format!(
                        "{} inner points, {} tags; deflection {:.1} mm, contact {:.0} mm², \
lug compression ≤ {:.2} mm, inner strain ≤ {:.3} %",
                        t.inner_cloud.points,
                        t.tags_visible.len(),
                        t.deflection_reached_mm,
                        t.contact.net_area_mm2,
                        t.lug_compression.max_mm,
                        100.0 * t.inner_strain.max_abs
                    ),
                };
                on_done(&summary);
                Ok(summary)
            }
        })
        .collect::<Result<_, SynthError>>()?;
    stage.finish().map_err(output)?;
    Ok(summaries)
}
