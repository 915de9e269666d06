//! Apply per frame, the camera's loop: one estimator per map, then frame after frame into
//! the same buffers. The frame is the synthetic agri tyre at plate:30 with the camera's full
//! 300 000-point cloud (the coarse 5 mm reference keeps the setup short; the map grid is the
//! default 1 mm × 1 mm either way). `map_300k_nodes_on_sections` is the chart without its
//! row pass (`apply --nodes-on-sections`), for the pass's cost.
//!
//! ```sh
//! cargo bench -p treadmap-synth --bench apply_frame
//! ```

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use treadmap::apply::{ApplySettings, Estimator, FrameEstimate, Obstacle};
use treadmap::bake::{BakeInput, BakeParams, bake};
use treadmap_synth::generate::{generate_case, generate_reference};
use treadmap_synth::scenario::Scenario;
use treadmap_synth::{SynthOptions, TyreModel, TyreSpec};

/// Points in the camera's cloud of one frame (SPEC §7).
const FRAME_POINTS: usize = 300_000;

fn apply_frame(c: &mut Criterion) {
    let model = TyreModel::new(&TyreSpec::agri()).expect("agri model");
    let mut options = SynthOptions::coarse();
    options.case.measurement.inner_points = FRAME_POINTS;
    let reference = generate_reference(&model, &options.reference, 1).expect("reference");
    let map = bake(
        BakeInput {
            inner: &reference.inner,
            outer: &reference.outer,
            tags: &reference.tags,
        },
        &BakeParams::default(),
    )
    .expect("bake")
    .map;
    let scenario = Scenario::parse("plate:30").expect("scenario");
    let case = generate_case(&model, &scenario, &options, 1).expect("case");
    let cloud = case.inner_cloud.positions.clone();

    let mut group = c.benchmark_group("apply_frame");
    group.sample_size(20);
    for (name, refine, row_strain) in [
        ("map_300k", true, true),
        ("map_300k_no_refine", false, true),
        ("map_300k_nodes_on_sections", true, false),
    ] {
        let mut settings = ApplySettings {
            row_strain,
            ..ApplySettings::default()
        };
        if !refine {
            settings.refine = None;
        }
        let estimator = Estimator::new(&map, None, settings).expect("estimator");
        bench_frames(&mut group, name, estimator, &cloud, &case.tags);
    }
    // The same frame pressed onto the plate it stands on: as a plane, and as the mesh
    // `synth` writes (`obstacle.ply`, two triangles).
    let camera_from_wheel = case.wheel_from_camera.inverse();
    let plate = case
        .obstacle
        .as_ref()
        .expect("a loaded case")
        .transformed(&camera_from_wheel);
    let plate_mesh = treadmap_synth::obstacle_mesh::obstacle_mesh(
        &plate,
        &(camera_from_wheel * treadmap::Point::origin()),
    );
    let plane = match &plate {
        treadmap_synth::obstacle::Obstacle::Plate { plane } => {
            treadmap::geometry::Plane::from_coefficients(plane.coefficients()).expect("plane")
        }
        other => panic!("plate:30 stands on a plate, not {other:?}"),
    };
    for (name, obstacle) in [
        ("map_300k_plate_plane", Obstacle::Plane(plane)),
        ("map_300k_plate_mesh", Obstacle::from_mesh(&plate_mesh)),
    ] {
        let mut estimator =
            Estimator::new(&map, None, ApplySettings::default()).expect("estimator");
        estimator.set_obstacle(Some(obstacle));
        bench_frames(&mut group, name, estimator, &cloud, &case.tags);
    }
    group.finish();
}

/// The frame loop: `estimator` estimating the same frame into the same buffers.
fn bench_frames(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    mut estimator: Estimator,
    cloud: &[treadmap::Point],
    tags: &treadmap::TagSet,
) {
    let mut frame = FrameEstimate::default();
    group.bench_function(name, |b| {
        b.iter(|| {
            estimator
                .estimate_into(black_box(cloud), tags, &mut frame)
                .expect("estimate");
            black_box(frame.outer.len())
        })
    });
}

criterion_group! {
    name = benches;
    // criterion's plotters backend panicked here on this machine; the numbers are what count.
    config = Criterion::default().without_plots();
    targets = apply_frame
}
criterion_main!(benches);
