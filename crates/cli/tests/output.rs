//! Boundary tests of the output layer: the CSV and JSON files, atomic writes and the plots,
//! on a hand-built run (three vehicles circling two obstacles), without the engine.

use std::fs;
use std::io;
use std::path::Path;
use towfleet_testkit::Scratch;

use nalgebra::Vector2;
use towfleet_cli::output::{self, OutputError, TRAJECTORY_HEADER};
use towfleet_cli::plot;
use towfleet_sim::{
    ObstacleInfo, Recording, Role, RunOutput, Sample, SceneInfo, ShapeInfo, StallReport, Summary,
    VehicleInfo,
};

/// Three vehicles on circles about two obstacles, `steps` recorded times 0.1 s apart.
fn circling_run(vehicles: usize, steps: usize) -> RunOutput {
    let names: Vec<String> = (0..vehicles)
        .map(|i| {
            if i == 0 {
                "towfish".to_string()
            } else {
                format!("AUV{i}")
            }
        })
        .collect();
    let mut samples = Vec::with_capacity(vehicles * steps);
    let times: Vec<f64> = (0..steps).map(|k| k as f64 * 0.1).collect();
    for &t in &times {
        for i in 0..vehicles {
            let radius = 2.0 + 0.7 * i as f64;
            let w = 0.4 / radius;
            let a = w * t + i as f64;
            let (x, y) = (7.0 + radius * a.cos(), 1.5 + radius * a.sin());
            let psi = (a + std::f64::consts::FRAC_PI_2 + std::f64::consts::PI)
                .rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            samples.push(Sample {
                x,
                y,
                psi,
                u: 0.4,
                v: 0.01 * i as f64,
                r: w,
            });
        }
    }
    let links = (0..vehicles).map(|i| (i, (i + 1) % vehicles)).collect();
    let scene = SceneInfo {
        name: "circling".to_string(),
        vehicles: names
            .iter()
            .enumerate()
            .map(|(i, n)| VehicleInfo {
                name: n.clone(),
                role: if i == 0 { Role::Leader } else { Role::Follower },
                kind: "marine",
                ..VehicleInfo::default()
            })
            .collect(),
        links,
        obstacles: vec![
            ObstacleInfo {
                centre: Vector2::new(6.0, 0.0),
                radius: 0.4,
                safety_distance: 0.5,
                motion: towfleet_sim::ObstacleMotion::Fixed,
            },
            ObstacleInfo {
                centre: Vector2::new(7.0, 3.0),
                radius: 0.4,
                safety_distance: 0.5,
                motion: towfleet_sim::ObstacleMotion::Fixed,
            },
        ],
        shapes: Vec::new(),
        target: Some(Vector2::new(15.0, 0.0)),
    };
    let summary = Summary {
        scenario: "circling".to_string(),
        method: "nsb",
        reached_target: false,
        time_to_target_s: None,
        formation_time_s: Some(0.1 + 0.2),
        reformed_times_s: vec![1.0 / 3.0],
        min_safety_margin_m: Some(-0.012_345_678_9),
        min_vehicle_separation_m: Some(0.7),
        final_formation_error_m: 1e-17,
        max_formation_error_after_formed_m: None,
        max_comm_range_m: Some(5.9),
        stalled: vec![StallReport {
            vehicle: "AUV2".to_string(),
            time_s: 12.5,
            position_m: [1.0, -2.0],
            kind: "stopped",
            recovered_s: Some(20.0),
        }],
        path_length_m: vec![1.0; vehicles],
        leader_position_when_formed_m: Some([4.0, 0.0]),
        steps: steps as u64,
        simulated_time_s: times.last().copied().unwrap_or(0.0),
        wall_time_s: 0.25,
        ..Summary::default()
    };
    RunOutput {
        scene,
        recording: Recording {
            vehicles,
            times,
            samples,
        },
        summary,
        tow: None,
    }
}

fn scratch(name: &str) -> Scratch {
    Scratch::new("output-tests", name)
}

fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .expect("read dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn csv_has_the_header_and_one_row_per_time_per_vehicle() {
    let out = circling_run(3, 50);
    let dir = scratch("csv");
    let written = output::write_data(&dir, &out).expect("write");
    assert_eq!(
        written,
        vec![
            dir.join("trajectory.csv"),
            dir.join("summary.json"),
            dir.join("scene.json")
        ]
    );
    let csv = fs::read_to_string(dir.join("trajectory.csv")).expect("read csv");
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,vehicle,x,y,psi,u,v,r"));
    assert_eq!(TRAJECTORY_HEADER, "t,vehicle,x,y,psi,u,v,r");
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 3 * 50);
    assert!(csv.ends_with('\n'));
    // Time-major, scenario order, names from the scene, numbers read back exactly.
    let first: Vec<&str> = rows[0].split(',').collect();
    assert_eq!(first.len(), 8);
    assert_eq!(&first[..2], &["0", "towfish"]);
    assert!(rows[1].starts_with("0,AUV1,") && rows[2].starts_with("0,AUV2,"));
    let last: Vec<&str> = rows[149].split(',').collect();
    assert_eq!(last[1], "AUV2");
    let s = out.recording.at(49)[2];
    let parsed: Vec<f64> = last[2..]
        .iter()
        .map(|v| v.parse().expect("number"))
        .collect();
    assert_eq!(parsed, vec![s.x, s.y, s.psi, s.u, s.v, s.r]);
    assert_eq!(last[0].parse::<f64>().expect("t"), out.recording.times[49]);
}

#[test]
fn summary_json_has_the_fields_and_a_trailing_newline() {
    let out = circling_run(3, 5);
    let dir = scratch("json");
    output::write_data(&dir, &out).expect("write");
    let text = fs::read_to_string(dir.join("summary.json")).expect("read json");
    assert!(text.ends_with("}\n"));
    let v: serde_json::Value = serde_json::from_str(&text).expect("valid json");
    assert_eq!(v["scenario"], "circling");
    assert_eq!(v["reached_target"], false);
    assert!(v["time_to_target_s"].is_null());
    assert_eq!(v["formation_time_s"].as_f64(), Some(0.1 + 0.2));
    assert_eq!(v["stalled"][0]["vehicle"], "AUV2");
    assert_eq!(v["stalled"][0]["time_s"].as_f64(), Some(12.5));
    assert_eq!(v["stalled"][0]["kind"], "stopped");
    assert_eq!(v["stalled"][0]["recovered_s"].as_f64(), Some(20.0));
    assert_eq!(v["steps"], 5);
}

#[test]
fn two_writes_of_the_same_run_are_byte_identical() {
    let out = circling_run(3, 200);
    let (a, b) = (scratch("det-a"), scratch("det-b"));
    output::write_data(&a, &out).expect("write a");
    output::write_data(&b, &out.clone()).expect("write b");
    for file in ["trajectory.csv", "summary.json", "scene.json"] {
        let (x, y) = (
            fs::read(a.join(file)).expect("a"),
            fs::read(b.join(file)).expect("b"),
        );
        assert!(!x.is_empty());
        assert!(x == y, "{file} differs between two writes");
    }
    // The plots are deterministic too.
    plot::plot_run(&a, &out).expect("plot a");
    plot::plot_run(&b, &out).expect("plot b");
    for figure in plot::Figure::ALL.into_iter().filter(|f| f.applies(&out)) {
        for ext in ["svg", "png"] {
            let file = format!("{}.{ext}", figure.stem());
            let (x, y) = (
                fs::read(a.join(&file)).expect("a"),
                fs::read(b.join(&file)).expect("b"),
            );
            assert!(x == y, "{file} differs between two writes");
        }
    }
    // Writing again over existing files gives the same bytes too.
    let before = fs::read(a.join("trajectory.csv")).expect("a");
    output::write_data(&a, &out).expect("rewrite");
    assert_eq!(fs::read(a.join("trajectory.csv")).expect("a"), before);
}

/// The CSV with a progress callback: the same bytes, the callback every `CSV_PROGRESS_ROWS` rows
/// and at the end with the right totals, and an error from it stops the writing.
#[test]
fn csv_progress_reports_rows_and_can_stop_the_writing() {
    let out = circling_run(7, 3000);
    let mut plain = Vec::new();
    output::write_trajectory_csv(&mut plain, &out).expect("write");
    let mut calls = Vec::new();
    let mut with = Vec::new();
    output::write_trajectory_csv_with(&mut with, &out, &mut |done, total| {
        calls.push((done, total));
        Ok(())
    })
    .expect("write");
    assert!(plain == with, "the callback changes no byte");
    let rows = 7 * 3000;
    let every = output::CSV_PROGRESS_ROWS;
    assert_eq!(calls.len() as u64, rows / every + 1);
    assert!(calls.iter().all(|&(_, total)| total == rows));
    assert_eq!(calls.first(), Some(&(every, rows)));
    assert_eq!(calls.last(), Some(&(rows, rows)));
    let mut stopped = Vec::new();
    let err = output::write_trajectory_csv_with(&mut stopped, &out, &mut |done, _| {
        if done >= 2 * every {
            Err(io::Error::new(io::ErrorKind::Interrupted, "stop"))
        } else {
            Ok(())
        }
    })
    .expect_err("stopped");
    assert_eq!(err.kind(), io::ErrorKind::Interrupted);
    let lines = stopped.iter().filter(|&&b| b == b'\n').count() as u64;
    assert_eq!(
        lines,
        1 + 2 * every,
        "the header and the rows before the stop"
    );
}

#[test]
fn atomic_write_leaves_no_temp_file_on_success() {
    let dir = scratch("atomic-ok");
    let path = dir.join("file.txt");
    output::write_atomic(&path, |w| w.write_all(b"first\n")).expect("write");
    output::write_atomic(&path, |w| w.write_all(b"second\n")).expect("overwrite");
    assert_eq!(fs::read_to_string(&path).expect("read"), "second\n");
    assert_eq!(entries(&dir), vec!["file.txt".to_string()]);
}

#[test]
fn atomic_write_keeps_the_old_file_when_the_writer_fails_midway() {
    let dir = scratch("atomic-err");
    let path = dir.join("summary.json");
    fs::write(&path, "old contents\n").expect("seed");
    let err = output::write_atomic(&path, |w| {
        // Enough to spill out of the BufWriter into the temporary file before failing.
        w.write_all(&vec![b'x'; 64 * 1024])?;
        Err(io::Error::other("interrupted"))
    })
    .expect_err("the writer failed");
    match &err {
        OutputError::Io { path: p, source } => {
            assert_eq!(p, &path);
            assert_eq!(source.to_string(), "interrupted");
        }
        other => panic!("unexpected error {other:?}"),
    }
    assert!(err.to_string().contains("summary.json"));
    assert_eq!(fs::read_to_string(&path).expect("read"), "old contents\n");
    assert_eq!(entries(&dir), vec!["summary.json".to_string()]);
}

#[test]
fn atomic_write_into_a_missing_directory_names_the_file() {
    let dir = scratch("atomic-missing");
    let path = dir.join("no-such-dir").join("file.txt");
    let err = output::write_atomic(&path, |w| w.write_all(b"x")).expect_err("no directory");
    assert!(matches!(&err, OutputError::Io { path: p, .. } if p == &path));
}

#[test]
fn write_data_reports_a_directory_it_cannot_create() {
    let dir = scratch("blocked");
    let blocker = dir.join("file");
    fs::write(&blocker, "not a directory").expect("seed");
    let err = output::write_data(&blocker.join("run"), &circling_run(3, 3)).expect_err("blocked");
    assert!(matches!(err, OutputError::Io { .. }), "{err:?}");
}

fn assert_svg(path: &Path) {
    let text = fs::read_to_string(path).expect("read svg");
    assert!(
        text.starts_with("<svg"),
        "{} starts with {:?}",
        path.display(),
        &text[..20]
    );
    assert!(text.trim_end().ends_with("</svg>"));
}

fn assert_png(path: &Path) {
    let bytes = fs::read(path).expect("read png");
    assert!(
        bytes.len() > 1000,
        "{} is {} bytes",
        path.display(),
        bytes.len()
    );
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn write_run_writes_data_and_every_plot_as_svg_and_png() {
    let out = circling_run(3, 300);
    let dir = scratch("plots");
    let written = output::write_run(&dir, &out).expect("write run");
    let mut expected = vec![
        "scene.json".to_string(),
        "summary.json".to_string(),
        "trajectory.csv".to_string(),
    ];
    // Every figure but the tow's (no tow here).
    assert!(!plot::Figure::Cable.applies(&out) && !plot::Figure::Tension.applies(&out));
    for figure in plot::Figure::ALL.into_iter().filter(|f| f.applies(&out)) {
        expected.push(format!("{}.png", figure.stem()));
        expected.push(format!("{}.svg", figure.stem()));
        assert_svg(&dir.join(format!("{}.svg", figure.stem())));
        assert_png(&dir.join(format!("{}.png", figure.stem())));
    }
    expected.sort();
    assert_eq!(written.len(), expected.len());
    assert_eq!(entries(&dir), expected, "no temporary files left");
    let paths = fs::read_to_string(dir.join("paths.svg")).expect("svg");
    for label in [
        "x (m)", "y (m)", "circling", "towfish", "AUV2", "obstacle", "target",
    ] {
        assert!(paths.contains(label), "paths.svg lacks {label:?}");
    }
    let distances = fs::read_to_string(dir.join("distances.svg")).expect("svg");
    for label in ["t (s)", "distance (m)", "towfish–AUV1", "AUV2–towfish"] {
        assert!(distances.contains(label), "distances.svg lacks {label:?}");
    }
    assert!(
        fs::read_to_string(dir.join("yaw.svg"))
            .expect("svg")
            .contains("ψ (deg)")
    );
}

/// The numbers of the SVG's `points="x,y x,y ..."` attributes (polylines and polygons).
fn svg_points(svg: &str) -> Vec<f64> {
    svg.split("points=\"")
        .skip(1)
        .filter_map(|rest| rest.split('"').next())
        .flat_map(|list| list.split([' ', ',']))
        .filter_map(|n| n.parse().ok())
        .collect()
}

/// A polygon and a polyline beside the circling run, and a 10 km coastline far larger than the
/// run: the paths figure draws them clipped to its frame (no point drawn off the picture), the
/// frame stays that of the run, and the clearance figure's obstacle line includes the shapes.
#[test]
fn shapes_are_drawn_clipped_and_counted_in_the_clearance() {
    let mut out = circling_run(3, 300);
    let plain = scratch("shapes-plain");
    plot::plot_run(&plain, &out).expect("plot");
    out.scene.shapes = vec![
        ShapeInfo {
            kind: "polygon",
            name: Some("breakwater".into()),
            points: vec![
                Vector2::new(9.0, -3.0),
                Vector2::new(12.0, -3.0),
                Vector2::new(12.0, 0.0),
                Vector2::new(11.0, 0.0),
                Vector2::new(11.0, -2.0),
                Vector2::new(9.0, -2.0),
            ],
            margin: 0.3,
        },
        ShapeInfo {
            kind: "polyline",
            name: Some("pier".into()),
            points: vec![Vector2::new(3.0, 5.0), Vector2::new(5.0, 3.0)],
            margin: 0.2,
        },
        ShapeInfo {
            kind: "polyline",
            name: Some("coast".into()),
            points: (0..=10_000)
                .map(|k| Vector2::new(-5000.0 + k as f64, -4.0 + 0.3 * (k as f64).sin()))
                .collect(),
            margin: 0.2,
        },
    ];
    let dir = scratch("shapes");
    plot::plot_run(&dir, &out).expect("plot");
    let paths = fs::read_to_string(dir.join("paths.svg")).expect("svg");
    let before = fs::read_to_string(plain.join("paths.svg")).expect("svg");
    assert!(paths.len() > before.len(), "no shape drawn");
    let (w, h) = (1000.0f64, 1000.0f64);
    for v in svg_points(&paths) {
        assert!(
            (-1.0..=w.max(h) + 1.0).contains(&v),
            "a point at {v} is off the picture"
        );
    }
    assert!(paths.contains("safety distance") && paths.contains("obstacle"));
    // The clearance line now dips to the breakwater (the run passes within 0.3 m of it).
    let clearance = fs::read_to_string(dir.join("clearance.svg")).expect("svg");
    let plain_clearance = fs::read_to_string(plain.join("clearance.svg")).expect("svg");
    assert_ne!(clearance, plain_clearance);
    assert_png(&dir.join("paths.png"));
    // The scene, with its shapes, for downstream tools.
    output::write_data(&dir, &out).expect("write");
    let scene: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("scene.json")).expect("scene"))
            .expect("json");
    assert_eq!(scene["name"], "circling");
    assert_eq!(scene["obstacles"][1]["centre"][0].as_f64(), Some(7.0));
    assert_eq!(scene["vehicles"][0]["name"], "towfish");
    assert_eq!(scene["shapes"][0]["kind"], "polygon");
    assert_eq!(scene["shapes"][0]["name"], "breakwater");
    assert_eq!(scene["shapes"][0]["margin"].as_f64(), Some(0.3));
    assert_eq!(scene["shapes"][0]["points"][3][0].as_f64(), Some(11.0));
    assert_eq!(
        scene["shapes"][2]["points"].as_array().map(Vec::len),
        Some(10_001)
    );
    assert_eq!(scene["target"][0].as_f64(), Some(15.0));
}

#[test]
fn many_vehicles_plot_without_legend_and_with_decimated_lines() {
    let out = circling_run(40, 5000);
    let dir = scratch("many");
    let written = plot::plot_run(&dir, &out).expect("plot");
    // paths, distances, clearance and yaw, as SVG and PNG.
    assert_eq!(written.len(), 8);
    let paths = fs::read_to_string(dir.join("paths.svg")).expect("svg");
    assert!(!paths.contains("AUV39"), "no legend above 20 vehicles");
    for p in &written {
        if p.extension().is_some_and(|e| e == "svg") {
            assert_svg(p);
        } else {
            assert_png(p);
        }
    }
}

#[test]
fn a_thousand_vehicles_plot_without_snapshots() {
    let out = circling_run(1000, 300);
    let dir = scratch("thousand");
    let start = std::time::Instant::now();
    let written = plot::plot_run(&dir, &out).expect("plot");
    eprintln!(
        "1000 vehicles x 300 samples plotted in {:?}",
        start.elapsed()
    );
    assert_eq!(written.len(), 8);
    assert_svg(&dir.join("paths.svg"));
    assert_png(&dir.join("paths.png"));
}

#[test]
fn an_empty_recording_still_plots() {
    let mut out = circling_run(3, 0);
    out.scene.target = None;
    out.scene.obstacles.clear();
    let dir = scratch("empty");
    let written = output::write_run(&dir, &out).expect("write run");
    // The data (CSV, summary, scene) and four figures (three vehicles: a clearance figure,
    // if empty).
    assert_eq!(written.len(), 11);
    let csv = fs::read_to_string(dir.join("trajectory.csv")).expect("csv");
    assert_eq!(csv, "t,vehicle,x,y,psi,u,v,r\n");
}

#[test]
fn a_tow_run_writes_its_series_its_cable_shape_and_its_figures() {
    let path = format!(
        "{}/../../configs/tow/ship-turn.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let sc = towfleet_sim::config::load_file(Path::new(&path)).expect("the config loads");
    let out = towfleet_sim::run(&sc, &mut |_, _, _| {}).expect("runs");
    let tow = out.tow.as_ref().expect("a tow recording");
    let dir = scratch("tow");
    let written = output::write_run(&dir, &out).expect("write run");
    for file in [
        "tow.csv",
        "cable.csv",
        "cable.svg",
        "cable.png",
        "tension.svg",
        "tension.png",
    ] {
        assert!(
            written.iter().any(|p| p.ends_with(file)),
            "{file} not written: {written:?}"
        );
    }
    let series = fs::read_to_string(dir.join("tow.csv")).expect("tow.csv");
    let mut lines = series.lines();
    assert_eq!(lines.next(), Some(output::TOW_HEADER));
    assert_eq!(lines.count(), tow.times.len());
    let shape = fs::read_to_string(dir.join("cable.csv")).expect("cable.csv");
    let mut lines = shape.lines();
    assert_eq!(lines.next(), Some(output::CABLE_HEADER));
    assert_eq!(lines.count(), tow.times.len() * tow.nodes_per_record);
    // summary.json carries the tow's block; a run without a tow does not.
    let json = fs::read_to_string(dir.join("summary.json")).expect("summary");
    assert!(
        json.contains("\"tow\"") && json.contains("ship_tension_max_n"),
        "{json}"
    );
    let plain = circling_run(3, 3);
    let text = serde_json::to_string(&plain.summary).expect("json");
    assert!(!text.contains("\"tow\""), "{text}");
    assert_svg(&dir.join("cable.svg"));
    assert_png(&dir.join("tension.png"));
}
