//! Criterion benchmarks of the navigation pipeline's stages after odometry
//! (the paper's Fig. 8 breakdown): the walls' heading correction, the local
//! voxel grid, the local traversability map, the global map fusion, the
//! chamfer and weight update, D* Lite (from scratch on the office, a large
//! repair there, incremental on a 200 m x 200 m level at 5 cm), and
//! waypoint + cue.
//!
//! Inputs are rendered frames of the sample office along a walk, with the
//! true poses (the stages' cost does not depend on where poses come from).
//!
//! Run: `cargo bench -p wayfinder-edge --bench navigation`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Vector2};
use wayfinder_api::{FusionRule, samples};
use wayfinder_edge::building_axes::{HeadingFromWalls, WALL_STEP_PX};
use wayfinder_edge::camera::Intrinsics;
use wayfinder_edge::guidance::{CueConfig, CueGenerator, rotation_to};
use wayfinder_edge::initialisation::GridNormals;
use wayfinder_edge::mapping::chamfer::ChamferMap;
use wayfinder_edge::mapping::global_map::GlobalMap;
use wayfinder_edge::mapping::traversability::{TraversabilityConfig, TraversabilityMap};
use wayfinder_edge::mapping::voxel_map::{VoxelConfig, VoxelMap};
use wayfinder_edge::navigator::NavigatorConfig;
use wayfinder_edge::planning::dstar_lite::{DStarLite, DenseWeights};
use wayfinder_edge::planning::waypoint::{MapView, WaypointConfig, WaypointSelector};
use wayfinder_edge::planning::weights::{PlanningWeights, WeightConfig};
use wayfinder_edge::sim::recording::walk_poses;
use wayfinder_edge::sim::render::{DEPTH_SCALE, RenderSettings, Renderer, RgbdFrame};
use wayfinder_edge::sim::scene::LevelScene;

struct Walk {
    poses: Vec<Isometry3<f64>>,
    depths: Vec<Vec<u16>>,
    size_m: [f64; 2],
}

fn walk(frames: usize) -> Walk {
    let building = samples::load("office").expect("sample").expect("valid");
    let level = LevelScene::new(&building.levels[0]);
    let k = Intrinsics::simulated_fr1();
    let poses = walk_poses(&building, &level, frames).expect("poses");
    let mut renderer = Renderer::new(&level, k);
    let mut frame = RgbdFrame::new(&k);
    let depths = poses
        .iter()
        .enumerate()
        .map(|(i, p)| {
            renderer.render_into(
                p,
                &RenderSettings {
                    seed: 1,
                    frame: i as u64,
                    noisy: true,
                },
                &mut frame,
            );
            frame.depth.clone()
        })
        .collect();
    Walk {
        poses,
        depths,
        size_m: level.size_m,
    }
}

fn mapping(c: &mut Criterion) {
    let w = walk(48);
    let k = Intrinsics::simulated_fr1();
    let scale = DEPTH_SCALE as f64;
    let mut voxels = VoxelMap::new(VoxelConfig::default(), k);
    let mut ltm = TraversabilityMap::new(TraversabilityConfig::default(), &voxels);
    let mut gtm = GlobalMap::new(w.size_m[0], w.size_m[1], 0.05, FusionRule::default());
    let mut weights = PlanningWeights::new(WeightConfig::default(), &gtm);
    let mut chamfer = ChamferMap::new(&gtm, weights.needed_chamfer_cells());
    // Warm the maps along the walk.
    for (p, d) in w.poses.iter().zip(&w.depths) {
        voxels.step(d, scale, p);
        ltm.step(&voxels, d, scale);
        gtm.update(&ltm, None);
        chamfer.update(&gtm);
        weights.update(&gtm, &chamfer);
    }
    let mut i = 0usize;
    let mut next = || {
        i = (i + 1) % w.poses.len();
        i
    };
    c.bench_function("voxel_map_office_frame", |b| {
        b.iter(|| {
            let i = next();
            voxels.step(black_box(&w.depths[i]), scale, &w.poses[i]);
            black_box(voxels.points())
        })
    });
    c.bench_function("walls_heading_office_frame", |b| {
        let walls = HeadingFromWalls::default();
        let mut normals = GridNormals::new(WALL_STEP_PX, &k);
        b.iter(|| {
            let i = next();
            let r = w.poses[i].rotation.to_rotation_matrix();
            let still = Some(&nalgebra::Vector3::zeros());
            black_box(walls.turn(
                &mut normals,
                black_box(&w.depths[i]),
                scale,
                &r,
                still,
                false,
            ))
        })
    });
    // The same through a rolling shutter, the head turning at 60 deg/s:
    // each lattice point is turned back to the middle row's instant.
    c.bench_function("walls_heading_office_frame_rolling_shutter", |b| {
        let walls = HeadingFromWalls::default();
        let rolling = Intrinsics {
            readout_s: wayfinder_edge::camera::CONSUMER_RGBD_READOUT_S,
            ..k
        };
        let mut normals = GridNormals::new(WALL_STEP_PX, &rolling);
        let head = nalgebra::Vector3::new(0.0, -60f64.to_radians(), 0.0);
        b.iter(|| {
            let i = next();
            let r = w.poses[i].rotation.to_rotation_matrix();
            black_box(walls.turn(
                &mut normals,
                black_box(&w.depths[i]),
                scale,
                &r,
                Some(&head),
                false,
            ))
        })
    });
    // The LVGM holds the warm-up's last frame.
    let last = w.depths.len() - 1;
    c.bench_function("traversability_office_frame", |b| {
        b.iter(|| {
            ltm.step(black_box(&voxels), &w.depths[last], scale);
            black_box(ltm.observed().len())
        })
    });
    c.bench_function("global_map_fusion_office_frame", |b| {
        b.iter(|| {
            gtm.update(black_box(&ltm), None);
            black_box(gtm.changed().len())
        })
    });
    // Chamfer + weights on a frame that changes cells: alternate two
    // frames far apart so that each update has work.
    let (a, bb) = (0, w.poses.len() / 2);
    let mut flip = false;
    c.bench_function("chamfer_and_weights_office_frame", |b| {
        b.iter(|| {
            flip = !flip;
            let i = if flip { a } else { bb };
            voxels.step(&w.depths[i], scale, &w.poses[i]);
            ltm.step(&voxels, &w.depths[i], scale);
            gtm.update(&ltm, None);
            chamfer.update(black_box(&gtm));
            weights.update(&gtm, &chamfer);
            black_box(weights.changed().len())
        })
    });

    // Waypoint and cue on the warmed map.
    let start = Vector2::new(w.poses[10].translation.x, w.poses[10].translation.y);
    let goal = Vector2::new(w.poses[40].translation.x, w.poses[40].translation.y);
    let cells = (
        gtm.cell_of(start).expect("inside"),
        gtm.cell_of(goal).expect("inside"),
    );
    // Planned once outside the timing too: the benches below use its
    // path whichever of them run.
    let mut planner = DStarLite::new(gtm.width(), gtm.height());
    planner.reset(cells.0, cells.1).expect("inside");
    planner.compute(&weights).expect("goal");
    let standing = planner.clone();
    c.bench_function("dstar_lite_from_scratch_office", |b| {
        b.iter(|| {
            planner.reset(cells.0, cells.1).expect("inside");
            black_box(planner.compute(&weights).expect("goal"))
        })
    });
    let mut path = Vec::new();
    planner.path_into(&weights, &mut path);

    // A large repair, the kind that sets the closed loop's p99: a wall
    // 1.5 m across the planned path appears 2 m ahead of the user (its
    // cells and a 0.3 m band on each side dearer, as the clearance cost
    // makes them), so the plan must go round it. Each iteration repairs a
    // copy of the planner as it stood before the wall (the copy is made
    // outside the timing).
    use wayfinder_edge::planning::dstar_lite::CellWeights;
    let mut before = DenseWeights::filled(weights.width(), weights.height(), 0);
    for j in 0..weights.height() {
        for i in 0..weights.width() {
            before.set(i, j, weights.weight(i, j));
        }
    }
    let ahead = path[(2.0 / gtm.cell_m()) as usize];
    let behind = path[(2.0 / gtm.cell_m()) as usize - 4];
    let along = Vector2::new(
        ahead.0 as f64 - behind.0 as f64,
        ahead.1 as f64 - behind.1 as f64,
    )
    .normalize();
    let across = Vector2::new(-along.y, along.x);
    let mut after = before.clone();
    let mut wall = Vec::new();
    let half_cells = (0.75 / gtm.cell_m()) as i64;
    let band = (0.3 / gtm.cell_m()) as i64;
    for a in -half_cells..=half_cells {
        for b in -band..=band {
            let p =
                Vector2::new(ahead.0 as f64, ahead.1 as f64) + across * a as f64 + along * b as f64;
            let (i, j) = (p.x.round() as usize, p.y.round() as usize);
            let weight = if b == 0 {
                0
            } else {
                before.weight(i, j).max(4)
            };
            if after.weight(i, j) != weight && before.weight(i, j) != 0 {
                after.set(i, j, weight);
                wall.push((i, j));
            }
        }
    }
    let mut once = standing.clone();
    for &cell in &wall {
        once.cell_changed(&after, cell);
    }
    let stats = once.compute(&after).expect("goal");
    eprintln!(
        "the wall ahead: {} cells changed, {} expanded, {} pushed; cost {:.1} -> {:.1} cells",
        wall.len(),
        stats.expanded,
        stats.pushed,
        standing.start_cost().to_f64(),
        once.start_cost().to_f64()
    );
    c.bench_function("dstar_lite_repair_wall_ahead_office", |b| {
        b.iter_batched(
            || standing.clone(),
            |mut d| {
                for &cell in &wall {
                    d.cell_changed(&after, cell);
                }
                black_box(d.compute(&after).expect("goal"))
            },
            criterion::BatchSize::LargeInput,
        )
    });

    let mut selector = WaypointSelector::new(WaypointConfig::default());
    let alert = NavigatorConfig::default().alert();
    let mut cues = CueGenerator::new(CueConfig::default());
    let mut t = 0.0;
    c.bench_function("waypoint_and_cue_office", |b| {
        b.iter(|| {
            selector.clear();
            let map = MapView {
                gtm: &gtm,
                chamfer: &chamfer,
                weights: &weights,
                alert: &alert,
            };
            selector.select(&map, black_box(&path), start, 0.0, &|_| 0.0);
            t += 1.0 / 30.0;
            if let Some(wp) = selector.current() {
                black_box(cues.steer_predicted(rotation_to(start, 0.0, wp.at), t));
            }
        })
    });
}

fn dstar_incremental(c: &mut Criterion) {
    // A 200 m x 200 m level at 5 cm with a wall every 10 m (a door in
    // each), planned once across; then, per iteration, the user moves one
    // cell and an obstacle 2 m ahead appears or goes (20 cells), and the
    // plan is repaired.
    let n = 4000usize;
    let mut w = DenseWeights::filled(n, n, 1);
    for x in (200..n).step_by(200) {
        for y in 0..n {
            if !(1900..1960).contains(&y) {
                w.set(x, y, 0);
            }
        }
    }
    let mut d = DStarLite::new(n, n);
    let mut start = (100usize, 1930usize);
    d.reset(start, (3900, 1930)).expect("inside");
    d.compute(&w).expect("goal");
    let mut on = false;
    let mut group = c.benchmark_group("dstar_lite_200m_level_5cm");
    group.sample_size(200);
    group.bench_function("incremental_replan", |b| {
        b.iter(|| {
            start.0 = if start.0 >= 150 { 100 } else { start.0 + 1 };
            d.move_start(start).expect("inside");
            on = !on;
            for y in 1920..1940 {
                w.set(start.0 + 40, y, if on { 0 } else { 1 });
                d.cell_changed(&w, (start.0 + 40, y));
            }
            black_box(d.compute(&w).expect("goal"))
        })
    });
    group.finish();
}

criterion_group!(benches, mapping, dstar_incremental);
criterion_main!(benches);
