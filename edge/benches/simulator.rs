//! Criterion benchmarks of the simulator's hot stages: rendering an RGB-D
//! frame of the sample office (with and without sensor noise), and the
//! reference queries (ground-truth grid, free path).
//!
//! Run: `cargo bench -p wayfinder-edge --bench simulator`.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;
use wayfinder_api::samples;
use wayfinder_edge::camera::Intrinsics;
use wayfinder_edge::sim::ground_truth::{
    BODY_BAND_M, BODY_RADIUS_M, OccupancyGrid, shortest_free_path,
};
use wayfinder_edge::sim::recording::walk_poses;
use wayfinder_edge::sim::render::{RenderSettings, Renderer, RgbdFrame};
use wayfinder_edge::sim::scene::LevelScene;

fn render(c: &mut Criterion) {
    let building = samples::load("office").expect("sample").expect("valid");
    let level = LevelScene::new(&building.levels[0]);
    let k = Intrinsics::simulated_fr1();
    let poses = walk_poses(&building, &level, 64).expect("poses");
    let mut renderer = Renderer::new(&level, k);
    let mut frame = RgbdFrame::new(&k);
    let mut group = c.benchmark_group("render");
    group.throughput(Throughput::Elements(k.pixel_count() as u64));
    for noisy in [true, false] {
        let name = if noisy {
            "office_640x480_noisy"
        } else {
            "office_640x480_exact"
        };
        let mut i = 0usize;
        group.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 1) % poses.len();
                renderer.render_into(
                    black_box(&poses[i]),
                    &RenderSettings {
                        seed: 1,
                        frame: i as u64,
                        noisy,
                    },
                    &mut frame,
                );
                black_box(frame.depth[1000]);
            })
        });
    }
    group.finish();
}

fn reference(c: &mut Criterion) {
    let building = samples::load("office").expect("sample").expect("valid");
    let level = LevelScene::new(&building.levels[0]);
    c.bench_function("ground_truth_grid_office_5cm", |b| {
        b.iter(|| black_box(OccupancyGrid::of_level(&level, 0.05, BODY_BAND_M)))
    });
    let a = Vector2::from(building.find_poi("Room 101C").expect("poi").at);
    let g = Vector2::from(building.find_poi("Printer room").expect("poi").at);
    let mut group = c.benchmark_group("free_path");
    group.sample_size(10);
    group.bench_function("office_101C_to_printer", |b| {
        b.iter(|| black_box(shortest_free_path(&level, a, g, BODY_RADIUS_M)))
    });
    group.finish();
}

criterion_group!(benches, render, reference);
criterion_main!(benches);
