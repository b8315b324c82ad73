//! Criterion benchmarks of the odometry's stages on two real frames of the
//! shared TUM fr1/rpy excerpt (`../shared/data/tum-fr1-rpy`), one core:
//! grey conversion, pyramid, FAST, features (FAST + buckets + depth + descriptors), the
//! initial rotation, and the whole step (match, clique, Horn, refinement);
//! and on synthetic matches: the clique, Horn and the refinement.
//!
//! Run: `cargo bench -p wayfinder-edge --bench odometry`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::{Isometry3, Point3, Rotation3, Vector2, Vector3};
use wayfinder_edge::absolute_orientation::horn;
use wayfinder_edge::camera::Intrinsics;
use wayfinder_edge::odometry::clique::CliqueFinder;
use wayfinder_edge::odometry::features::{FeatureConfig, FeatureDetector, FrameFeatures};
use wayfinder_edge::odometry::initial_rotation::RotationTemplate;
use wayfinder_edge::odometry::refine::{Correspondence, Pinhole, refine};
use wayfinder_edge::odometry::{OdometryConfig, VisualOdometry};
use wayfinder_edge::tum::Sequence;
use wayfinder_edge::vision::fast;
use wayfinder_edge::vision::image::{Gray, Pyramid, gray_from_rgb_into};

/// Decoded RGB and depth of a few frames.
type Frames = Vec<(Vec<u8>, Vec<u16>)>;

fn frames() -> (Intrinsics, Frames) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/tum-fr1-rpy");
    let seq = Sequence::open(&dir).expect("the shared TUM excerpt is needed for this benchmark");
    let k = Intrinsics::FR1;
    let frames = seq.frames[..8]
        .iter()
        .map(|p| {
            let (rgb, depth) = wayfinder_edge::replay::load_rgbd(&seq, p, &k).expect("decodes");
            (rgb.into_raw(), depth)
        })
        .collect();
    (k, frames)
}

fn stages(c: &mut Criterion) {
    let (k, frames) = frames();
    let (w, h) = (k.width as usize, k.height as usize);
    let mut gray = Gray::new(w, h);
    gray_from_rgb_into(&frames[0].0, &mut gray);
    let mut g = c.benchmark_group("odometry");
    g.throughput(Throughput::Elements((w * h) as u64));

    g.bench_function("grey_640x480", |b| {
        b.iter(|| gray_from_rgb_into(black_box(&frames[0].0), &mut gray))
    });

    let mut pyramid = Pyramid::new(w, h, 4);
    g.bench_function("pyramid_640x480", |b| {
        b.iter(|| pyramid.build(black_box(&gray)))
    });

    pyramid.build(&gray);
    let (mut scores, mut corners) = (Vec::new(), Vec::new());
    g.bench_function("fast9_level0_t10", |b| {
        b.iter(|| {
            corners.clear();
            fast::detect_into(
                black_box(&pyramid.levels[0]),
                10,
                5,
                &mut scores,
                &mut corners,
            );
        })
    });

    let mut detector = FeatureDetector::new(FeatureConfig::default(), k);
    let mut ff = FrameFeatures::new(w, h);
    detector.pyramid_into(&frames[0].0, &mut ff);
    for _ in 0..20 {
        detector.features_into(&frames[0].1, 5000.0, &mut ff); // adapt thresholds
    }
    g.bench_function("features_all_levels", |b| {
        b.iter(|| detector.features_into(black_box(&frames[0].1), 5000.0, &mut ff))
    });

    let s = 8.0;
    let mut template =
        RotationTemplate::new(w / 8, h / 8, (k.fx / s, k.fy / s), (k.cx / s, k.cy / s));
    let mut next = Pyramid::new(w, h, 4);
    let mut g1 = Gray::new(w, h);
    gray_from_rgb_into(&frames[1].0, &mut g1);
    next.build(&g1);
    g.bench_function("initial_rotation_80x60", |b| {
        b.iter(|| {
            template.set_reference(&pyramid.levels[3]);
            black_box(template.estimate(&next.levels[3], Rotation3::identity(), 8))
        })
    });

    let mut vo = VisualOdometry::new(OdometryConfig::default(), k);
    let mut i = 0;
    let mut t_s = 0.0;
    g.bench_function("whole_step", |b| {
        b.iter(|| {
            i = (i + 1) % frames.len();
            t_s += 1.0 / 30.0;
            black_box(vo.step(t_s, &frames[i].0, &frames[i].1, 5000.0, None))
        })
    });
    g.finish();
}

/// Synthetic matches: `inliers` moved rigidly, `outliers` displaced.
fn synthetic_matches(
    inliers: usize,
    outliers: usize,
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>, Isometry3<f64>) {
    let motion = Isometry3::new(
        Vector3::new(0.02, -0.01, 0.03),
        Vector3::new(0.01, 0.02, -0.01),
    );
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for i in 0..inliers + outliers {
        let f = i as f64;
        let p = Vector3::new(
            (f * 0.37).sin() * 1.5,
            (f * 0.91).cos(),
            1.0 + (f * 0.13) % 3.0,
        );
        let q = (motion * Point3::from(p)).coords;
        a.push(p);
        b.push(if i < inliers {
            q
        } else {
            q + Vector3::new(0.3, -0.2, 0.25 * (f * 1.7).sin())
        });
    }
    (a, b, motion)
}

fn geometry(c: &mut Criterion) {
    let mut g = c.benchmark_group("odometry_geometry");
    let (a, b, motion) = synthetic_matches(400, 200);
    let mut finder = CliqueFinder::with_capacity(600);
    let mut clique = Vec::new();
    g.bench_function("clique_600_matches", |bch| {
        bch.iter(|| finder.find(black_box(&a), black_box(&b), 0.1, &mut clique))
    });
    g.bench_function("horn_400_pairs", |bch| {
        bch.iter(|| black_box(horn(a[..400].iter().zip(&b[..400]))))
    });
    let cam = Pinhole {
        f: (517.3, 516.5),
        c: (318.6, 255.3),
    };
    let project = |p: &Vector3<f64>| {
        Vector2::new(cam.f.0 * p.x / p.z + cam.c.0, cam.f.1 * p.y / p.z + cam.c.1)
    };
    let corr: Vec<Correspondence> = a[..400]
        .iter()
        .zip(&b[..400])
        .map(|(p, q)| Correspondence {
            ref_point: *p,
            cur_point: *q,
            ref_px: project(p),
            cur_px: project(q),
        })
        .collect();
    let inliers: Vec<usize> = (0..400).collect();
    g.bench_function("refine_400_inliers_6_iterations", |bch| {
        bch.iter(|| {
            let mut m = motion * Isometry3::new(Vector3::new(0.01, 0.0, 0.0), Vector3::zeros());
            black_box(refine(&mut m, &corr, &inliers, &cam, 6))
        })
    });
    g.finish();
}

criterion_group!(benches, stages, geometry);
criterion_main!(benches);
