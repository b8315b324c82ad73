//! Integration tests of the `wayfinder-edge` binary and of per-frame
//! allocation.
//!
//! The global allocator counts allocations per thread, so the zero-allocation
//! test is not disturbed by tests running on other threads.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::process::Command;

use nalgebra::Vector3;
use wayfinder_api::samples;
use wayfinder_edge::camera::{Intrinsics, Mount, world_from_camera};
use wayfinder_edge::sim::recording::walk_poses;
use wayfinder_edge::sim::render::{RenderSettings, Renderer, RgbdFrame};
use wayfinder_edge::sim::scene::LevelScene;
use wayfinder_edge::tum;

struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged; the only
// addition is a thread-local counter with a const initialiser and no
// destructor, which never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as our caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as our caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as our caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn rendering_allocates_nothing_per_frame_after_warm_up() {
    let building = samples::load("office").expect("sample").expect("valid");
    let level = LevelScene::new(&building.levels[0]);
    let k = Intrinsics::simulated_fr1();
    let poses = walk_poses(&building, &level, 40).expect("poses");
    let mut renderer = Renderer::new(&level, k);
    let mut frame = RgbdFrame::new(&k);
    for p in poses.iter().take(5) {
        renderer.render_into(
            p,
            &RenderSettings {
                seed: 1,
                frame: 0,
                noisy: true,
            },
            &mut frame,
        );
    }
    let before = allocations();
    for (i, p) in poses.iter().enumerate() {
        renderer.render_into(
            p,
            &RenderSettings {
                seed: 1,
                frame: i as u64,
                noisy: true,
            },
            &mut frame,
        );
    }
    assert_eq!(
        allocations() - before,
        0,
        "allocations over {} frames",
        poses.len()
    );
    assert!(frame.depth_coverage() > 0.3, "the frames show something");
}

fn edge() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wayfinder-edge"))
}

/// Runs the binary; returns (success, stdout, stderr).
fn run(args: &[&str]) -> (bool, String, String) {
    let out = edge().args(args).output().expect("binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn read_depth_png(path: &Path) -> image::ImageBuffer<image::Luma<u16>, Vec<u16>> {
    match image::open(path).expect("depth PNG decodes") {
        image::DynamicImage::ImageLuma16(img) => img,
        other => panic!("depth PNG must be 16-bit grey, got {:?}", other.color()),
    }
}

#[test]
fn a_folder_named_like_a_sample_does_not_hide_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::create_dir(dir.path().join("office")).expect("a folder named office");
    let render = |building: &str| {
        edge()
            .current_dir(dir.path())
            .args([
                "render",
                "--building",
                building,
                "--at",
                "2,2,0",
                "--out",
                "view",
            ])
            .output()
            .expect("binary runs")
    };
    let out = render("office");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A folder that is no sample's name is named as a folder.
    std::fs::create_dir(dir.path().join("plans")).expect("another folder");
    let out = render("plans");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("plans is a folder, not a building file"),
        "{stderr}"
    );
}

#[test]
fn render_writes_tum_depth_rgb_and_pose() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("view");
    // In the mobility course's first leg, looking east along the corridor.
    let (ok, stdout, stderr) = run(&[
        "render",
        "--building",
        "mobility-course",
        "--at",
        "1.2,1.4,0",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("rendered"), "{stdout}");
    let rgb = image::open(out.join("rgb.png")).expect("rgb decodes");
    assert_eq!((rgb.width(), rgb.height()), (640, 480));
    assert_eq!(rgb.color(), image::ColorType::Rgb8);
    let depth = read_depth_png(&out.join("depth.png"));
    // Cross-check against the exact ray caster: on a grid of pixels, the
    // rendered depth matches the ray's hit within the noise model (edges,
    // where lateral noise picks the neighbouring surface, aside).
    let building = samples::load("mobility-course")
        .expect("sample")
        .expect("valid");
    let level = LevelScene::new(&building.levels[0]);
    let k = Intrinsics::simulated_fr1();
    let pose = world_from_camera(
        Vector3::new(1.2, 1.4, 1.6),
        0.0,
        Mount::default().pitch_down_rad,
        0.0,
    );
    let noise = wayfinder_edge::sim::depth_noise::KinectNoise::default();
    let (mut agree, mut compared) = (0, 0);
    for v in (10..480).step_by(40) {
        for u in (10..640).step_by(40) {
            let ray = Vector3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
            let Some(hit) = level.cast_ray(&pose.translation.vector, &(pose.rotation * ray), 20.0)
            else {
                continue;
            };
            let z = hit.t_m / ray.norm();
            let d = depth.get_pixel(u, v).0[0] as f64 / 5000.0;
            if !(0.5..4.3).contains(&z) || d == 0.0 {
                continue;
            }
            compared += 1;
            if (d - z).abs() < 4.0 * noise.axial_sigma_m(z as f32, 1.2) as f64 + 0.002 {
                agree += 1;
            }
        }
    }
    assert!(compared > 100, "compared {compared} pixels");
    assert!(
        agree as f64 >= 0.95 * compared as f64,
        "{agree} of {compared} pixels agree with the ray caster"
    );
    let poses = tum::read_trajectory(&out.join("pose.txt")).expect("pose parses");
    let expected = world_from_camera(Vector3::new(1.2, 1.4, 1.6), 0.0, 15f64.to_radians(), 0.0);
    assert!((poses[0].1.translation.vector - expected.translation.vector).norm() < 1e-6);
    assert!(poses[0].1.rotation.angle_to(&expected.rotation) < 1e-6);
}

fn assert_one_line_error(args: &[&str], needle: &str) {
    let (ok, _, stderr) = run(args);
    assert!(!ok, "{args:?} must fail");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one error line for {args:?}, got: {stderr}");
    assert!(
        lines[0].starts_with("error: ") && lines[0].contains(needle),
        "{args:?}: {stderr}"
    );
}

#[test]
fn bad_input_gets_one_clear_error_line_and_a_failing_exit() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("x");
    let out = out.to_str().expect("utf-8");
    assert_one_line_error(
        &[
            "record",
            "--building",
            "office",
            "--from",
            "Room 999",
            "--to",
            "Printer room",
            "--out",
            out,
        ],
        "--from \"Room 999\": no such POI",
    );
    assert_one_line_error(
        &[
            "render",
            "--building",
            "/no/such/file.json",
            "--at",
            "1,1,0",
            "--out",
            out,
        ],
        "no such file",
    );
    assert_one_line_error(
        &[
            "render",
            "--building",
            "office",
            "--at",
            "1,one,0",
            "--out",
            out,
        ],
        "Y \"one\" is not a number",
    );
    assert_one_line_error(
        &[
            "render",
            "--building",
            "office",
            "--at",
            "100,1,0",
            "--out",
            out,
        ],
        "lies outside level 0",
    );
    assert_one_line_error(
        &[
            "record",
            "--building",
            "office",
            "--from",
            "101C",
            "--to",
            "Printer room",
            "--speed",
            "9",
            "--out",
            out,
        ],
        "--speed 9",
    );
    // A building file that breaks the spec: the problem is named by field.
    let bad = dir.path().join("bad.json");
    std::fs::write(
        &bad,
        samples::OFFICE.replacen("\"kind\": \"printer\"", "\"kind\": \"copier\"", 1),
    )
    .expect("write");
    assert_one_line_error(
        &[
            "render",
            "--building",
            bad.to_str().expect("utf-8"),
            "--at",
            "3,15.5,0",
            "--out",
            out,
        ],
        "pois[",
    );
    assert!(
        !Path::new(out).join("rgb.png").exists(),
        "nothing written on error"
    );
}

/// The first `n` frames (and their poses) of a slow walk through the
/// office: poses 2 cm apart along the bench path, rendered with noise.
fn slow_office_walk(
    n: usize,
    seed: u64,
) -> (
    Intrinsics,
    wayfinder_api::Building,
    Vec<nalgebra::Isometry3<f64>>,
    Vec<RgbdFrame>,
) {
    let building = samples::load("office").expect("sample").expect("valid");
    let level = LevelScene::new(&building.levels[0]);
    let k = Intrinsics::simulated_fr1();
    let poses = walk_poses(&building, &level, 1800).expect("poses");
    let mut renderer = Renderer::new(&level, k);
    let frames = poses[..n]
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut f = RgbdFrame::new(&k);
            renderer.render_into(
                p,
                &RenderSettings {
                    seed,
                    frame: i as u64,
                    noisy: true,
                },
                &mut f,
            );
            f
        })
        .collect();
    (k, building, poses, frames)
}

#[test]
fn odometry_allocates_nothing_per_frame_after_warm_up() {
    use wayfinder_edge::odometry::{OdometryConfig, TrackingState, VisualOdometry};
    let (k, _, _, frames) = slow_office_walk(60, 3);
    let mut vo = VisualOdometry::new(OdometryConfig::default(), k);
    for (i, f) in frames[..20].iter().enumerate() {
        vo.step(i as f64 / 30.0, &f.rgb, &f.depth, 5000.0, None);
    }
    let before = allocations();
    let mut lost = 0;
    for (i, f) in frames.iter().enumerate().skip(20) {
        let out = vo.step(i as f64 / 30.0, &f.rgb, &f.depth, 5000.0, None);
        lost += (out.health.state == TrackingState::Lost) as usize;
    }
    assert_eq!(
        allocations() - before,
        0,
        "allocations over 40 odometry frames"
    );
    assert_eq!(lost, 0, "tracking held on the slow walk");
}

/// The walk's frames and poses, replayed until the navigator's 2 s start
/// scan is over (the walk is 40 frames at 30 Hz): the first waypoints and
/// cues after it are part of the warm-up too.
fn past_the_start_scan<'a>(
    frames: &'a [RgbdFrame],
    poses: &'a [nalgebra::Isometry3<f64>],
) -> impl Iterator<Item = (&'a RgbdFrame, &'a nalgebra::Isometry3<f64>)> {
    frames
        .iter()
        .cycle()
        .zip(poses.iter().cycle())
        .take(2 * frames.len())
}

#[test]
fn navigation_pipeline_allocates_nothing_per_frame_after_warm_up() {
    use wayfinder_edge::navigator::{NavFrame, Navigator, NavigatorConfig};
    let (k, building, poses, frames) = slow_office_walk(40, 4);
    let level = LevelScene::new(&building.levels[0]);
    let goal = building.find_poi("Kitchen").expect("poi").at;
    let mut nav = Navigator::new(NavigatorConfig::default(), k, level.size_m, poses[0]);
    nav.set_goal(nalgebra::Vector2::from(goal));
    let mut t = 0.0;
    let mut step = |nav: &mut Navigator, f: &RgbdFrame, pose| {
        t += 1.0 / 30.0;
        nav.step(&NavFrame {
            t_s: t,
            rgb: &f.rgb,
            depth: &f.depth,
            depth_scale: 5000.0,
            gyro_cur_from_prev: None,
            accel_mps2: None,
            pose_override: Some(pose),
        })
    };
    // Warm-up: the walk's region is seen (map tiles, buffers, the
    // planner's open list), past the start scan.
    for (f, p) in past_the_start_scan(&frames, &poses) {
        step(&mut nav, f, *p);
    }
    let before = allocations();
    let mut planned = 0;
    for (f, p) in frames.iter().zip(&poses) {
        planned += step(&mut nav, f, *p).path_cost_m.is_some() as usize;
    }
    assert_eq!(
        allocations() - before,
        0,
        "allocations over 40 pipeline frames"
    );
    assert_eq!(planned, 40, "a path to the kitchen on every frame");
}

#[test]
fn the_live_loop_allocates_nothing_per_frame_after_warm_up() {
    // The pipeline, the cue output (real time, through a vest on a pty)
    // and the phone's observer, frame by frame as a `Source` runs them.
    use wayfinder_edge::live::cues::LiveCues;
    use wayfinder_edge::live::engine::{Wearable, WearableConfig};
    use wayfinder_edge::live::source::SimSource;
    use wayfinder_edge::navigator::{NavFrame, Navigator, NavigatorConfig};
    use wayfinder_edge::sim::closed_loop::{CueOutput, WalkFrame, WalkObserver};
    let (k, building, poses, frames) = slow_office_walk(40, 4);
    let level = LevelScene::new(&building.levels[0]);
    let goal = building.find_poi("Kitchen").expect("poi").at;
    let mut nav = Navigator::new(NavigatorConfig::default(), k, level.size_m, poses[0]);
    nav.set_goal(nalgebra::Vector2::from(goal));
    let wearable = Wearable::start(
        Box::new(SimSource::new(
            building.clone(),
            "office",
            1,
            Default::default(),
        )),
        WearableConfig::local(&building, 1e6),
    );
    let emulator =
        wayfinder_edge::vest::emulator::VestEmulator::start(Box::new(|_| {})).expect("pty");
    let vest = std::sync::Arc::new(wayfinder_edge::vest::link::Vest::open(emulator.path()));
    let mut cues = LiveCues::new(Some(vest), 1e6);
    let mut observer = wearable.observer("Kitchen");
    let mut t = 0.0;
    let mut step = |nav: &mut Navigator, f: &RgbdFrame, pose| {
        t += 1.0 / 30.0;
        let out = nav.step(&NavFrame {
            t_s: t,
            rgb: &f.rgb,
            depth: &f.depth,
            depth_scale: 5000.0,
            gyro_cur_from_prev: None,
            accel_mps2: None,
            pose_override: Some(pose),
        });
        let felt = cues.deliver(t, out.cue);
        let frame = WalkFrame {
            t_s: t,
            out: &out,
            felt,
        };
        assert!(observer.frame(&frame).is_continue());
        out.path_cost_m.is_some() as usize
    };
    for (f, p) in past_the_start_scan(&frames, &poses) {
        step(&mut nav, f, *p);
    }
    let before = allocations();
    let mut planned = 0;
    for (f, p) in frames.iter().zip(&poses) {
        planned += step(&mut nav, f, *p);
    }
    assert_eq!(allocations() - before, 0, "allocations over 40 live frames");
    assert_eq!(planned, 40);
    assert!(
        wearable.status().tracking.is_some(),
        "the observer updated the status"
    );
}

#[test]
fn trials_run_every_pair_summarise_them_and_resume() {
    // The course with its two POIs by the exit door only: two short trips.
    let dir = tempfile::tempdir().expect("tempdir");
    let mut course: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../api/buildings/mobility-course.json"
        ))
        .expect("sample"),
    )
    .expect("json");
    let pois = course["pois"].as_array_mut().expect("pois");
    pois.retain(|p| p["name"] == "Door 2" || p["name"] == "Exit door");
    assert_eq!(pois.len(), 2);
    let file = dir.path().join("two-doors.json");
    std::fs::write(&file, course.to_string()).expect("write");
    let out = dir.path().join("trials");
    let args = [
        "trials",
        "--building",
        file.to_str().expect("utf-8"),
        "--pairs",
        "5",
        "--seeds",
        "1",
        "--guide",
        "system",
        "--out",
        out.to_str().expect("utf-8"),
    ];
    let (ok, stdout, stderr) = run(&args);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("2 pairs, 2 runs to do"), "{stdout}");
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(out.join("trials.jsonl"))
        .expect("rows")
        .lines()
        .map(|l| serde_json::from_str(l).expect("a row"))
        .collect();
    assert_eq!(rows.len(), 2);
    let mut trips: Vec<(String, String)> = rows
        .iter()
        .map(|r| (r["from"].to_string(), r["to"].to_string()))
        .collect();
    trips.sort();
    assert_eq!(
        trips,
        [
            ("\"Door 2\"".into(), "\"Exit door\"".into()),
            ("\"Exit door\"".into(), "\"Door 2\"".into())
        ]
    );
    for r in &rows {
        assert!(r["shortest_m"].as_f64().expect("shortest") > 1.0, "{r}");
        assert!(r["frames"].is_null(), "rows are scalars only");
        // Map quality is judged along the walk even without a trace.
        assert!(r["obstacle_cells"].as_u64().expect("cells") > 0, "{r}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(summary[0]["trials"], 2);
    assert_eq!(summary[0]["pairs"], 2);
    let arrived = rows.iter().filter(|r| r["arrived"] == true).count() as f64;
    assert!((summary[0]["arrival"].as_f64().expect("arrival") - arrived / 2.0).abs() < 1e-12);
    let table = std::fs::read_to_string(out.join("summary.md")).expect("table");
    assert!(table.contains("| system | estimated | 2 (2) |"), "{table}");
    // Again: nothing left to run, the same summary.
    let (ok, stdout, _) = run(&args);
    assert!(ok);
    assert!(stdout.contains("0 runs to do (2 already in"), "{stdout}");
    assert_eq!(
        std::fs::read_to_string(out.join("trials.jsonl"))
            .expect("rows")
            .lines()
            .count(),
        2
    );
    for r in &rows {
        assert_eq!(
            r["plan_work_per_frame"],
            wayfinder_edge::navigator::PLAN_WORK_PER_FRAME,
            "the pipeline's budget by default: {r}"
        );
    }
    // Resumed with another planning budget, the rows would not be one
    // pipeline's: refused, nothing appended.
    assert_one_line_error(
        &[&args[..], &["--plan-work-per-frame", "1"]].concat(),
        &format!(
            "holds runs made with --plan-work-per-frame {}",
            wayfinder_edge::navigator::PLAN_WORK_PER_FRAME
        ),
    );
    assert_eq!(
        std::fs::read_to_string(out.join("trials.jsonl"))
            .expect("rows")
            .lines()
            .count(),
        2
    );
    assert_one_line_error(
        &["trials", "--pairs", "0"],
        "--pairs and --seeds must be at least 1",
    );
    // One of the trips with a tiny repair budget: the report says so and
    // counts the frames the last path was followed; the map picture is one
    // pixel per 5 cm cell of the 16.2 m x 13.8 m course.
    let report = dir.path().join("report.json");
    let map = dir.path().join("map.png");
    let (ok, stdout, stderr) = run(&[
        "simulate",
        "--building",
        file.to_str().expect("utf-8"),
        "--from",
        "Exit door",
        "--to",
        "Door 2",
        "--quiet",
        "--plan-work-per-frame",
        "1",
        "--report",
        report.to_str().expect("utf-8"),
        "--map",
        map.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{stdout}\n{stderr}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).expect("report")).expect("json");
    assert_eq!(r["plan_work_per_frame"], 1);
    let pending = r["repair_pending_frames"].as_u64().expect("counted");
    assert!(
        pending > 0 && pending < r["frames"].as_u64().expect("frames"),
        "{pending}"
    );
    // The cue changes by kind add up to the count, each as the trace's
    // cues, frame to frame, have it.
    let kind_of = |a: &str, b: &str| match (a, b) {
        ("arrived", _) | (_, "arrived") => "arrival",
        ("stop_scan", _) => "from_stop_scan",
        (_, "stop_scan") => "to_stop_scan",
        ("straight", _) => "straight_to_turn",
        (_, "straight") => "turn_to_straight",
        _ => "turn_flips",
    };
    let cues: Vec<&str> = r["trace"]
        .as_array()
        .expect("a trace")
        .iter()
        .map(|f| f["cue"].as_str().expect("a cue"))
        .collect();
    let mut recount = std::collections::BTreeMap::new();
    for pair in cues.windows(2).filter(|p| p[0] != p[1]) {
        *recount.entry(kind_of(pair[0], pair[1])).or_insert(0u64) += 1;
    }
    let by_kind = r["cue_changes_by_kind"].as_object().expect("by kind");
    assert_eq!(by_kind.len(), 6, "{by_kind:?}");
    for (kind, n) in by_kind {
        let n = n.as_u64().expect("a count");
        assert_eq!(
            n,
            recount.get(kind.as_str()).copied().unwrap_or(0),
            "{kind}"
        );
    }
    let total: u64 = recount.values().sum();
    assert_eq!(total, r["cue_changes"].as_u64().expect("cue changes"));
    assert!(total > 0 && recount.contains_key("arrival"), "{recount:?}");
    let picture = image::open(&map).expect("a PNG");
    assert_eq!((picture.width(), picture.height()), (324, 276));
}

#[test]
fn plan_prints_the_d_star_lite_path_of_an_ascii_grid() {
    let dir = tempfile::tempdir().expect("tempdir");
    let grid = dir.path().join("grid.txt");
    std::fs::write(&grid, "....G\n.###.\n.#...\nS#...\n").expect("write");
    let (ok, stdout, stderr) = run(&["plan", "--grid", grid.to_str().expect("utf-8")]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).expect("json");
    // Up the left column (3), then along the top row (4): 7 straight steps;
    // no diagonal fits past the wall's corners.
    assert_eq!(v["cost"].as_f64(), Some(7.0));
    let path: Vec<(i64, i64)> = v["path"]
        .as_array()
        .expect("array")
        .iter()
        .map(|c| (c[0].as_i64().expect("x"), c[1].as_i64().expect("y")))
        .collect();
    assert_eq!(path.first(), Some(&(0, 0)));
    assert_eq!(path.last(), Some(&(4, 3)));
    assert_eq!(path.len(), 8);
    std::fs::write(&grid, "S#G\n").expect("write");
    let (ok, stdout, _) = run(&["plan", "--grid", grid.to_str().expect("utf-8")]);
    assert!(ok);
    assert_eq!(stdout.trim(), r#"{"cost":null,"path":[]}"#);
    std::fs::write(&grid, "S.\n.x\n").expect("write");
    assert_one_line_error(
        &["plan", "--grid", grid.to_str().expect("utf-8")],
        "line 2, column 2: unexpected 'x'",
    );
    assert_one_line_error(
        &[
            "simulate",
            "--building",
            "office",
            "--from",
            "Room 101C",
            "--to",
            "Cafeteria",
        ],
        "--to \"Cafeteria\": no such POI",
    );
}

#[test]
fn fetch_says_what_is_wrong_with_its_arguments() {
    let (ok, _, stderr) = run(&[
        "fetch",
        "--zenoh",
        "tcp/127.0.0.1:9",
        "--near",
        "north",
        "--out",
        "/tmp/x",
    ]);
    assert!(!ok);
    assert!(stderr.contains("LAT,LON"), "{stderr}");
    let (ok, _, stderr) = run(&[
        "fetch",
        "--zenoh",
        "tcp/127.0.0.1:9",
        "--near",
        "95,0",
        "--out",
        "/tmp/x",
    ]);
    assert!(!ok);
    assert!(stderr.contains("-90..=90"), "{stderr}");
    let (ok, _, stderr) = run(&["fetch", "--zenoh", "tcp/127.0.0.1:9", "--out", "/tmp/x"]);
    assert!(!ok, "a building or a position is required");
    assert!(
        stderr.contains("--building") || stderr.contains("--near"),
        "{stderr}"
    );
}

#[test]
fn simulate_with_a_shared_map_says_what_is_wrong_with_its_arguments() {
    let base = [
        "simulate",
        "--building",
        "office",
        "--from",
        "Main entrance",
        "--to",
        "Elevator",
        "--quiet",
    ];
    let (ok, _, stderr) = run(&[&base[..], &["--zenoh", "tcp/127.0.0.1:9"]].concat());
    assert!(!ok, "--zenoh needs --building-id");
    assert!(stderr.contains("--building-id"), "{stderr}");
    let (ok, _, stderr) = run(&[&base[..], &["--building-id", "3"]].concat());
    assert!(!ok, "--building-id needs --zenoh");
    assert!(stderr.contains("--zenoh"), "{stderr}");
    let (ok, _, stderr) = run(&[
        &base[..],
        &[
            "--zenoh",
            "tcp/127.0.0.1:9",
            "--building-id",
            "3",
            "--device-id",
            "vest/7",
        ],
    ]
    .concat());
    assert!(!ok);
    assert!(stderr.contains("device id \"vest/7\""), "{stderr}");
}

#[test]
fn the_vest_emulator_runs_on_a_pty_and_says_where() {
    let (ok, _, stderr) = run(&["vest-emulator"]);
    assert!(!ok);
    assert!(stderr.contains("--pty"), "{stderr}");
    let (ok, stdout, stderr) = run(&["vest-emulator", "--pty", "--seconds", "0.2"]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("vest emulator on /dev/"), "{stdout}");
    let (ok, _, stderr) = run(&["vest-emulator", "--pty", "--battery-pct", "150"]);
    assert!(!ok);
    assert!(stderr.contains("150"), "{stderr}");
}
