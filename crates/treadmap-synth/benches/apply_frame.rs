//! Apply per frame, the camera's loop: one estimator per map, then frame after frame into
//! the same buffers. The frame is the synthetic agri tyre at plate:30 with the camera's full
//! 300 000-point cloud (the coarse 5 mm reference keeps the setup short; the map grid is the
//! default 1 mm × 1 mm either way). `map_300k_nodes_on_sections` is the chart without its
//! row pass (`apply --nodes-on-sections`), for the pass's cost, and `map_300k_nodes_2mm` the
//! default frame on a map baked with nodes 2 mm apart (`bake --du 2 --dv 2`), and
//! `map_300k_neutral` on a map baked on the neutral surface (`bake --neutral-offset 3`);
//! the `_chart_at_map_nodes` rows find the chart at the map's 1 mm nodes (`apply
//! --chart-spacing 0`) instead of at 2 mm carried to them (the default).
//! `map_300k_side_by_side` and `shell_300k_side_by_side` are the default frames estimated one
//! to a core, as `apply --frames` estimates a list: their time is a frame's share of a batch.
//!
//! `shell_frame` is the shell method's frame at full size: the `synth` default reference
//! (1.5 mm edges, a million vertices to carry, of which the view holds a seventh) and the
//! same 300 000-point plate:30 frame, meshed as `apply --method shell` writes it, without an
//! obstacle and on the plate (as a plane, with the pressed lugs' walls bulging).
//!
//! ```sh
//! cargo bench -p treadmap-synth --bench apply_frame
//! ```

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, criterion_group, criterion_main};
use rayon::prelude::*;
use std::hint::black_box;
use treadmap::apply::{ApplySettings, Estimator, FrameEstimate, Method, Obstacle};
use treadmap::bake::{BakeInput, BakeParams, ThicknessMap, bake};
use treadmap_synth::generate::{generate_case, generate_reference};
use treadmap_synth::scenario::Scenario;
use treadmap_synth::{Case, Reference, SynthOptions, TyreModel, TyreSpec};

/// Points in the camera's cloud of one frame (SPEC §7).
const FRAME_POINTS: usize = 300_000;
/// Node spacing of the coarser map benched beside the default 1 mm one (mm).
const COARSE_NODES_MM: f64 = 2.0;

fn bake_map(reference: &Reference, params: &BakeParams) -> ThicknessMap {
    bake(
        BakeInput {
            inner: &reference.inner,
            outer: &reference.outer,
            tags: &reference.tags,
        },
        params,
    )
    .expect("bake")
    .map
}

/// The synthetic agri plate:30 frame of [`FRAME_POINTS`] points made with `options`, the
/// reference scan it was loaded from and the map baked from that.
struct PlateFrame {
    reference: Reference,
    map: ThicknessMap,
    case: Case,
}

fn plate_30_frame(mut options: SynthOptions) -> PlateFrame {
    let model = TyreModel::new(&TyreSpec::agri()).expect("agri model");
    options.case.measurement.inner_points = FRAME_POINTS;
    let reference = generate_reference(&model, &options.reference, 1).expect("reference");
    let map = bake_map(&reference, &BakeParams::default());
    let scenario = Scenario::parse("plate:30").expect("scenario");
    let case = generate_case(&model, &scenario, &options, 1).expect("case");
    PlateFrame {
        reference,
        map,
        case,
    }
}

fn apply_frame(c: &mut Criterion) {
    let PlateFrame {
        map,
        case,
        reference,
    } = plate_30_frame(SynthOptions::coarse());
    let cloud = case.inner_cloud.positions.clone();

    let mut group = c.benchmark_group("apply_frame");
    group.sample_size(20);
    // `map_300k_chart_at_map_nodes`: the chart found at the map's 1 mm nodes themselves, as
    // before the chart was found at the cloud's 2 mm and carried to them (`fine_nodes`).
    let carried = ApplySettings::default().chart_spacing_mm;
    for (name, refine, row_strain, chart_spacing_mm) in [
        ("map_300k", true, true, carried),
        ("map_300k_chart_at_map_nodes", true, true, 0.0),
        ("map_300k_no_refine", false, true, carried),
        ("map_300k_nodes_on_sections", true, false, carried),
    ] {
        let mut settings = ApplySettings {
            row_strain,
            chart_spacing_mm,
            ..ApplySettings::default()
        };
        if !refine {
            settings.refine = None;
        }
        let estimator = Estimator::new(&map, None, settings).expect("estimator");
        bench_frames(&mut group, name, estimator, &cloud, &case.tags, false);
    }
    // The same frame on a map of nodes 2 mm apart (`bake --du 2 --dv 2`): a quarter of the
    // nodes, for what the node grid costs.
    let mut coarse_nodes = BakeParams::default();
    (coarse_nodes.chart.du, coarse_nodes.chart.dv) = (COARSE_NODES_MM, COARSE_NODES_MM);
    let coarse_map = bake_map(&reference, &coarse_nodes);
    let estimator = Estimator::new(&coarse_map, None, ApplySettings::default()).expect("estimator");
    bench_frames(
        &mut group,
        "map_300k_nodes_2mm",
        estimator,
        &cloud,
        &case.tags,
        false,
    );
    // The same frame on a map baked on the neutral surface (`bake --neutral-offset`, the
    // generator's depth): the rows are measured there, each valid node moved along its normal
    // as the row pass reads it, on a node grid about 4 % larger (the neutral surface is).
    let mut neutral = BakeParams::default();
    neutral.chart.neutral_offset_mm = TyreSpec::agri().thickness.neutral_depth_mm;
    let neutral_map = bake_map(&reference, &neutral);
    let estimator =
        Estimator::new(&neutral_map, None, ApplySettings::default()).expect("estimator");
    bench_frames(
        &mut group,
        "map_300k_neutral",
        estimator,
        &cloud,
        &case.tags,
        false,
    );
    // The same frame pressed onto the plate it stands on: as a plane, and as the mesh
    // `synth` writes (`obstacle.ply`, two triangles).
    let plate_mesh = case.obstacle_mesh_in_camera().expect("a loaded case");
    let plane = plate_plane(&case);
    for (name, obstacle) in [
        ("map_300k_plate_plane", Obstacle::Plane(plane)),
        ("map_300k_plate_mesh", Obstacle::from_mesh(&plate_mesh)),
    ] {
        let mut estimator =
            Estimator::new(&map, None, ApplySettings::default()).expect("estimator");
        estimator.set_obstacle(Some(obstacle));
        bench_frames(&mut group, name, estimator, &cloud, &case.tags, false);
    }
    // The default frame, one to a core (as `apply --frames` estimates a list).
    let estimator = Estimator::new(&map, None, ApplySettings::default()).expect("estimator");
    bench_side_by_side(
        &mut group,
        "map_300k_side_by_side",
        &estimator,
        &cloud,
        &case.tags,
        false,
    );
    group.finish();
}

/// The frame loop: `estimator` estimating the same frame into the same buffers, and with
/// `meshed` making each frame's mesh too (what the shell method's frame is for).
fn bench_frames(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    mut estimator: Estimator,
    cloud: &[treadmap::Point],
    tags: &treadmap::TagSet,
    meshed: bool,
) {
    let mut frame = FrameEstimate::default();
    group.bench_function(name, |b| {
        b.iter(|| {
            estimator
                .estimate_into(black_box(cloud), tags, &mut frame)
                .expect("estimate");
            if meshed {
                black_box(estimator.mesh_of(&frame).mesh.vertices.len())
            } else {
                black_box(frame.nodes.outer.len())
            }
        })
    });
}

/// Frames side by side: as many as rayon has threads, each on its own clone of `estimator`
/// and its own copy of the cloud (as a frame list's frames are). The time is the batch's
/// divided by its frames, what a frame costs at that throughput.
fn bench_side_by_side(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    estimator: &Estimator,
    cloud: &[treadmap::Point],
    tags: &treadmap::TagSet,
    meshed: bool,
) {
    let mut workers: Vec<(Estimator, FrameEstimate, Vec<treadmap::Point>)> = (0
        ..rayon::current_num_threads())
        .map(|_| (estimator.clone(), FrameEstimate::default(), cloud.to_vec()))
        .collect();
    let side_by_side = workers.len() as u32;
    group.bench_function(name, |b| {
        b.iter_custom(|batches| {
            let clock = std::time::Instant::now();
            for _ in 0..batches {
                workers
                    .par_iter_mut()
                    .for_each(|(estimator, frame, cloud)| {
                        estimator
                            .estimate_into(black_box(cloud), tags, frame)
                            .expect("estimate");
                        if meshed {
                            black_box(estimator.mesh_of(frame).mesh.vertices.len());
                        }
                    });
            }
            clock.elapsed() / side_by_side
        })
    });
}

fn shell_frame(c: &mut Criterion) {
    let PlateFrame {
        reference,
        map,
        case,
    } = plate_30_frame(SynthOptions::default());
    let cloud = case.inner_cloud.positions.clone();
    let plate = plate_plane(&case);
    let settings = ApplySettings {
        method: Method::Shell,
        ..ApplySettings::default()
    };
    let mut group = c.benchmark_group("shell_frame");
    group.sample_size(10);
    let chart_at_map_nodes = ApplySettings {
        chart_spacing_mm: 0.0,
        ..settings.clone()
    };
    for (name, obstacle, settings) in [
        ("shell_300k", None, &settings),
        ("shell_300k_chart_at_map_nodes", None, &chart_at_map_nodes),
        (
            "shell_300k_plate_plane",
            Some(Obstacle::Plane(plate)),
            &settings,
        ),
    ] {
        let mut estimator =
            Estimator::new(&map, Some(&reference.outer), settings.clone()).expect("estimator");
        estimator.set_obstacle(obstacle);
        bench_frames(&mut group, name, estimator, &cloud, &case.tags, true);
    }
    let estimator =
        Estimator::new(&map, Some(&reference.outer), settings.clone()).expect("estimator");
    bench_side_by_side(
        &mut group,
        "shell_300k_side_by_side",
        &estimator,
        &cloud,
        &case.tags,
        true,
    );
    group.finish();
}

/// The plate a loaded case stands on, in its camera frame.
fn plate_plane(case: &treadmap_synth::Case) -> treadmap::geometry::Plane {
    let camera_from_wheel = case.wheel_from_camera.inverse();
    let plate = case
        .obstacle
        .as_ref()
        .expect("a loaded case")
        .transformed(&camera_from_wheel);
    match &plate {
        treadmap_synth::obstacle::Obstacle::Plate { plane } => {
            treadmap::geometry::Plane::from_coefficients(plane.coefficients()).expect("plane")
        }
        other => panic!("{} stands on {other:?}, not a plate", case.scenario),
    }
}

criterion_group! {
    name = benches;
    // criterion's plotters backend panicked here on this machine; the numbers are what count.
    config = Criterion::default().without_plots();
    targets = apply_frame, shell_frame
}
criterion_main!(benches);
