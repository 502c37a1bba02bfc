//! # towfleet-cli: the `towfleet` command line
//!
//! Argument parsing, the result files, the plots and the progress bar: everything of a run
//! that is not the library's. The binary is the facade crate's `towfleet` (feature `cli`),
//! whose `main` is [`main`]; the modules are public for tools that write runs the same way.
//!
//! ```text
//! towfleet run [CONFIG] [--out DIR] [--no-plots]   run a scenario (default: the paper's Case 3)
//! towfleet check CONFIG                            validate a scenario without running it
//! towfleet bench --workload {case3,medium,large,crowd,coast}   time a built-in workload
//! towfleet sweep SPEC [--out DIR] [--shard K/N] [--jobs J]   a parameter sweep ([`sweep`])
//! towfleet sweep SPEC --only K | --write-scenario K     one run's row, or its scenario
//! towfleet sweep merge DIR... --out DIR                 join the shards of a sweep
//! ```
//!
//! `run` writes `trajectory.csv`, `summary.json`, `scene.json` and the plots (SVG and PNG)
//! into DIR (default `runs/<scenario name>/`) and prints a short summary on stdout. The files are
//! written into a
//! temporary folder beside DIR, which replaces DIR only once complete, so DIR always holds one
//! whole run; a folder that is not a towfleet run folder is never replaced, and two runs into
//! one DIR at once are refused ([`rundir`]). A progress bar covering the simulation and the
//! writing of the files is drawn on stderr for runs longer than a second when stderr is a
//! terminal. SIGINT and SIGTERM stop a run cleanly ([`interrupt`]).
//!
//! Stepping threads (`simulation.threads`, `bench --threads`) are capped at the machine's
//! parallelism and at ⌈vehicles / 512⌉ ([`towfleet_sim::ThreadPlan`]), with a warning on
//! stderr giving the requested and used counts.
//!
//! # Exit codes
//!
//! - 0: success;
//! - 1: internal failure (for example a vehicle's state became non-finite during the run);
//! - 2: bad input: a configuration that cannot be read, parsed or validated, bad arguments, an
//!   unknown workload;
//! - 2 also: `--out` names an existing folder that is not a towfleet run folder (for a sweep: not
//!   a sweep folder, or one of another spec); a sweep spec that cannot be read, parsed or
//!   validated (the message names the file, the line and the field); shards to merge of
//!   different specs, overlapping or with chunks missing;
//! - 3: output error: a result file or directory cannot be written, or another run is writing
//!   the same output folder;
//! - 130, 143: the run was stopped by SIGINT (Ctrl-C) or SIGTERM; its temporary folder was
//!   removed and the output folder left as it was (a sweep stops after the chunks under way
//!   and keeps every finished chunk).
//!
//! Errors are printed on stderr as `error: <message>`, followed by one `caused by:` line per
//! underlying cause.

use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

pub mod interrupt;
pub mod output;
pub mod plot;
pub mod progress;
pub mod rundir;
pub mod sweep;
pub mod sweep_plot;

use std::ops::ControlFlow;

use interrupt::Interrupt;
use output::{OutputError, TRAJECTORY_FILE};
use plot::Figure;
use progress::Progress;
use rundir::RunDir;
use towfleet_sim::{self as sim, RunOutput, SimError, ThreadPlan};

/// How far inside a safety distance (or how much overlap of two bodies) the run's summary
/// line still calls held (m, default 10⁻⁹): the rounding of the distances it is measured
/// from (a vehicle resting on a barrier's boundary sits 10⁻¹⁵ m either side of it).
/// `summary.json` keeps the exact number.
pub const ROUNDING_M: f64 = 1e-9;

/// The paper's Case 3 scenario, run by `towfleet run` without a CONFIG.
const DEFAULT_SCENARIO: &str = sim::scenarios::PAPER_CASE3;
/// How error messages name the embedded scenario.
const DEFAULT_ORIGIN: &str = sim::scenarios::PAPER_CASE3_ORIGIN;

const EXIT_CODES_HELP: &str = "\
Exit codes:
  0  success
  1  internal failure (e.g. a vehicle's state became non-finite)
  2  bad input (configuration or sweep spec cannot be read, parsed or validated; bad arguments;
     unknown workload; --out is an existing folder that is not a towfleet run or sweep folder, or
     holds another spec's sweep; shards of different specs, overlapping or missing)
  3  output error (a result file or directory cannot be written; another run writes the same --out)
  130, 143  stopped by SIGINT or SIGTERM (a run's output folder is left as it was; a sweep keeps
     the chunks it finished)";

/// Formation control of a towfish and AUVs with null-space-based obstacle avoidance.
#[derive(Debug, Parser)]
#[command(name = "towfleet", version, after_help = EXIT_CODES_HELP)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario and write trajectory.csv, summary.json, scene.json and plots.
    #[command(after_help = EXIT_CODES_HELP)]
    Run {
        /// Scenario file (TOML); without it, the paper's Case 3 embedded in the binary.
        config: Option<PathBuf>,
        /// Output directory [default: runs/<scenario name>/]; replaced whole at the end of the
        /// run if it holds an earlier run, refused if it holds anything else.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Write only trajectory.csv, summary.json and scene.json.
        #[arg(long)]
        no_plots: bool,
    },
    /// Validate a scenario file without running it.
    #[command(after_help = EXIT_CODES_HELP)]
    Check {
        /// Scenario file (TOML).
        config: PathBuf,
    },
    /// Time a built-in workload.
    #[command(after_help = EXIT_CODES_HELP)]
    Bench {
        /// Which workload.
        #[arg(long, value_enum)]
        workload: Workload,
        /// Vehicle count for `medium`, `large`, `crowd`, `cruise` and `cruise-marine`, 1 to
        /// 100,000 (default 100, 10,000, 1,000, 10,000 and 100; obstacles scale); `case3` and
        /// `coast` are fixed scenes.
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..=sim::bench::MAX_VEHICLES as u64))]
        vehicles: Option<u64>,
        /// Stepping threads, 0 to 256 (default 0: the machine's parallelism); capped at the
        /// machine's parallelism and at one per 512 vehicles (rounded up), with a warning.
        #[arg(long, value_parser = clap::value_parser!(u64).range(0..=sim::MAX_EXACT_THREADS as u64))]
        threads: Option<u64>,
        /// Runs timed in this process; the run with the median wall time is reported, with
        /// the fastest and slowest end-to-end times (default 1).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=10_000))]
        repeat: u32,
        /// Do not count the workload's mix (its `mix` is then null): the mix takes one more
        /// run, not timed, which an instruction count (`cargo xtask instructions`) leaves out.
        #[arg(long)]
        no_mix: bool,
    },
    /// Run a parameter sweep or Monte Carlo study (docs/sweeps.md), or merge its shards.
    #[command(after_help = EXIT_CODES_HELP)]
    Sweep(SweepCommand),
}

/// `towfleet sweep`: a spec's runs, or `merge`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct SweepCommand {
    #[command(subcommand)]
    action: Option<SweepAction>,
    /// Sweep spec (TOML, docs/sweeps.md).
    #[arg(required = true)]
    spec: Option<PathBuf>,
    /// Output folder [default: sweeps/<sweep name>/]; a sweep run again into it skips the
    /// chunks already done.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Run only the K-th of N disjoint slices of the chunks (1 ≤ K ≤ N), e.g. a Slurm array
    /// task's; join the shards' folders with `towfleet sweep merge`.
    #[arg(long, value_name = "K/N", value_parser = sweep::parse_shard)]
    shard: Option<(u64, u64)>,
    /// Worker threads, 0 to 1024 (0: the machine's parallelism); each run is on one.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u64).range(0..=1024))]
    jobs: u64,
    /// Compute run K alone and print its row (with the header) on stdout; writes nothing.
    #[arg(long, value_name = "K", conflicts_with_all = ["write_scenario", "out", "shard"])]
    only: Option<u64>,
    /// Print run K's scenario (TOML) on stdout, for `towfleet run`; writes nothing.
    #[arg(long, value_name = "K", conflicts_with_all = ["out", "shard"])]
    write_scenario: Option<u64>,
    /// Write no figures.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Debug, Subcommand)]
enum SweepAction {
    /// Join the folders of a sweep's shards into one, refusing shards of different specs,
    /// overlapping shards and missing chunks.
    #[command(after_help = EXIT_CODES_HELP)]
    Merge {
        /// The shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The merged folder (new, or a sweep folder of the same spec).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Write no figures.
        #[arg(long)]
        no_plots: bool,
    },
}

/// The built-in bench workloads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Workload {
    /// The paper's Case 3.
    Case3,
    /// 100 marine vehicles forming up through obstacles in their lanes, separations active.
    Medium,
    /// 10,000 kinematic vehicles forming up through obstacles in their lanes, separations active.
    Large,
    /// 1,000 independent vehicles crossing each other.
    Crowd,
    /// 100 vehicles along a 10,000-edge coastline, past polygon islands.
    Coast,
    /// The former `large`: 10,000 vehicles translating in formation, no barrier ever binding.
    Cruise,
    /// The former `medium`: 100 marine vehicles in formation beside their obstacles.
    CruiseMarine,
}

/// Why a command failed, and so which exit code it gets.
#[derive(Debug)]
pub enum Failure {
    /// Exit 2.
    BadInput(Box<dyn Error>),
    /// Exit 3 (2 for a folder that is not a run folder).
    Output(OutputError),
    /// Exit 1.
    Internal(Box<dyn Error>),
    /// Exit 130 (SIGINT) or 143 (SIGTERM).
    Interrupted(interrupt::Signal, Box<dyn Error>),
}

impl Failure {
    /// The exit code of the command line (see the crate docs).
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Internal(_) => 1,
            Failure::BadInput(_) | Failure::Output(OutputError::NotARunFolder { .. }) => 2,
            Failure::Output(_) => 3,
            Failure::Interrupted(s, _) => s.exit_code,
        }
    }

    /// The error, to print (with its causes).
    pub fn error(&self) -> &(dyn Error + 'static) {
        match self {
            Failure::BadInput(e) | Failure::Internal(e) | Failure::Interrupted(_, e) => e.as_ref(),
            Failure::Output(e) => e,
        }
    }

    /// The failure of a run stopped by `signal` before writing `dir`.
    fn interrupted(signal: interrupt::Signal, dir: &Path) -> Self {
        Failure::Interrupted(
            signal,
            format!(
                "interrupted by {}: nothing was written, {} is as it was",
                signal.name,
                dir.display()
            )
            .into(),
        )
    }
}

impl From<OutputError> for Failure {
    fn from(e: OutputError) -> Self {
        Failure::Output(e)
    }
}

/// A run's error: bad input when it is about the scenario, internal otherwise.
fn sim_failure(e: SimError) -> Failure {
    if e.is_input_error() {
        Failure::BadInput(Box::new(e))
    } else {
        Failure::Internal(Box::new(e))
    }
}

/// `error: <message>` and one `caused by:` line per cause (skipping a cause whose text the
/// message above it already contains, as thiserror messages often embed their source).
fn report(error: &(dyn Error + 'static)) -> String {
    let mut text = format!("error: {error}");
    let mut shown = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        let line = c.to_string();
        if !shown.contains(&line) {
            let _ = write!(text, "\n  caused by: {line}");
        }
        shown = line;
        cause = c.source();
    }
    text
}

/// The command line: parses the arguments, runs the command, prints errors and returns the exit
/// code (see the crate docs).
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            config,
            out,
            no_plots,
        } => run(config.as_deref(), out, !no_plots),
        Command::Check { config } => check(&config),
        Command::Bench {
            workload,
            vehicles,
            threads,
            repeat,
            no_mix,
        } => bench(
            workload,
            vehicles.map(|v| v as usize),
            threads.map(|t| t as usize),
            repeat,
            !no_mix,
        ),
        Command::Sweep(cmd) => match cmd.action {
            Some(SweepAction::Merge {
                dirs,
                out,
                no_plots,
            }) => sweep::merge(&dirs, &out, !no_plots),
            None => match cmd.spec {
                Some(spec) => sweep::sweep(sweep::SweepArgs {
                    spec,
                    out: cmd.out,
                    shard: cmd.shard,
                    jobs: cmd.jobs as usize,
                    only: cmd.only,
                    write_scenario: cmd.write_scenario,
                    plots: !cmd.no_plots,
                }),
                None => Err(Failure::BadInput("give a sweep spec".into())),
            },
        },
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("{}", report(failure.error()));
            ExitCode::from(failure.exit_code())
        }
    }
}

fn load(config: Option<&Path>) -> Result<sim::Scenario, Failure> {
    let loaded = match config {
        Some(path) => sim::config::load_file(path),
        None => sim::config::load_str(DEFAULT_SCENARIO, DEFAULT_ORIGIN),
    };
    let scenario = loaded.map_err(|e| Failure::BadInput(Box::new(e)))?;
    // Findings that do not stop a run but deserve reading (a doubled link gain, a non-rigid
    // distance graph, a target nobody leads to), on stderr.
    for w in scenario.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(scenario)
}

/// `runs/<name>/`, with every character of the name other than ASCII letters, digits, `-`, `_`
/// and `.` replaced by `_` (a name cannot escape `runs/`).
pub(crate) fn default_out_dir(name: &str) -> PathBuf {
    let mut safe: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if safe.is_empty() || safe.chars().all(|c| c == '.') {
        safe = "unnamed".to_string();
    }
    Path::new("runs").join(safe)
}

/// `warning: ...` on stderr when `plan` uses fewer threads than `what` asked for.
fn warn_threads(plan: ThreadPlan, what: &str, vehicles: usize) {
    if let Some(cap) = plan.cap {
        eprintln!(
            "warning: {what} = {} asks for more threads than useful: {} used (capped at {cap}; \
             {vehicles} vehicles, {} cores)",
            plan.requested,
            plan.used,
            std::thread::available_parallelism().map_or(1, |p| p.get())
        );
    }
}

fn run(config: Option<&Path>, out: Option<PathBuf>, plots: bool) -> Result<(), Failure> {
    let scenario = load(config)?;
    warn_threads(
        ThreadPlan::new(&scenario),
        "simulation.threads",
        scenario.vehicles.len(),
    );
    let dir = out.unwrap_or_else(|| default_out_dir(&scenario.name));
    let interrupt = Interrupt::install().map_err(|e| Failure::Internal(Box::new(e)))?;
    // The lock, the checks of an existing folder and the temporary folder, before any work.
    let run_dir = RunDir::create(&dir)?;
    let mut progress = Progress::new(0, true);
    let result = sim::run_interruptible(&scenario, &mut |step, total, t| {
        progress.update(step, total, t);
        if interrupt.pending().is_some() {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    let stopped =
        |interrupt: &Interrupt| interrupt.pending().map(|s| Failure::interrupted(s, &dir));
    let Some(output) = result.map_err(sim_failure)? else {
        return Err(stopped(&interrupt)
            .unwrap_or_else(|| Failure::Internal("the run stopped without a signal".into())));
    };
    let written = write_outputs(run_dir.path(), &output, plots, &mut progress, &interrupt);
    if let Some(failure) = stopped(&interrupt) {
        return Err(failure);
    }
    let files = written?;
    progress.finish();
    run_dir.commit()?;
    print!("{}", human_summary(&output, &dir, files, config.is_none()));
    Ok(())
}

/// Writes the CSV, the summary, the scene and (if `plots`) the figures into `dir`, showing their progress
/// and stopping on a signal. Returns the number of files written.
fn write_outputs(
    dir: &Path,
    out: &RunOutput,
    plots: bool,
    progress: &mut Progress,
    interrupt: &Interrupt,
) -> Result<usize, OutputError> {
    let label = format!("writing {TRAJECTORY_FILE}");
    output::write_atomic(&dir.join(TRAJECTORY_FILE), |w| {
        output::write_trajectory_csv_with(w, out, &mut |done, total| {
            progress.phase(&label, done, total);
            interrupt.check()
        })
    })?;
    output::write_summary(dir, out)?;
    output::write_scene(dir, out)?;
    let mut files = 3 + output::write_tow(dir, out)?.len();
    if plots {
        let figures: Vec<Figure> = Figure::ALL.into_iter().filter(|f| f.applies(out)).collect();
        for (i, &figure) in figures.iter().enumerate() {
            if interrupt.pending().is_some() {
                break;
            }
            let label = format!("plotting {} ({}/{})", figure.stem(), i + 1, figures.len());
            progress.phase(&label, i as u64, figures.len() as u64);
            files += plot::plot_figure(dir, figure, out)?.len();
        }
    }
    Ok(files)
}

fn check(config: &Path) -> Result<(), Failure> {
    let scenario = load(Some(config))?;
    println!(
        "{}: ok (scenario '{}', {} vehicles)",
        config.display(),
        scenario.name,
        scenario.vehicles.len()
    );
    Ok(())
}

/// Runs a built-in workload and prints one JSON line: the [`sim::bench::BenchReport`]
/// fields plus `peak_rss_mb`, the process's peak resident memory (VmHWM, Linux; null elsewhere).
fn bench(
    workload: Workload,
    vehicles: Option<usize>,
    threads: Option<usize>,
    repeat: u32,
    with_mix: bool,
) -> Result<(), Failure> {
    let name = match workload {
        Workload::Case3 => "case3",
        Workload::Medium => "medium",
        Workload::Large => "large",
        Workload::Crowd => "crowd",
        Workload::Coast => "coast",
        Workload::Cruise => "cruise",
        Workload::CruiseMarine => "cruise-marine",
    };
    // Checked before anything is built: a vehicle count of 0, too many, or one given to case3.
    let n = sim::bench::vehicle_count(name, vehicles).map_err(sim_failure)?;
    if let Some(t) = threads {
        let parallelism = std::thread::available_parallelism().map_or(1, |p| p.get());
        warn_threads(ThreadPlan::for_counts(t, n, parallelism), "--threads", n);
    }
    let report =
        sim::bench::run_workload_repeated(name, vehicles, threads, repeat as usize, with_mix)
            .map_err(sim_failure)?;
    let mut json = serde_json::to_value(&report).map_err(|e| Failure::Internal(Box::new(e)))?;
    if let serde_json::Value::Object(map) = &mut json {
        map.insert(
            "peak_rss_mb".into(),
            peak_rss_mb().map_or(serde_json::Value::Null, serde_json::Value::from),
        );
    }
    println!("{json}");
    Ok(())
}

/// Peak resident set size in MB (10⁶ bytes) from /proc/self/status, if available.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0 / 1e6)
}

fn seconds(t: Option<f64>) -> Option<String> {
    t.map(|t| format!("{t:.2} s"))
}

/// How many stalled vehicles (or collisions) the human summary names before "and N more".
const NAMED_STALLS: usize = 5;

/// The first [`NAMED_STALLS`] of `items`, each as `name` writes it, joined by commas, and
/// "and N more" for the rest.
fn named<T>(items: &[T], name: impl Fn(&T) -> String) -> String {
    let mut text = items
        .iter()
        .take(NAMED_STALLS)
        .map(name)
        .collect::<Vec<_>>()
        .join(", ");
    if items.len() > NAMED_STALLS {
        let _ = write!(text, " and {} more", items.len() - NAMED_STALLS);
    }
    text
}

/// The few lines `run` prints on stdout. `embedded`: the run is the default scenario (the
/// paper's Case 3 with kinematic vehicles), which gets a pointer to its marine variant.
fn human_summary(out: &RunOutput, dir: &Path, files: usize, embedded: bool) -> String {
    let s = &out.summary;
    let vehicles = &out.scene.vehicles;
    let mut kinds: Vec<(&str, usize)> = Vec::new();
    for v in vehicles {
        match kinds.iter_mut().find(|(k, _)| *k == v.kind) {
            Some((_, n)) => *n += 1,
            None => kinds.push((v.kind, 1)),
        }
    }
    let kinds = kinds
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect::<Vec<_>>()
        .join(", ");
    let mut lines = vec![format!(
        "scenario       {} ({} vehicles: {kinds}; method {}; stack {})",
        s.scenario,
        vehicles.len(),
        s.method,
        s.stack
    )];
    if out.scene.target.is_some() || s.time_to_target_s.is_some() {
        lines.push(format!(
            "target         {}",
            match (s.reached_target, seconds(s.time_to_target_s)) {
                (true, Some(t)) => format!("reached at t = {t}"),
                (true, None) => "reached".to_string(),
                (false, _) => "not reached".to_string(),
            }
        ));
    }
    if s.with_target > 1 {
        let last = s
            .vehicles
            .iter()
            .filter_map(|v| v.arrival_time_s)
            .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.max(t))));
        lines.push(format!(
            "arrivals       {} of {} vehicles with a target{}",
            s.arrived,
            s.with_target,
            match last {
                Some(t) if s.arrived == s.with_target => format!(", the last at t = {t:.2} s"),
                _ => String::new(),
            }
        ));
    }
    let mut formation = match seconds(s.formation_time_s) {
        Some(t) => format!("formed at t = {t}"),
        None if out.scene.links.is_empty() => "none (no formation graph)".to_string(),
        None => "never formed".to_string(),
    };
    if !s.reformed_times_s.is_empty() {
        let times: Vec<String> = s
            .reformed_times_s
            .iter()
            .map(|t| format!("{t:.2}"))
            .collect();
        let _ = write!(formation, ", formed again at t = {} s", times.join(", "));
    }
    if s.teams.len() > 1 {
        let formed = s
            .teams
            .iter()
            .filter(|t| t.formation_time_s.is_some())
            .count();
        let _ = write!(
            formation,
            " ({} teams, {formed} formed at some time)",
            s.teams.len()
        );
    }
    lines.push(format!("formation      {formation}"));
    lines.push(format!(
        "safety margin  {}",
        match s.min_safety_margin_m {
            Some(m) if m >= 0.0 => format!("{m:.3} m (safety distance held)"),
            Some(m) if m >= -ROUNDING_M => {
                format!(
                    "0.000 m (safety distance held, to rounding: {:.0e} m inside)",
                    -m
                )
            }
            Some(m) => match s.min_obstacle_gap_m {
                Some(g) =>
                    format!("{m:.3} m (safety distance VIOLATED; closest body gap {g:.3} m)"),
                None => format!("{m:.3} m (safety distance VIOLATED)"),
            },
            None => "n/a (no obstacles)".to_string(),
        }
    ));
    if !s.obstacle_contacts.is_empty() {
        let touched = named(&s.obstacle_contacts, |c| {
            format!(
                "{} touched obstacles[{}] at t = {:.2} s, ({:.2}, {:.2}) m, up to {:.3} m inside",
                c.vehicle, c.obstacle, c.time_s, c.position_m[0], c.position_m[1], -c.gap_m
            )
        });
        lines.push(format!(
            "COLLISION      {touched} (its body met the disc: summary.json `obstacle_contacts`)"
        ));
    } else if let Some(g) = s.min_obstacle_gap_m
        && g < -ROUNDING_M
    {
        lines.push(format!(
            "COLLISION      a vehicle's body overlapped an obstacle by {:.3} m (summary.json \
             `min_obstacle_gap_m`)",
            -g
        ));
    }
    if let (Some(d), Some(g)) = (s.min_vehicle_separation_m, s.min_vehicle_gap_m) {
        let bodies = vehicles.iter().any(|v| v.radius > 0.0);
        lines.push(if bodies {
            format!(
                "separation     closest centres {d:.3} m, body gap {g:.3} m{}",
                if g < -ROUNDING_M {
                    " (bodies OVERLAPPED)"
                } else {
                    ""
                }
            )
        } else {
            format!("separation     closest vehicles {d:.3} m apart")
        });
    }
    if !s.shape_crossings.is_empty() {
        let crossed = named(&s.shape_crossings, |c| {
            format!(
                "{} crossed {} '{}' at t = {:.2} s, ({:.2}, {:.2}) m",
                c.vehicle, c.kind, c.shape, c.time_s, c.position_m[0], c.position_m[1]
            )
        });
        lines.push(format!(
            "COLLISION      {crossed} (its centre reached the boundary: summary.json \
             `shape_crossings`)"
        ));
    }
    let open: Vec<_> = s
        .stalled
        .iter()
        .filter(|r| r.recovered_s.is_none())
        .collect();
    let recovered = s.stalled.len() - open.len();
    let mut stalled = if open.is_empty() {
        "none".to_string()
    } else {
        named(&open, |r| {
            format!(
                "{} ({} at t = {:.2} s, ({:.2}, {:.2}) m)",
                r.vehicle, r.kind, r.time_s, r.position_m[0], r.position_m[1]
            )
        })
    };
    if recovered > 0 {
        let _ = write!(
            stalled,
            "; {recovered} stalled for a while and went on (summary.json `stalled`)"
        );
    }
    lines.push(format!("stalled        {stalled}"));
    if let Some(t) = &s.tow {
        let mut tow = format!(
            "towfish tension {:.1} N mean, {:.1} N max; ship {:.1} N mean",
            t.towfish_tension_mean_n, t.towfish_tension_max_n, t.ship_tension_mean_n
        );
        if t.min_secondary_horizontal_m < sim::tow::TAUT_HORIZONTAL_FRACTION * t.secondary_length_m
        {
            let _ = write!(
                tow,
                " (the secondary hung TAUT and near vertical: its horizontal length fell to {:.2} m \
                 of its {:.2} m, and its tension is that of a cable stretched between two held \
                 depths; change tow.depth or the secondary's length)",
                t.min_secondary_horizontal_m, t.secondary_length_m
            );
        }
        lines.push(format!("tow            {tow}"));
    }
    lines.push(format!(
        "steps          {} ({:.2} s simulated, {:.3} s wall)",
        s.steps, s.simulated_time_s, s.wall_time_s
    ));
    lines.push(format!("output         {} ({files} files)", dir.display()));
    if embedded {
        lines.push(
            "note           the paper's Case 3 with kinematic vehicles (Fig. 12); its 3-DOF marine \
             variant: towfleet run configs/paper/case3-dynamics.toml"
                .to_string(),
        );
    }
    let mut text = lines.join("\n");
    text.push('\n');
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn default_out_dir_stays_under_runs() {
        assert_eq!(default_out_dir("case3"), Path::new("runs/case3"));
        assert_eq!(default_out_dir("../etc/x y"), Path::new("runs/.._etc_x_y"));
        assert_eq!(default_out_dir(".."), Path::new("runs/unnamed"));
        assert_eq!(default_out_dir(""), Path::new("runs/unnamed"));
    }

    /// The summary line calls a margin held to rounding (≥ −ROUNDING_M) held, with how far
    /// inside it is (regression: "−0.000 m (safety distance VIOLATED)" for −4·10⁻¹⁵ m, a
    /// vehicle resting on a barrier's boundary), and anything beyond violated.
    #[test]
    fn the_summary_calls_rounding_held_and_more_violated() {
        let sc = sim::config::load_str(DEFAULT_SCENARIO, DEFAULT_ORIGIN).expect("case 3 loads");
        let mut out = sim::run(&sc, &mut |_, _, _| {}).expect("case 3 runs");
        let line = |out: &RunOutput| {
            human_summary(out, Path::new("runs/x"), 3, false)
                .lines()
                .find(|l| l.starts_with("safety margin"))
                .expect("a safety line")
                .to_string()
        };
        out.summary.min_safety_margin_m = Some(-4e-15);
        assert_eq!(
            line(&out),
            "safety margin  0.000 m (safety distance held, to rounding: 4e-15 m inside)"
        );
        out.summary.min_safety_margin_m = Some(-2e-9);
        // Without a body gap (the line with one: the next test).
        out.summary.min_obstacle_gap_m = None;
        assert!(
            line(&out).ends_with("(safety distance VIOLATED)"),
            "{}",
            line(&out)
        );
        out.summary.min_safety_margin_m = Some(0.25);
        assert!(
            line(&out).ends_with("0.250 m (safety distance held)"),
            "{}",
            line(&out)
        );
    }

    /// A body gap below zero (to rounding) is a collision line of its own; a violated safety
    /// distance names the closest body gap.
    #[test]
    fn the_summary_reports_a_body_touching_an_obstacle() {
        let sc = sim::config::load_str(DEFAULT_SCENARIO, DEFAULT_ORIGIN).expect("case 3 loads");
        let mut out = sim::run(&sc, &mut |_, _, _| {}).expect("case 3 runs");
        let text = |out: &RunOutput| human_summary(out, Path::new("runs/x"), 3, false);
        assert!(
            !text(&out).contains("COLLISION"),
            "case 3 keeps its distances: {}",
            text(&out)
        );
        out.summary.min_safety_margin_m = Some(-0.3);
        out.summary.min_obstacle_gap_m = Some(0.1);
        let t = text(&out);
        assert!(
            t.contains("-0.300 m (safety distance VIOLATED; closest body gap 0.100 m)"),
            "{t}"
        );
        assert!(!t.contains("COLLISION"), "{t}");
        out.summary.min_obstacle_gap_m = Some(-5e-10);
        assert!(
            !text(&out).contains("COLLISION"),
            "rounding: {}",
            text(&out)
        );
        out.summary.min_obstacle_gap_m = Some(-0.25);
        let t = text(&out);
        assert!(
            t.contains("COLLISION      a vehicle's body overlapped an obstacle by 0.250 m"),
            "{t}"
        );
        // Named where the contacts were measured (small scenes).
        out.summary.obstacle_contacts = vec![sim::ObstacleContact {
            vehicle: "auv1".into(),
            obstacle: 2,
            time_s: 12.345,
            position_m: [1.0, -2.5],
            gap_m: -0.25,
        }];
        let t = text(&out);
        assert!(
            t.contains(
                "COLLISION      auv1 touched obstacles[2] at t = 12.35 s, (1.00, -2.50) m, up to \
                 0.250 m inside (its body met the disc: summary.json `obstacle_contacts`)"
            ),
            "{t}"
        );
        assert_eq!(t.matches("COLLISION").count(), 1, "{t}");
    }

    #[test]
    fn report_shows_the_cause_chain_once() {
        let io = std::io::Error::other("disk full");
        let e = OutputError::Io {
            path: "runs/x/summary.json".into(),
            source: io,
        };
        assert_eq!(
            report(&e),
            "error: cannot write runs/x/summary.json\n  caused by: disk full"
        );
    }
}
