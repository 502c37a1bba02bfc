//! `towfleet sweep SPEC` and `towfleet sweep merge DIR...`: a sweep's folder on disk
//! (`docs/sweeps.md`). The spec, its expansion into runs and the runs themselves are
//! [`towfleet_sim::sweep`]'s; this module writes their rows and figures.
//!
//! A sweep folder `DIR` holds:
//!
//! - `manifest.json`: the spec's name and hash, the number of runs and chunks, the columns;
//! - `spec.toml`, `base.toml`: copies of the spec and of its base scenario;
//! - `chunks/chunk-NNNNNN.csv`: each chunk's rows (header included), written atomically
//!   (a temporary file renamed into place) as soon as the chunk is done;
//! - `results.csv`: every row of the chunks present, in run order (one header);
//! - when every chunk is present: `aggregate.csv` (grouped by the axes) and the figures
//!   `success.svg/png` and, for two plot axes, `success-map.svg/png`.
//!
//! A sweep started again into the same folder skips the chunks already there (after checking
//! that the folder's manifest has the same spec hash), so an interrupted sweep goes on where it
//! stopped; SIGINT and SIGTERM stop it after the chunks under way, which are kept. While it
//! runs it holds the lock `.DIR.lock` beside the folder, as `towfleet run` does. A folder that
//! is neither empty nor a sweep folder, or that holds another spec's sweep, is refused
//! (exit 2).
//!
//! `merge` joins the chunks of shard folders (`--shard K/N`) into one folder, refusing folders
//! of different specs, a chunk present in two folders and chunks present in none, naming them.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use towfleet_sim::sweep::{Aggregator, Control, CsvTable, SweepSpec, aggregate_csv, csv_header};

use crate::interrupt::Interrupt;
use crate::output::{OutputError, write_atomic};
use crate::progress::Progress;
use crate::rundir::{Lock, split};
use crate::{Failure, sweep_plot};

/// The manifest's file name.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The folder of the chunk files.
pub const CHUNKS_DIR: &str = "chunks";
/// Every row, in run order.
pub const RESULTS_FILE: &str = "results.csv";
/// The aggregate table.
pub const AGGREGATE_FILE: &str = "aggregate.csv";
/// The copy of the spec.
pub const SPEC_COPY: &str = "spec.toml";
/// The copy of the base scenario.
pub const BASE_COPY: &str = "base.toml";
/// The manifest's format.
const FORMAT: &str = "towfleet-sweep/1";

/// Why a folder cannot take or give a sweep's results (exit 2).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FolderError {
    /// The folder exists and is not a sweep folder.
    #[error(
        "refusing to use {}: {reason}, so it is not a towfleet sweep folder (one holds \
         manifest.json); choose another --out",
        path.display()
    )]
    NotASweepFolder {
        /// The folder.
        path: PathBuf,
        /// What disqualifies it.
        reason: String,
    },
    /// The folder holds a sweep of another spec (or base scenario).
    #[error(
        "{} holds sweep '{theirs_name}' of spec hash {theirs}, not this spec's {ours} ('{ours_name}'): \
         the spec, its base scenario or towfleet's version changed; choose another --out or remove the folder",
        path.display()
    )]
    OtherSpec {
        /// The folder.
        path: PathBuf,
        /// Its manifest's hash.
        theirs: String,
        /// Its manifest's name.
        theirs_name: String,
        /// The spec's hash.
        ours: String,
        /// The spec's name.
        ours_name: String,
    },
    /// Shard folders of different specs.
    #[error(
        "cannot merge {} (sweep '{second_name}', spec hash {second}) with {} (sweep '{first_name}', \
         spec hash {first}): they are shards of different specs",
        second_dir.display(),
        first_dir.display()
    )]
    Mismatch {
        /// The first folder.
        first_dir: PathBuf,
        /// Its hash.
        first: String,
        /// Its name.
        first_name: String,
        /// The folder that differs.
        second_dir: PathBuf,
        /// Its hash.
        second: String,
        /// Its name.
        second_name: String,
    },
    /// A chunk is in two shard folders.
    #[error(
        "chunk {chunk} (runs {first_run} to {last_run}) is in both {} and {}: the shards overlap",
        a.display(),
        b.display()
    )]
    Overlap {
        /// The chunk.
        chunk: u64,
        /// Its first run.
        first_run: u64,
        /// Its last run.
        last_run: u64,
        /// One folder.
        a: PathBuf,
        /// The other.
        b: PathBuf,
    },
    /// Chunks in none of the shard folders.
    #[error(
        "{count} of {chunks} chunks are in none of the folders: {which}; run their shards first"
    )]
    Missing {
        /// How many are missing.
        count: u64,
        /// The sweep's chunks.
        chunks: u64,
        /// The first few, with their runs.
        which: String,
    },
    /// A manifest or a chunk file that does not read back as this spec's.
    #[error("{}: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

fn bad(e: impl std::error::Error + 'static) -> Failure {
    Failure::BadInput(Box::new(e))
}

fn io_error(path: &Path, source: std::io::Error) -> Failure {
    Failure::Output(OutputError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// What `towfleet sweep SPEC` was asked to do.
#[derive(Debug)]
pub(crate) struct SweepArgs {
    pub spec: PathBuf,
    pub out: Option<PathBuf>,
    pub shard: Option<(u64, u64)>,
    pub jobs: usize,
    pub only: Option<u64>,
    pub write_scenario: Option<u64>,
    pub plots: bool,
}

/// `K/N` with 1 ≤ K ≤ N ≤ 1,000,000.
pub(crate) fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let (k, n) = s
        .split_once('/')
        .ok_or_else(|| format!("'{s}' is not K/N (e.g. 3/8)"))?;
    let k: u64 = k
        .trim()
        .parse()
        .map_err(|_| format!("'{k}' is not a number"))?;
    let n: u64 = n
        .trim()
        .parse()
        .map_err(|_| format!("'{n}' is not a number"))?;
    if n == 0 || n > 1_000_000 || k == 0 || k > n {
        return Err(format!(
            "shard {k}/{n}: K must be 1 to N and N 1 to 1,000,000"
        ));
    }
    Ok((k, n))
}

/// The chunk file of chunk `c`.
fn chunk_path(dir: &Path, c: u64) -> PathBuf {
    dir.join(CHUNKS_DIR).join(format!("chunk-{c:06}.csv"))
}

/// The chunk index of a chunk file name, if it is one.
fn chunk_index(name: &str) -> Option<u64> {
    let digits = name.strip_prefix("chunk-")?.strip_suffix(".csv")?;
    (digits.len() >= 6 && digits.bytes().all(|b| b.is_ascii_digit()))
        .then(|| digits.parse().ok())
        .flatten()
}

/// The manifest of `spec`.
fn manifest(spec: &SweepSpec) -> Value {
    let axes: Vec<Value> = spec
        .axes
        .iter()
        .map(|a| {
            json!({
                "name": a.name,
                "field": a.field,
                "polar": a.polar.map(|p| p.name()),
                "columns": a.columns(),
                "values": a.values.len(),
            })
        })
        .collect();
    let plot: Vec<&str> = spec
        .plot_axes
        .iter()
        .map(|&i| spec.axes[i].name.as_str())
        .collect();
    json!({
        "format": FORMAT,
        "towfleet": env!("CARGO_PKG_VERSION"),
        "name": spec.name,
        "spec": spec.origin,
        "base": spec.base_origin,
        "spec_hash": spec.hash_hex(),
        "seed": spec.seed,
        "repetitions": spec.repetitions,
        "runs": spec.runs(),
        "chunk_runs": spec.chunk_runs,
        "chunks": spec.chunks(),
        "axes": axes,
        "axis_columns": spec.axis_columns(),
        "plot_axes": plot,
        "success_min_safety_margin_m": spec.success.min_safety_margin,
        "columns": spec.header(),
    })
}

/// What a folder's manifest says (the fields the results need).
#[derive(Debug, Clone)]
struct Manifest {
    name: String,
    hash: String,
    runs: u64,
    chunk_runs: u64,
    chunks: u64,
    columns: Vec<String>,
    axis_columns: Vec<String>,
    /// The axes' names.
    axis_names: Vec<String>,
    plot_axes: Vec<String>,
    text: String,
}

impl Manifest {
    fn read(dir: &Path) -> Result<Option<Manifest>, Failure> {
        let path = dir.join(MANIFEST_FILE);
        let text = match fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => {
                return Err(bad(FolderError::Corrupt {
                    path,
                    reason: e.to_string(),
                }));
            }
        };
        let corrupt = |reason: &str| {
            bad(FolderError::Corrupt {
                path: path.clone(),
                reason: reason.to_string(),
            })
        };
        let v: Value = serde_json::from_str(&text).map_err(|e| corrupt(&e.to_string()))?;
        if v.get("format").and_then(Value::as_str) != Some(FORMAT) {
            return Err(corrupt(&format!("not a {FORMAT} manifest")));
        }
        let s = |k: &str| v.get(k).and_then(Value::as_str).map(str::to_string);
        let n = |k: &str| v.get(k).and_then(Value::as_u64);
        let list = |k: &str| -> Option<Vec<String>> {
            v.get(k)?
                .as_array()?
                .iter()
                .map(|x| x.as_str().map(str::to_string))
                .collect()
        };
        let m = (|| {
            Some(Manifest {
                name: s("name")?,
                hash: s("spec_hash")?,
                runs: n("runs")?,
                chunk_runs: n("chunk_runs")?.max(1),
                chunks: n("chunks")?,
                columns: list("columns")?,
                axis_columns: list("axis_columns")?,
                axis_names: v
                    .get("axes")?
                    .as_array()?
                    .iter()
                    .map(|a| a.get("name")?.as_str().map(str::to_string))
                    .collect::<Option<_>>()?,
                plot_axes: list("plot_axes")?,
                text: text.clone(),
            })
        })();
        m.map(Some)
            .ok_or_else(|| corrupt("a field is missing or of the wrong type"))
    }

    fn chunk_runs(&self, c: u64) -> (u64, u64) {
        let first = c * self.chunk_runs;
        (
            first,
            (first + self.chunk_runs).min(self.runs).saturating_sub(1),
        )
    }
}

/// Prepares `dir` for `spec`'s results: refuses what is not a sweep folder or holds another
/// spec's, takes the lock, removes killed runs' temporary files, writes the manifest and the
/// copies. Returns the lock (held until dropped).
fn open_folder(
    dir: &Path,
    spec_name: &str,
    hash: &str,
    manifest_text: &str,
    copies: &[(&str, &str)],
) -> Result<Lock, Failure> {
    let (parent, name) = split(dir).map_err(|_| {
        bad(FolderError::NotASweepFolder {
            path: dir.to_path_buf(),
            reason: "it names the current folder, a parent or the root (give a folder name)".into(),
        })
    })?;
    fs::create_dir_all(&parent).map_err(|e| io_error(&parent, e))?;
    let lock = Lock::acquire(dir, &parent.join(format!(".{name}.lock")))?;
    match fs::symlink_metadata(dir) {
        Ok(meta) if meta.file_type().is_symlink() => {
            return Err(bad(FolderError::NotASweepFolder {
                path: dir.to_path_buf(),
                reason: "it is a symbolic link (give the folder it points to)".into(),
            }));
        }
        Ok(meta) if !meta.is_dir() => {
            return Err(bad(FolderError::NotASweepFolder {
                path: dir.to_path_buf(),
                reason: "it is a file".into(),
            }));
        }
        Ok(_) => match Manifest::read(dir)? {
            Some(m) if m.hash != hash => {
                return Err(bad(FolderError::OtherSpec {
                    path: dir.to_path_buf(),
                    theirs: m.hash,
                    theirs_name: m.name,
                    ours: hash.to_string(),
                    ours_name: spec_name.to_string(),
                }));
            }
            Some(_) => {}
            None => {
                if let Some(entry) = fs::read_dir(dir)
                    .map_err(|e| io_error(dir, e))?
                    .flatten()
                    .find(|e| !is_temp(&e.file_name().to_string_lossy()))
                {
                    return Err(bad(FolderError::NotASweepFolder {
                        path: dir.to_path_buf(),
                        reason: format!(
                            "it holds {} and no {MANIFEST_FILE}",
                            entry.file_name().to_string_lossy()
                        ),
                    }));
                }
            }
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io_error(dir, e)),
    }
    // The manifest first: a folder killed right after holds it, and is a sweep folder.
    fs::create_dir_all(dir).map_err(|e| io_error(dir, e))?;
    write_atomic(&dir.join(MANIFEST_FILE), |w| {
        w.write_all(manifest_text.as_bytes())
    })?;
    let chunks = dir.join(CHUNKS_DIR);
    fs::create_dir_all(&chunks).map_err(|e| io_error(&chunks, e))?;
    for folder in [dir, chunks.as_path()] {
        for entry in fs::read_dir(folder)
            .map_err(|e| io_error(folder, e))?
            .flatten()
        {
            if is_temp(&entry.file_name().to_string_lossy()) {
                let _ = fs::remove_file(entry.path());
            }
        }
    }
    for (file, text) in copies {
        write_atomic(&dir.join(file), |w| w.write_all(text.as_bytes()))?;
    }
    Ok(lock)
}

/// A temporary file of an atomic write (`.<name>.tmp-<pid>`, possibly with an extension).
fn is_temp(name: &str) -> bool {
    name.starts_with('.') && name.contains(".tmp-")
}

/// The chunk files present in `dir`, by index.
fn present_chunks(dir: &Path) -> Result<BTreeMap<u64, PathBuf>, Failure> {
    let chunks = dir.join(CHUNKS_DIR);
    let mut out = BTreeMap::new();
    let entries = match fs::read_dir(&chunks) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(out),
        Err(e) => return Err(io_error(&chunks, e)),
    };
    for entry in entries.flatten() {
        if let Some(c) = chunk_index(&entry.file_name().to_string_lossy()) {
            out.insert(c, entry.path());
        }
    }
    Ok(out)
}

/// A chunk file's rows, checked against the manifest: its header and its runs.
fn read_chunk(path: &Path, m: &Manifest, c: u64) -> Result<CsvTable, Failure> {
    let corrupt = |reason: String| {
        bad(FolderError::Corrupt {
            path: path.to_path_buf(),
            reason,
        })
    };
    let text = fs::read_to_string(path).map_err(|e| corrupt(e.to_string()))?;
    let table = CsvTable::parse(&text).map_err(|e| corrupt(e.to_string()))?;
    if table.header != m.columns {
        return Err(corrupt(
            "its header is not the manifest's columns (remove the file to compute it again)".into(),
        ));
    }
    let (first, last) = m.chunk_runs(c);
    let runs: Vec<&str> = table.rows.iter().map(|r| r[0].as_str()).collect();
    let expected: Vec<String> = (first..=last).map(|k| k.to_string()).collect();
    if c >= m.chunks || runs != expected.iter().map(String::as_str).collect::<Vec<_>>() {
        return Err(corrupt(format!(
            "it does not hold runs {first} to {last} in order (remove the file to compute it again)"
        )));
    }
    Ok(table)
}

/// Writes `results.csv` from the chunks present and, when all are, `aggregate.csv` and the
/// figures. Returns (rows written, successes, valid runs, whether complete, files written).
fn finish(dir: &Path, m: &Manifest, plots: bool) -> Result<Outcome, Failure> {
    let present = present_chunks(dir)?;
    let complete = (0..m.chunks).all(|c| present.contains_key(&c));
    let mut aggregator =
        Aggregator::new(&m.columns, &m.axis_columns).map_err(|e| Failure::Internal(Box::new(e)))?;
    let header = csv_header(&m.columns);
    let results = dir.join(RESULTS_FILE);
    let mut rows = 0u64;
    let mut failure = None;
    write_atomic(&results, |w| {
        w.write_all(header.as_bytes())?;
        for (&c, path) in &present {
            let table = match read_chunk(path, m, c) {
                Ok(t) => t,
                Err(f) => {
                    failure = Some(f);
                    return Err(std::io::Error::other("a chunk does not read back"));
                }
            };
            let text = fs::read_to_string(path)?;
            // The rows as written: the file after its header line.
            let body = text.split_once('\n').map_or("", |(_, rest)| rest);
            w.write_all(body.as_bytes())?;
            rows += table.rows.len() as u64;
            aggregator.add(&table.rows);
        }
        Ok(())
    })
    .map_err(|e| failure.take().unwrap_or(Failure::Output(e)))?;
    let groups = aggregator.finish();
    let (successes, valid) = groups
        .iter()
        .fold((0, 0), |(s, v), g| (s + g.successes, v + g.valid));
    let mut files = vec![results];
    if complete {
        let agg = dir.join(AGGREGATE_FILE);
        let text = aggregate_csv(&m.axis_columns, &groups);
        write_atomic(&agg, |w| w.write_all(text.as_bytes()))?;
        files.push(agg);
        if plots && !m.plot_axes.is_empty() {
            files.extend(plot(dir, m)?);
        }
    }
    Ok(Outcome {
        rows,
        successes,
        valid,
        complete,
        files,
    })
}

/// What a sweep folder holds after [`run_into`] (or `merge`) wrote its results.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// Rows in `results.csv`.
    pub rows: u64,
    /// Successful runs among them.
    pub successes: u64,
    /// Valid runs (status `ok`) among them.
    pub valid: u64,
    /// Whether every chunk of the sweep is present.
    pub complete: bool,
    /// The files written (`results.csv`, then `aggregate.csv` and the figures).
    pub files: Vec<PathBuf>,
}

/// The figures of the plot axes, from `results.csv` grouped by them (other axes pooled).
fn plot(dir: &Path, m: &Manifest) -> Result<Vec<PathBuf>, Failure> {
    let group = |by: &[String]| -> Result<Vec<towfleet_sim::sweep::Group>, Failure> {
        let mut a = Aggregator::new(&m.columns, by).map_err(|e| Failure::Internal(Box::new(e)))?;
        for (&c, path) in &present_chunks(dir)? {
            a.add(&read_chunk(path, m, c)?.rows);
        }
        Ok(a.finish())
    };
    let pooled = |used: &[String]| {
        let others: Vec<&str> = m
            .axis_names
            .iter()
            .filter(|c| !used.contains(c))
            .map(String::as_str)
            .collect();
        if others.is_empty() {
            String::new()
        } else {
            format!(" (pooled over {})", others.join(", "))
        }
    };
    let mut files = Vec::new();
    let x = &m.plot_axes[0];
    let one = [x.clone()];
    let title = format!("{}: success rate{}", m.name, pooled(&one));
    files.extend(sweep_plot::plot_line(dir, &title, x, &group(&one)?)?);
    if let Some(y) = m.plot_axes.get(1) {
        let two = [x.clone(), y.clone()];
        let title = format!("{}: success rate{}", m.name, pooled(&two));
        files.extend(sweep_plot::plot_map(dir, &title, x, y, &group(&two)?)?);
    }
    Ok(files)
}

/// `runs/`-like default folder: `sweeps/<name>` (name sanitised as `towfleet run` does).
fn default_dir(name: &str) -> PathBuf {
    let run = crate::default_out_dir(name);
    Path::new("sweeps").join(run.file_name().unwrap_or_default())
}

/// `towfleet sweep SPEC ...`.
pub(crate) fn sweep(args: SweepArgs) -> Result<(), Failure> {
    let spec = SweepSpec::load_file(&args.spec).map_err(bad)?;
    for w in spec.warnings() {
        eprintln!("warning: {} (base scenario): {w}", spec.base_origin);
    }
    if let Some(k) = args.write_scenario {
        print!("{}", spec.scenario_text(k).map_err(bad)?);
        return Ok(());
    }
    if let Some(k) = args.only {
        let row = spec.run(k).map_err(bad)?;
        print!("{}{}", csv_header(spec.header()), row.csv());
        return Ok(());
    }
    let dir = args.out.unwrap_or_else(|| default_dir(&spec.name));
    let interrupt = Interrupt::install().map_err(|e| Failure::Internal(Box::new(e)))?;
    let control = Control::default();
    let options = FolderRun {
        threads: args.jobs,
        shard: args.shard,
        plots: args.plots,
    };
    let label = format!("sweep {}", spec.name);
    let mut progress: Option<Progress> = None;
    let result = run_into(&spec, &dir, &options, &control, &mut |done, total, rate| {
        if interrupt.pending().is_some() {
            control.stop.store(true, Ordering::Relaxed);
        }
        progress
            .get_or_insert_with(|| Progress::new(total, true))
            .counter(&label, done, total, rate);
    });
    if let Some(mut p) = progress {
        p.finish();
    }
    let report = result?;
    if let Some(signal) = interrupt.pending() {
        let kept = present_chunks(&dir)?.len();
        return Err(Failure::Interrupted(
            signal,
            format!(
                "interrupted by {}: {kept} of {} chunks are done and kept in {}; run the same \
                 command again to go on",
                signal.name,
                spec.chunks(),
                dir.join(CHUNKS_DIR).display()
            )
            .into(),
        ));
    }
    let Some(outcome) = &report.outcome else {
        return Err(Failure::Internal(
            "the sweep stopped without a signal".into(),
        ));
    };
    let shard = match args.shard {
        Some((k, n)) => format!(", shard {k}/{n}"),
        None => String::new(),
    };
    println!(
        "sweep          {} ({} runs in {} chunks{shard}; spec hash {})",
        spec.name,
        spec.runs(),
        spec.chunks(),
        spec.hash_hex()
    );
    let (computed, elapsed, threads, before) = (
        report.computed,
        report.elapsed_s,
        report.threads,
        report.before,
    );
    println!(
        "computed       {computed} runs in {elapsed:.1} s ({:.1} runs/s on {threads} thread{}); {before} were done before",
        computed as f64 / elapsed.max(1e-9),
        if threads == 1 { "" } else { "s" }
    );
    self::report(&dir, outcome, spec.runs());
    Ok(())
}

/// How [`run_into`] runs a sweep into its folder (the options of `towfleet sweep SPEC`).
#[derive(Clone, Debug, Default)]
pub struct FolderRun {
    /// Worker threads (`--jobs`; 0: the machine's parallelism).
    pub threads: usize,
    /// This shard's chunks only (`--shard K/N`).
    pub shard: Option<(u64, u64)>,
    /// Write the figures once every chunk is present (not `--no-plots`).
    pub plots: bool,
}

/// What [`run_into`] did.
#[derive(Debug)]
pub struct FolderReport {
    /// Runs computed now.
    pub computed: u64,
    /// Runs of this shard already in the folder before.
    pub before: u64,
    /// Runs of this shard.
    pub total: u64,
    /// Worker threads used.
    pub threads: usize,
    /// Wall time of the computation (s).
    pub elapsed_s: f64,
    /// The folder's results (`results.csv`, and when complete `aggregate.csv` and the
    /// figures); `None` when `control.stop` was set during the runs, the chunks finished so far
    /// being kept and `results.csv` left as it was.
    pub outcome: Option<Outcome>,
}

/// Runs `spec` into the sweep folder `dir` as `towfleet sweep SPEC --out DIR` does (the
/// module docs): refuses a folder that is not a sweep folder or holds another spec's, holds
/// its lock, skips the chunks already there, writes each finished chunk at once and then
/// `results.csv`, `aggregate.csv` and the figures. Setting `control.stop` (from `tick`, which
/// is called about every 50 ms with the runs done of this shard, their total and the rate in
/// runs/s) stops it after the chunks under way; it then returns without an outcome. Installs no
/// signal handler and prints nothing.
///
/// # Errors
///
/// [`Failure`]s of the folder (exit 2), of writing a file (exit 3), or internal.
pub fn run_into(
    spec: &SweepSpec,
    dir: &Path,
    options: &FolderRun,
    control: &Control,
    tick: &mut dyn FnMut(u64, u64, f64),
) -> Result<FolderReport, Failure> {
    let manifest_value = manifest(spec);
    let mut manifest_text = serde_json::to_string_pretty(&manifest_value)
        .map_err(|e| Failure::Internal(Box::new(e)))?;
    manifest_text.push('\n');
    let _lock = open_folder(
        dir,
        &spec.name,
        &spec.hash_hex(),
        &manifest_text,
        &[(SPEC_COPY, spec.text()), (BASE_COPY, spec.base_text())],
    )?;
    let m = Manifest::read(dir)?.ok_or_else(|| {
        Failure::Internal(format!("{} has no manifest after writing it", dir.display()).into())
    })?;
    let (k, n) = options.shard.unwrap_or((1, 1));
    let mine = spec.shard_chunks(k, n);
    let present = present_chunks(dir)?;
    for (&c, path) in &present {
        read_chunk(path, &m, c)?;
    }
    let todo: Vec<u64> = mine
        .iter()
        .copied()
        .filter(|c| !present.contains_key(c))
        .collect();
    let total: u64 = mine
        .iter()
        .map(|&c| spec.chunk_range(c).end - spec.chunk_range(c).start)
        .sum();
    let before: u64 = mine
        .iter()
        .filter(|c| present.contains_key(c))
        .map(|&c| spec.chunk_range(c).end - spec.chunk_range(c).start)
        .sum();
    let threads = if options.threads == 0 {
        std::thread::available_parallelism().map_or(1, |p| p.get())
    } else {
        options.threads
    };
    let header = csv_header(spec.header());
    let write_chunk = |c: u64, rows: Vec<towfleet_sim::sweep::Row>| -> Result<(), OutputError> {
        write_atomic(&chunk_path(dir, c), |w| {
            w.write_all(header.as_bytes())?;
            for r in &rows {
                w.write_all(r.csv().as_bytes())?;
            }
            Ok(())
        })
    };
    let start = Instant::now();
    let done_before = control.runs_done.load(Ordering::Relaxed);
    let result = std::thread::scope(|s| {
        let worker = s.spawn(|| spec.run_chunks(&todo, threads, control, &write_chunk));
        while !worker.is_finished() {
            std::thread::sleep(Duration::from_millis(50));
            let done = control.runs_done.load(Ordering::Relaxed) - done_before;
            let rate = done as f64 / start.elapsed().as_secs_f64();
            tick(before + done, total, rate);
        }
        worker.join()
    });
    let elapsed_s = start.elapsed().as_secs_f64();
    let computed = control.runs_done.load(Ordering::Relaxed) - done_before;
    match result {
        Ok(r) => r?,
        Err(_) => return Err(Failure::Internal("a sweep worker panicked".into())),
    }
    let outcome = if control.stop.load(Ordering::Relaxed) {
        None
    } else {
        Some(finish(dir, &m, options.plots)?)
    };
    Ok(FolderReport {
        computed,
        before,
        total,
        threads,
        elapsed_s,
        outcome,
    })
}

/// The closing lines of `sweep` and `merge`.
fn report(dir: &Path, o: &Outcome, runs: u64) {
    let rate = if o.valid > 0 {
        format!(
            "{:.1} % ({} of {} valid runs)",
            100.0 * o.successes as f64 / o.valid as f64,
            o.successes,
            o.valid
        )
    } else {
        "no valid run".into()
    };
    println!("success        {rate}");
    if o.valid < o.rows {
        println!(
            "not valid      {} runs (status invalid or failed: see the error column)",
            o.rows - o.valid
        );
    }
    if !o.complete {
        println!(
            "incomplete     {} of {runs} runs in {}: run the other shards and `towfleet sweep merge`",
            o.rows,
            dir.display()
        );
    }
    let names: Vec<String> = o
        .files
        .iter()
        .filter_map(|p| p.file_name().map(|f| f.to_string_lossy().into_owned()))
        .collect();
    println!("output         {} ({})", dir.display(), names.join(", "));
}

/// `towfleet sweep merge DIR... --out OUT`.
pub(crate) fn merge(dirs: &[PathBuf], out: &Path, plots: bool) -> Result<(), Failure> {
    let mut manifests = Vec::with_capacity(dirs.len());
    for d in dirs {
        let m = Manifest::read(d)?.ok_or_else(|| {
            bad(FolderError::NotASweepFolder {
                path: d.clone(),
                reason: format!("it has no {MANIFEST_FILE}"),
            })
        })?;
        manifests.push(m);
    }
    let Some(first) = manifests.first().cloned() else {
        return Err(Failure::BadInput("give at least one shard folder".into()));
    };
    for (d, m) in dirs.iter().zip(&manifests).skip(1) {
        if m.hash != first.hash {
            return Err(bad(FolderError::Mismatch {
                first_dir: dirs[0].clone(),
                first: first.hash.clone(),
                first_name: first.name.clone(),
                second_dir: d.clone(),
                second: m.hash.clone(),
                second_name: m.name.clone(),
            }));
        }
    }
    let mut sources: BTreeMap<u64, PathBuf> = BTreeMap::new();
    let mut owner: BTreeMap<u64, PathBuf> = BTreeMap::new();
    for d in dirs {
        for (c, path) in present_chunks(d)? {
            if let Some(other) = owner.get(&c) {
                let (first_run, last_run) = first.chunk_runs(c);
                return Err(bad(FolderError::Overlap {
                    chunk: c,
                    first_run,
                    last_run,
                    a: other.clone(),
                    b: d.clone(),
                }));
            }
            read_chunk(&path, &first, c)?;
            owner.insert(c, d.clone());
            sources.insert(c, path);
        }
    }
    let missing: Vec<u64> = (0..first.chunks)
        .filter(|c| !sources.contains_key(c))
        .collect();
    if !missing.is_empty() {
        let which: Vec<String> = missing
            .iter()
            .take(8)
            .map(|&c| {
                let (a, b) = first.chunk_runs(c);
                format!("{c} (runs {a} to {b})")
            })
            .collect();
        let more = if missing.len() > 8 {
            format!(" and {} more", missing.len() - 8)
        } else {
            String::new()
        };
        return Err(bad(FolderError::Missing {
            count: missing.len() as u64,
            chunks: first.chunks,
            which: format!("{}{more}", which.join(", ")),
        }));
    }
    let read = |file: &str| fs::read_to_string(dirs[0].join(file)).unwrap_or_default();
    let (spec_copy, base_copy) = (read(SPEC_COPY), read(BASE_COPY));
    let _lock = open_folder(
        out,
        &first.name,
        &first.hash,
        &first.text,
        &[(SPEC_COPY, &spec_copy), (BASE_COPY, &base_copy)],
    )?;
    for (&c, src) in &sources {
        let dest = chunk_path(out, c);
        let same = match (fs::canonicalize(src), fs::canonicalize(&dest)) {
            (Ok(a), Ok(b)) => a == b,
            _ => false,
        };
        if !same {
            let bytes = fs::read(src).map_err(|e| io_error(src, e))?;
            write_atomic(&dest, |w| w.write_all(&bytes))?;
        }
    }
    let outcome = finish(out, &first, plots)?;
    println!(
        "merged         {} folders of sweep {} ({} runs in {} chunks; spec hash {})",
        dirs.len(),
        first.name,
        first.runs,
        first.chunks,
        first.hash
    );
    report(out, &outcome, first.runs);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_are_bounded() {
        assert_eq!(parse_shard("3/8"), Ok((3, 8)));
        assert_eq!(parse_shard(" 1 / 1 "), Ok((1, 1)));
        for bad in ["0/2", "3/2", "1/0", "x/2", "2", "1/2000000"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn chunk_files_are_named_by_index() {
        assert_eq!(
            chunk_path(Path::new("d"), 7),
            Path::new("d/chunks/chunk-000007.csv")
        );
        assert_eq!(chunk_index("chunk-000007.csv"), Some(7));
        assert_eq!(chunk_index("chunk-1234567.csv"), Some(1_234_567));
        for name in [
            "chunk-7.csv",
            ".chunk-000007.csv.tmp-12",
            "chunk-00000x.csv",
            "x.csv",
        ] {
            assert_eq!(chunk_index(name), None, "{name}");
        }
        assert!(is_temp(".chunk-000007.csv.tmp-12"));
        assert!(!is_temp("chunk-000007.csv"));
    }
}
