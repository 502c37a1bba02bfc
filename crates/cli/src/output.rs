//! Run output on disk: `trajectory.csv`, `summary.json`, `scene.json` and the plots, every file written
//! atomically (a temporary file in the same directory, flushed and synced, then renamed over the
//! target), so an interrupted run never leaves a half-written result behind.
//!
//! The CSV is long format, one row per recorded time per vehicle, header
//! `t,vehicle,x,y,psi,u,v,r`; numbers use Rust's shortest round-trip formatting of `f64` (`{}`),
//! so the same [`RunOutput`] always gives the same bytes and every value reads back exactly.

use std::borrow::Cow;
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use towfleet_sim::{ObstacleMotion, RunOutput};

/// The CSV header of `trajectory.csv`.
pub const TRAJECTORY_HEADER: &str = "t,vehicle,x,y,psi,u,v,r";

/// File name of the trajectory inside a run directory.
pub const TRAJECTORY_FILE: &str = "trajectory.csv";

/// File name of the summary inside a run directory.
pub const SUMMARY_FILE: &str = "summary.json";

/// The tow's time series, with a `[tow]`: `tow.csv`.
pub const TOW_FILE: &str = "tow.csv";

/// The tow cables' node positions at the recorded steps, with a `[tow]`: `cable.csv`.
pub const CABLE_FILE: &str = "cable.csv";

/// Header of `tow.csv`: time (s); ship x, y (m); depressor x, y, z (m, z down); tensions (N)
/// of the primary cable at the ship and at the depressor and of the secondary cable at the
/// depressor and at the towfish; the cable's horizontal force on the towfish (N).
pub const TOW_HEADER: &str = "t,ship_x,ship_y,depressor_x,depressor_y,depressor_z,primary_ship_tension,primary_depressor_tension,secondary_depressor_tension,secondary_towfish_tension,towfish_force_x,towfish_force_y";

/// Header of `cable.csv`: time (s), cable (`primary` or `secondary`), node (0 at the upper
/// end), x, y, z (m, z down).
pub const CABLE_HEADER: &str = "t,cable,node,x,y,z";

/// File name of the scene inside a run directory.
pub const SCENE_FILE: &str = "scene.json";

/// Writing a run's output failed. Every variant names the file (or directory) concerned.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// Creating, writing, syncing or renaming a file or directory failed.
    #[error("cannot write {}", path.display())]
    Io {
        /// The target file or directory.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// Serializing the summary to JSON failed.
    #[error("cannot serialize the summary for {}", path.display())]
    Json {
        /// The target file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// Preparing or committing an output folder failed at `at` (creating its parent, its lock
    /// or its temporary folder; renaming; see [`crate::rundir`]).
    #[error("cannot write {} ({action} {})", path.display(), at.display())]
    Folder {
        /// The output folder.
        path: PathBuf,
        /// What was being done: `creating`, `writing`, `renaming into place`, ...
        action: &'static str,
        /// The file or folder it was done to.
        at: PathBuf,
        /// The underlying error.
        #[source]
        source: io::Error,
    },
    /// The output folder exists and is not a towfleet run folder, so it is not replaced
    /// ([`crate::rundir`]: only an empty folder, or one holding a `summary.json` and nothing but
    /// the files a run writes, is).
    #[error(
        "refusing to replace {}: {reason}, so it is not a towfleet run folder (one holds \
         summary.json and only the files a run writes); choose another --out",
        path.display()
    )]
    NotARunFolder {
        /// The output folder.
        path: PathBuf,
        /// What disqualifies it.
        reason: String,
    },
    /// Another run is writing the same output folder: its lock file exists and is held.
    #[error(
        "another towfleet run{} is writing {} (lock file {}); wait for it or choose another --out",
        pid.map_or_else(String::new, |p| format!(" (pid {p})")),
        path.display(),
        lock.display()
    )]
    Locked {
        /// The output folder.
        path: PathBuf,
        /// The lock file.
        lock: PathBuf,
        /// The pid written in the lock file, if it could be read.
        pid: Option<u32>,
    },
    /// Drawing a plot failed (a backend, font or image-encoding error).
    #[error("cannot draw the plot {}", path.display())]
    Plot {
        /// The target file.
        path: PathBuf,
        /// The plotting library's error.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync + 'static>,
    },
}

/// The temporary path used while writing `path`: `.<file>.tmp-<pid>` in the same directory,
/// with `.<ext>` appended when `keep_extension` is given (image encoders pick the format from the
/// extension).
pub(crate) fn temp_path(path: &Path, keep_extension: Option<&str>) -> PathBuf {
    let file = path
        .file_name()
        .map_or(Cow::Borrowed("output"), |f| f.to_string_lossy());
    let mut name = format!(".{file}.tmp-{}", std::process::id());
    if let Some(ext) = keep_extension {
        name.push('.');
        name.push_str(ext);
    }
    path.with_file_name(name)
}

/// Sync `tmp` to disk and rename it over `path`; on any error remove `tmp`.
pub(crate) fn commit_temp(tmp: &Path, path: &Path) -> Result<(), OutputError> {
    let result = File::open(tmp)
        .and_then(|f| f.sync_all())
        .and_then(|()| fs::rename(tmp, path));
    if let Err(source) = result {
        let _ = fs::remove_file(tmp);
        return Err(OutputError::Io {
            path: path.to_path_buf(),
            source,
        });
    }
    sync_parent(path);
    Ok(())
}

/// Best effort: make the rename itself durable by syncing the directory (Unix only; a failure
/// here does not make the written file any less complete, so it is not reported).
fn sync_parent(path: &Path) {
    #[cfg(unix)]
    {
        let parent = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if let Ok(dir) = File::open(parent) {
            let _ = dir.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

/// Write `path` atomically: `bytes_writer` writes into a buffered temporary file
/// `.<file>.tmp-<pid>` in the same directory, which is then flushed, synced and renamed over
/// `path`. If the closure or any step fails, the temporary file is removed and an existing
/// `path` is left untouched.
///
/// # Example
///
/// ```
/// use std::io::Write;
/// let dir = std::env::temp_dir().join(format!("towfleet-doc-atomic-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let path = dir.join("hello.txt");
/// towfleet_cli::output::write_atomic(&path, |w| writeln!(w, "hello")).unwrap();
/// assert_eq!(std::fs::read_to_string(&path).unwrap(), "hello\n");
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_atomic(
    path: &Path,
    bytes_writer: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), OutputError> {
    let tmp = temp_path(path, None);
    let result = (|| {
        let mut w = BufWriter::new(File::create(&tmp)?);
        bytes_writer(&mut w)?;
        let file = w.into_inner().map_err(io::IntoInnerError::into_error)?;
        file.sync_all()?;
        drop(file);
        fs::rename(&tmp, path)
    })();
    if let Err(source) = result {
        let _ = fs::remove_file(&tmp);
        return Err(OutputError::Io {
            path: path.to_path_buf(),
            source,
        });
    }
    sync_parent(path);
    Ok(())
}

/// A CSV field: quoted (with doubled quotes) only when it contains a comma, quote or line break.
fn csv_field(s: &str) -> Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        Cow::Owned(format!("\"{}\"", s.replace('"', "\"\"")))
    } else {
        Cow::Borrowed(s)
    }
}

/// The name of vehicle `i` in the scene, or `#i` if the scene does not list it.
pub(crate) fn vehicle_name(out: &RunOutput, i: usize) -> Cow<'_, str> {
    out.scene.vehicles.get(i).map_or_else(
        || Cow::Owned(format!("#{i}")),
        |v| Cow::Borrowed(v.name.as_str()),
    )
}

/// Rows of `trajectory.csv` between two calls of the callback of
/// [`write_trajectory_csv_with`] (default 8,192: a few milliseconds of writing).
pub const CSV_PROGRESS_ROWS: u64 = 8192;

/// Write the trajectory as CSV (header [`TRAJECTORY_HEADER`], one row per recorded time per
/// vehicle, in time then scenario order) to `w`.
pub fn write_trajectory_csv(w: &mut dyn Write, out: &RunOutput) -> io::Result<()> {
    write_trajectory_csv_with(w, out, &mut |_, _| Ok(()))
}

/// As [`write_trajectory_csv`], calling `progress(rows_written, rows_total)` every
/// [`CSV_PROGRESS_ROWS`] rows and after the last; an error it returns stops the writing and is
/// returned (the command line stops so on SIGINT and SIGTERM). The bytes are the same.
pub fn write_trajectory_csv_with(
    w: &mut dyn Write,
    out: &RunOutput,
    progress: &mut dyn FnMut(u64, u64) -> io::Result<()>,
) -> io::Result<()> {
    let rec = &out.recording;
    let names: Vec<String> = (0..rec.vehicles)
        .map(|i| csv_field(&vehicle_name(out, i)).into_owned())
        .collect();
    let total = (rec.times.len() as u64).saturating_mul(names.len() as u64);
    let mut rows = 0u64;
    writeln!(w, "{TRAJECTORY_HEADER}")?;
    for (k, t) in rec.times.iter().enumerate() {
        for (s, name) in rec.at(k).iter().zip(&names) {
            writeln!(
                w,
                "{t},{name},{},{},{},{},{},{}",
                s.x, s.y, s.psi, s.u, s.v, s.r
            )?;
            rows += 1;
            if rows.is_multiple_of(CSV_PROGRESS_ROWS) {
                progress(rows, total)?;
            }
        }
    }
    progress(rows, total)
}

/// Write the summary as pretty JSON with a trailing newline to `w`.
pub fn write_summary_json(w: &mut dyn Write, out: &RunOutput) -> io::Result<()> {
    serde_json::to_writer_pretty(&mut *w, &out.summary)?;
    writeln!(w)
}

/// Create the run directory `dir` (and its parents) if it does not exist. `towfleet run` calls
/// it before the simulation, so that an unwritable output directory fails before the work.
pub fn create_run_dir(dir: &Path) -> Result<(), OutputError> {
    fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })
}

/// Create `dir` if needed and write `trajectory.csv`, `summary.json` and `scene.json` into it
/// (atomically), without plots. Returns the written paths.
pub fn write_data(dir: &Path, out: &RunOutput) -> Result<Vec<PathBuf>, OutputError> {
    create_run_dir(dir)?;
    let csv = dir.join(TRAJECTORY_FILE);
    write_atomic(&csv, |w| write_trajectory_csv(w, out))?;
    let json = write_summary(dir, out)?;
    let scene = write_scene(dir, out)?;
    let mut written = vec![csv, json, scene];
    written.extend(write_tow(dir, out)?);
    Ok(written)
}

/// With a tow, write `tow.csv` and `cable.csv` into the existing directory `dir`
/// (atomically). Returns their paths (none without a tow).
pub fn write_tow(dir: &Path, out: &RunOutput) -> Result<Vec<PathBuf>, OutputError> {
    let Some(tow) = &out.tow else {
        return Ok(Vec::new());
    };
    let series = dir.join(TOW_FILE);
    write_atomic(&series, |w| {
        writeln!(w, "{TOW_HEADER}")?;
        for k in 0..tow.times.len() {
            let (s, d, t, f) = (tow.ship[k], tow.depressor[k], tow.tensions[k], tow.force[k]);
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                tow.times[k], s.x, s.y, d.x, d.y, d.z, t[0], t[1], t[2], t[3], f.x, f.y
            )?;
        }
        Ok(())
    })?;
    let shape = dir.join(CABLE_FILE);
    write_atomic(&shape, |w| {
        writeln!(w, "{CABLE_HEADER}")?;
        for (k, t) in tow.times.iter().enumerate() {
            let row = &tow.nodes[k * tow.nodes_per_record..(k + 1) * tow.nodes_per_record];
            for (j, p) in row.iter().enumerate() {
                let (cable, node) = if j < tow.primary_nodes {
                    ("primary", j)
                } else {
                    ("secondary", j - tow.primary_nodes)
                };
                writeln!(w, "{t},{cable},{node},{},{},{}", p.x, p.y, p.z)?;
            }
        }
        Ok(())
    })?;
    Ok(vec![series, shape])
}

/// The scene of a run as JSON, what the plots draw for downstream tools: `name`; `vehicles`
/// (`name`, `role`, `kind`, `radius` m, `target` m or null), in scenario order; `links`
/// (`[tail, head]` vehicle indices); `obstacles` (`centre` m at t = 0, `radius` m,
/// `safety_distance` m from the centre, `velocity` m/s or null, `path` (`points` m from the
/// centre on, `speed` m/s, `loop`) or null); `shapes` (`kind` `"polygon"` or `"polyline"`, `name` or null, `points`
/// `[[x, y], ...]` m, `margin` m from the boundary); `target` (m) or null.
pub fn scene_json(out: &RunOutput) -> serde_json::Value {
    use serde_json::json;
    let scene = &out.scene;
    json!({
        "name": scene.name,
        "vehicles": scene.vehicles,
        "links": scene.links,
        "obstacles": scene.obstacles.iter().map(|o| json!({
            "centre": [o.centre.x, o.centre.y],
            "radius": o.radius,
            "safety_distance": o.safety_distance,
            "velocity": match &o.motion {
                ObstacleMotion::Velocity(v) => json!([v.x, v.y]),
                _ => serde_json::Value::Null,
            },
            "path": match &o.motion {
                ObstacleMotion::Path(p) => json!({
                    "points": p.points().iter().map(|q| [q.x, q.y]).collect::<Vec<_>>(),
                    "speed": p.speed(),
                    "loop": p.looping(),
                }),
                _ => serde_json::Value::Null,
            },
        })).collect::<Vec<_>>(),
        "shapes": scene.shapes.iter().map(|s| json!({
            "kind": s.kind,
            "name": s.name,
            "points": s.points.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>(),
            "margin": s.margin,
        })).collect::<Vec<_>>(),
        "target": scene.target.map(|t| [t.x, t.y]),
    })
}

/// Write `scene.json` ([`scene_json`], pretty, with a trailing newline) into the existing
/// directory `dir` (atomically). Returns its path.
pub fn write_scene(dir: &Path, out: &RunOutput) -> Result<PathBuf, OutputError> {
    let path = dir.join(SCENE_FILE);
    let mut bytes =
        serde_json::to_vec_pretty(&scene_json(out)).map_err(|source| OutputError::Json {
            path: path.clone(),
            source,
        })?;
    bytes.push(b'\n');
    write_atomic(&path, |w| w.write_all(&bytes))?;
    Ok(path)
}

/// Write `summary.json` into the existing directory `dir` (atomically). Returns its path.
pub fn write_summary(dir: &Path, out: &RunOutput) -> Result<PathBuf, OutputError> {
    let json = dir.join(SUMMARY_FILE);
    // Serialize first so that a serialization failure is reported as such, not as an io error.
    let mut bytes =
        serde_json::to_vec_pretty(&out.summary).map_err(|source| OutputError::Json {
            path: json.clone(),
            source,
        })?;
    bytes.push(b'\n');
    write_atomic(&json, |w| w.write_all(&bytes))?;
    Ok(json)
}

/// Create `dir` if needed and write everything a run produces into it, each file atomically:
/// `trajectory.csv`, `summary.json`, `scene.json` and the plots of [`crate::plot::plot_run`] (SVG and PNG).
/// Returns the written paths.
///
/// # Example
///
/// ```
/// # use towfleet_sim::*;
/// # let out = RunOutput {
/// #     scene: SceneInfo { name: "doc".into(), links: vec![], obstacles: vec![], shapes: vec![], target: None,
/// #         vehicles: vec![VehicleInfo { name: "A".into(), role: Role::Leader, kind: "kinematic",
/// #             ..VehicleInfo::default() }] },
/// #     recording: Recording { vehicles: 1, times: vec![0.0, 0.1],
/// #         samples: vec![Sample::default(), Sample { x: 0.1, u: 1.0, ..Sample::default() }] },
/// #     summary: Summary { scenario: "doc".into(), method: "nsb", path_length_m: vec![0.1],
/// #         steps: 1, simulated_time_s: 0.1, ..Summary::default() },
/// #     tow: None,
/// # };
/// let dir = std::env::temp_dir().join(format!("towfleet-doc-run-{}", std::process::id()));
/// let written = towfleet_cli::output::write_run(&dir, &out).unwrap();
/// assert!(written.iter().any(|p| p.ends_with("trajectory.csv")));
/// assert!(written.iter().any(|p| p.ends_with("paths.png")));
/// # std::fs::remove_dir_all(&dir).unwrap();
/// ```
pub fn write_run(dir: &Path, out: &RunOutput) -> Result<Vec<PathBuf>, OutputError> {
    let mut written = write_data(dir, out)?;
    written.extend(crate::plot::plot_run(dir, out)?);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_path_is_hidden_in_the_same_directory() {
        let pid = std::process::id();
        assert_eq!(
            temp_path(Path::new("runs/x/trajectory.csv"), None),
            PathBuf::from(format!("runs/x/.trajectory.csv.tmp-{pid}"))
        );
        assert_eq!(
            temp_path(Path::new("paths.png"), Some("png")),
            PathBuf::from(format!(".paths.png.tmp-{pid}.png"))
        );
    }

    #[test]
    fn csv_fields_are_quoted_only_when_needed() {
        assert_eq!(csv_field("AUV1"), "AUV1");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
    }
}
