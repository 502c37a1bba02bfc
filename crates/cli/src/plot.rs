//! Plots of a run, each as SVG and PNG, drawn with plotters:
//!
//! - `paths`: x–y paths of every vehicle with the obstacles (filled disks of their radius), their
//!   safety circles (dashed), the polygons (filled) and polylines (thick lines) with the line at
//!   their margin (dashed; see `plot::shapes`), the target and formation snapshots (the links
//!   drawn between the vehicles at the first, the last and five evenly spaced recorded times),
//!   on equal axes (the paper's Fig. 9, 12 and 13c-f); a moving obstacle's track is dotted,
//!   with its disc and safety circle (lighter) where it was at each snapshot time;
//! - `distances`: the length of every formation link over time (Fig. 10, 13a), when there is a
//!   formation;
//! - `clearance`: over time, the smallest gap between any two vehicles' bodies, the smallest
//!   margin of any vehicle to any obstacle's safety distance or shape's margin, and, where a
//!   disc's safety distance exceeds its radius, the smallest body gap to a disc (each 0 at
//!   contact or at the safety distance, drawn as a dashed line), when there are two vehicles
//!   or an obstacle;
//! - `yaw`: every vehicle's heading ψ in degrees over time (Fig. 13b), the line broken where ψ
//!   wraps around ±180°;
//! - with a `[tow]`, `cable`: the cable's shape at the snapshot times from above (with the
//!   ship's and the depressor's tracks) and from the side (depth against the horizontal
//!   distance from the ship), and `tension`: the tension at both ends of both cables.
//!
//! Text is drawn with DejaVu Sans, embedded in the binary and registered with plotters' pure-Rust
//! `ab_glyph` renderer, so plots render on a machine without system fonts or font libraries.
//!
//! Large runs stay fast: above [`MANY_VEHICLES`] vehicles (or links) there is no legend and lines
//! are thin, formation snapshots are skipped above [`SNAPSHOT_VEHICLE_LIMIT`] vehicles, and every
//! line is decimated to at most [`MAX_POINTS_PER_LINE`] points (fewer when there are many lines,
//! so that a figure holds at most about [`POINT_BUDGET`] points).

use std::error::Error;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::output::{OutputError, commit_temp, temp_path, vehicle_name, write_atomic};

mod shapes;
mod tow;
use nalgebra::Vector2;
use towfleet_sim::{ObstacleMotion, RunOutput, Sample};

/// Above this many vehicles (or links, for the distance plot) plots have no legend and thin lines.
pub const MANY_VEHICLES: usize = 20;
/// Above this many vehicles the path plot draws no formation snapshots.
pub const SNAPSHOT_VEHICLE_LIMIT: usize = 200;
/// Largest number of points drawn for one line.
pub const MAX_POINTS_PER_LINE: usize = 2000;
/// Approximate largest number of line points in one figure (lines are decimated further when
/// there are many of them, down to 50 points each).
pub const POINT_BUDGET: usize = 400_000;

/// The embedded font (DejaVu Sans, Bitstream Vera license: `assets/fonts/LICENSE-DejaVu.txt`).
static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();
const FONT: &str = "sans-serif";

/// Register the embedded font as plotters' `sans-serif` (once per process).
fn ensure_font() {
    FONT_ONCE.call_once(|| {
        // Cannot fail for the bundled font (a unit test checks it); if it ever did, drawing text
        // would fail with plotters' "font unavailable", reported as `OutputError::Plot`.
        let _ = register_font(FONT, FontStyle::Normal, FONT_BYTES);
    });
}

/// One of the figures of a run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Figure {
    /// x–y paths, obstacles, safety circles, target and formation snapshots.
    Paths,
    /// Length of each formation link over time.
    Distances,
    /// Smallest vehicle–vehicle body gap and vehicle–obstacle margin over time.
    Clearance,
    /// Heading ψ of each vehicle over time.
    Yaw,
    /// The tow cable's shape from above and from the side at the snapshot times.
    Cable,
    /// Tensions at both ends of both tow cables over time.
    Tension,
}

impl Figure {
    /// Every figure, in the order [`plot_run`] writes them.
    pub const ALL: [Figure; 6] = [
        Figure::Paths,
        Figure::Distances,
        Figure::Clearance,
        Figure::Yaw,
        Figure::Cable,
        Figure::Tension,
    ];

    /// The file stem: `paths`, `distances`, `clearance`, `yaw`, `cable` or `tension`.
    pub fn stem(self) -> &'static str {
        match self {
            Figure::Paths => "paths",
            Figure::Distances => "distances",
            Figure::Clearance => "clearance",
            Figure::Yaw => "yaw",
            Figure::Cable => "cable",
            Figure::Tension => "tension",
        }
    }

    /// Whether the figure has something to show for `out`: `distances` needs a formation
    /// link, `clearance` two vehicles or an obstacle, `cable` and `tension` a tow.
    pub fn applies(self, out: &RunOutput) -> bool {
        match self {
            Figure::Paths | Figure::Yaw => true,
            Figure::Distances => !out.scene.links.is_empty(),
            Figure::Clearance => {
                out.recording.vehicles >= 2
                    || !out.scene.obstacles.is_empty()
                    || !out.scene.shapes.is_empty()
            }
            Figure::Cable | Figure::Tension => out.tow.is_some(),
        }
    }
}

/// Create `dir` if needed and write every [`Figure`] that [applies](Figure::applies) into it
/// as `<stem>.svg` and `<stem>.png`, each file atomically. Returns the written paths.
pub fn plot_run(dir: &Path, out: &RunOutput) -> Result<Vec<PathBuf>, OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::with_capacity(2 * Figure::ALL.len());
    for figure in Figure::ALL.into_iter().filter(|f| f.applies(out)) {
        written.extend(plot_figure(dir, figure, out)?);
    }
    Ok(written)
}

/// Write one figure into the existing directory `dir` as `<stem>.svg` and `<stem>.png`
/// (atomically). Returns the two paths, SVG first.
pub fn plot_figure(
    dir: &Path,
    figure: Figure,
    out: &RunOutput,
) -> Result<[PathBuf; 2], OutputError> {
    struct RunFigure<'a>(Figure, &'a RunOutput);
    impl Draw for RunFigure<'_> {
        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
            draw(self.0, root, self.1)
        }
    }
    save(
        dir,
        figure.stem(),
        figure_size(figure, out),
        &RunFigure(figure, out),
    )
}

/// A figure that can be drawn on any plotters backend (SVG and PNG).
pub(crate) trait Draw {
    /// Draws the whole figure on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// Writes `figure` into the existing directory `dir` as `<stem>.svg` and `<stem>.png` of
/// `size` pixels, each atomically, with the embedded font. Returns the two paths, SVG first.
pub(crate) fn save(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    figure: &impl Draw,
) -> Result<[PathBuf; 2], OutputError> {
    ensure_font();
    let svg_path = dir.join(format!("{stem}.svg"));
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        figure.draw(&root).map_err(|e| plot_error(&svg_path, e))?;
    }
    write_atomic(&svg_path, |w| w.write_all(svg.as_bytes()))?;

    let png_path = dir.join(format!("{stem}.png"));
    // The image encoder picks the format from the extension: keep `.png` on the temporary name.
    let tmp = temp_path(&png_path, Some("png"));
    let drawn = {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        figure.draw(&root)
    };
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(plot_error(&png_path, e));
    }
    commit_temp(&tmp, &png_path)?;
    Ok([svg_path, png_path])
}

fn plot_error<E: Error + Send + Sync + 'static>(
    path: &Path,
    e: DrawingAreaErrorKind<E>,
) -> OutputError {
    OutputError::Plot {
        path: path.to_path_buf(),
        source: Box::new(e),
    }
}

pub(crate) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(
    figure: Figure,
    root: &DrawingArea<DB, Shift>,
    out: &RunOutput,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    match figure {
        Figure::Paths => draw_paths(root, out)?,
        Figure::Distances => draw_distances(root, out)?,
        Figure::Clearance => draw_clearance(root, out)?,
        Figure::Yaw => draw_yaw(root, out)?,
        Figure::Cable => tow::draw_cable(root, out)?,
        Figure::Tension => tow::draw_tension(root, out)?,
    }
    root.present()
}

// Layout (pixels).
pub(crate) const WIDTH: u32 = 1000;
pub(crate) const MARGIN: i32 = 15;
pub(crate) const X_LABEL_AREA: i32 = 55;
pub(crate) const Y_LABEL_AREA: i32 = 75;
pub(crate) const TITLE_SIZE: i32 = 26;
/// Height taken by the title drawn by `DrawingArea::titled` (text height plus padding), an
/// estimate used only to choose the figure's height.
const TITLE_ALLOWANCE: i32 = 40;

fn figure_size(figure: Figure, out: &RunOutput) -> (u32, u32) {
    match figure {
        Figure::Paths => {
            // Height from the scene's aspect ratio, so that equal axes waste little space.
            let b = path_bounds(out);
            let plot_w = f64::from(WIDTH as i32 - 2 * MARGIN - Y_LABEL_AREA);
            let plot_h = plot_w * (b.y1 - b.y0) / (b.x1 - b.x0);
            let h = plot_h + f64::from(2 * MARGIN + X_LABEL_AREA + TITLE_ALLOWANCE);
            (WIDTH, h.clamp(500.0, 1000.0).round() as u32)
        }
        Figure::Distances | Figure::Clearance | Figure::Yaw => (WIDTH, 600),
        Figure::Tension => (WIDTH, 900),
        Figure::Cable => (1400, 650),
    }
}

pub(crate) fn text(size: i32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

/// A distinct colour for line `i` of `n`: the Tableau 10 palette, or evenly spaced hues beyond.
pub(crate) fn colour(i: usize, n: usize) -> RGBColor {
    const TAB10: [(u8, u8, u8); 10] = [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ];
    if n <= TAB10.len() {
        let (r, g, b) = TAB10[i % TAB10.len()];
        RGBColor(r, g, b)
    } else {
        let (r, g, b) = HSLColor(i as f64 / n as f64, 0.75, 0.42).rgb();
        RGBColor(r, g, b)
    }
}

fn line_width(lines: usize) -> u32 {
    if lines > MANY_VEHICLES { 1 } else { 2 }
}

/// At most `max` indices of `0..n`, evenly strided, always including the first and last.
fn decimated(n: usize, max: usize) -> impl Iterator<Item = usize> {
    let max = max.max(2);
    let stride = if n > max {
        (n - 1).div_ceil(max - 1)
    } else {
        1
    };
    let last_missing = n > 0 && !(n - 1).is_multiple_of(stride);
    (0..n).step_by(stride).chain(last_missing.then(|| n - 1))
}

fn points_per_line(lines: usize) -> usize {
    (POINT_BUDGET / lines.max(1)).clamp(50, MAX_POINTS_PER_LINE)
}

/// Split a sequence of points into drawable runs: a non-finite point ends a run, and so does a
/// step for which `breaks(previous, current)` is true.
fn segments(
    points: impl Iterator<Item = (f64, f64)>,
    breaks: impl Fn((f64, f64), (f64, f64)) -> bool,
) -> Vec<Vec<(f64, f64)>> {
    let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if !(p.0.is_finite() && p.1.is_finite()) {
            if !current.is_empty() {
                runs.push(std::mem::take(&mut current));
            }
            continue;
        }
        if let Some(&prev) = current.last()
            && breaks(prev, p)
        {
            runs.push(std::mem::take(&mut current));
        }
        current.push(p);
    }
    if !current.is_empty() {
        runs.push(current);
    }
    runs
}

/// Split a drawable run where, in pixels, the line turns by more than 90°, each piece starting
/// at the last point of the one before (so the line stays connected), and drop points that fall
/// on the pixel of the previous one. plotters 0.3.7 joins the segments of a line wider than one
/// pixel with unbounded mitres: at a reversal (a chattering heading) the mitre spikes far out of
/// the frame in the PNG. Pieces end at the turns, so no join is sharper than 90° (mitre ≤ √2 ×
/// the width).
fn split_sharp_turns(
    run: Vec<(f64, f64)>,
    to_pixel: impl Fn(&(f64, f64)) -> (i32, i32),
) -> Vec<Vec<(f64, f64)>> {
    let mut pieces = Vec::new();
    let mut piece: Vec<(f64, f64)> = Vec::new();
    // Pixel of the last point kept, and direction of the last segment kept.
    let mut last: Option<(i32, i32)> = None;
    let mut heading: Option<(i64, i64)> = None;
    for p in run {
        let q = to_pixel(&p);
        let Some(l) = last else {
            last = Some(q);
            piece.push(p);
            continue;
        };
        if q == l {
            continue;
        }
        let d = (
            i64::from(q.0) - i64::from(l.0),
            i64::from(q.1) - i64::from(l.1),
        );
        if let Some(h) = heading
            && h.0 * d.0 + h.1 * d.1 < 0
        {
            let end = piece.last().copied();
            pieces.push(std::mem::take(&mut piece));
            piece.extend(end);
        }
        piece.push(p);
        heading = Some(d);
        last = Some(q);
    }
    if !piece.is_empty() {
        pieces.push(piece);
    }
    pieces
}

fn sample(out: &RunOutput, k: usize, i: usize) -> Option<&Sample> {
    out.recording.at(k).get(i)
}

/// An axis-aligned box in data coordinates, never empty.
#[derive(Clone, Copy, Debug)]
struct Bounds {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Bounds {
    fn empty() -> Self {
        Bounds {
            x0: f64::INFINITY,
            x1: f64::NEG_INFINITY,
            y0: f64::INFINITY,
            y1: f64::NEG_INFINITY,
        }
    }

    fn add(&mut self, x: f64, y: f64) {
        if x.is_finite() && y.is_finite() {
            self.x0 = self.x0.min(x);
            self.x1 = self.x1.max(x);
            self.y0 = self.y0.min(y);
            self.y1 = self.y1.max(y);
        }
    }

    /// Pad by `frac` of the larger side (at least `min_pad`); a box with nothing in it becomes
    /// `[-1, 1]²`.
    fn padded(self, frac: f64, min_pad: f64) -> Self {
        if self.x0 > self.x1 {
            return Bounds {
                x0: -1.0,
                x1: 1.0,
                y0: -1.0,
                y1: 1.0,
            };
        }
        let pad = ((self.x1 - self.x0).max(self.y1 - self.y0) * frac).max(min_pad);
        Bounds {
            x0: self.x0 - pad,
            x1: self.x1 + pad,
            y0: self.y0 - pad,
            y1: self.y1 + pad,
        }
    }
}

fn path_bounds(out: &RunOutput) -> Bounds {
    let mut b = Bounds::empty();
    for s in &out.recording.samples {
        b.add(s.x, s.y);
    }
    for o in &out.scene.obstacles {
        let r = o.radius.max(o.safety_distance);
        let mut add = |c: Vector2<f64>| {
            b.add(c.x - r, c.y - r);
            b.add(c.x + r, c.y + r);
        };
        add(o.centre);
        if o.motion != ObstacleMotion::Fixed {
            for &k in &snapshot_indices(out.recording.len()) {
                add(o.centre_at(out.recording.times[k]));
            }
        }
    }
    if let Some(t) = out.scene.target {
        b.add(t.x, t.y);
    }
    if let Some(tow) = &out.tow {
        for p in &tow.ship {
            b.add(p.x, p.y);
        }
    }
    shapes::frame_with_shapes(b, &out.scene).padded(0.05, 0.5)
}

/// Grow `b` about its centre so that both axes have the same metres per pixel on a plotting
/// area of `w × h` pixels.
fn equal_aspect(b: Bounds, w: i32, h: i32) -> Bounds {
    let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
    let scale = ((b.x1 - b.x0) / w).max((b.y1 - b.y0) / h);
    let (cx, cy) = ((b.x0 + b.x1) / 2.0, (b.y0 + b.y1) / 2.0);
    let (hw, hh) = (scale * w / 2.0, scale * h / 2.0);
    Bounds {
        x0: cx - hw,
        x1: cx + hw,
        y0: cy - hh,
        y1: cy + hh,
    }
}

/// A closed polygon approximating the circle of radius `r` about `(cx, cy)`.
fn circle(cx: f64, cy: f64, r: f64, vertices: usize) -> Vec<(f64, f64)> {
    (0..=vertices)
        .map(|j| {
            let a = 2.0 * PI * j as f64 / vertices as f64;
            (cx + r * a.cos(), cy + r * a.sin())
        })
        .collect()
}

/// Time indices of the formation snapshots: the first, the last and five evenly spaced between.
fn snapshot_indices(n: usize) -> Vec<usize> {
    let mut ks: Vec<usize> = match n {
        0 => Vec::new(),
        1 => vec![0],
        _ => (0..=6)
            .map(|j| ((n - 1) as f64 * j as f64 / 6.0).round() as usize)
            .collect(),
    };
    ks.dedup();
    ks
}

fn draw_paths<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    out: &RunOutput,
) -> DrawResult<DB> {
    let scene = &out.scene;
    let rec = &out.recording;
    let n = rec.vehicles;
    let area = root.titled(&scene.name, text(TITLE_SIZE))?;
    let (w, h) = area.dim_in_pixel();
    let b = equal_aspect(
        path_bounds(out),
        w as i32 - 2 * MARGIN - Y_LABEL_AREA,
        h as i32 - 2 * MARGIN - X_LABEL_AREA,
    );
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(b.x0..b.x1, b.y0..b.y1)?;
    draw_mesh(&mut chart, "x (m)", "y (m)")?;

    let legend = n <= MANY_VEHICLES;
    let vertices = if scene.obstacles.len() > 100 { 24 } else { 72 };
    let obstacle_fill = RGBColor(120, 120, 120).mix(0.6);
    let safety_line = RGBColor(200, 30, 30);
    // A moving obstacle: its track over the run (dotted) and, at every snapshot, its disc and
    // safety ring where it was (lighter); its disc at t = 0 as a fixed one's.
    let moving_fill = RGBColor(120, 120, 120).mix(0.3);
    let track_style = RGBColor(90, 90, 90).stroke_width(1);
    for o in scene
        .obstacles
        .iter()
        .filter(|o| o.motion != ObstacleMotion::Fixed)
    {
        let track: Vec<(f64, f64)> = decimated(rec.len(), MAX_POINTS_PER_LINE)
            .map(|k| {
                let c = o.centre_at(rec.times[k]);
                (c.x, c.y)
            })
            .collect();
        chart.draw_series(DashedLineSeries::new(track, 2, 4, track_style))?;
        for k in snapshot_indices(rec.len()).into_iter().skip(1) {
            let c = o.centre_at(rec.times[k]);
            chart.draw_series(std::iter::once(Polygon::new(
                circle(c.x, c.y, o.radius, vertices),
                moving_fill.filled(),
            )))?;
            chart.draw_series(DashedLineSeries::new(
                circle(c.x, c.y, o.safety_distance, vertices),
                6,
                4,
                safety_line.mix(0.5).stroke_width(1),
            ))?;
        }
    }
    for (j, o) in scene.obstacles.iter().enumerate() {
        let disk = chart.draw_series(std::iter::once(Polygon::new(
            circle(o.centre.x, o.centre.y, o.radius, vertices),
            obstacle_fill.filled(),
        )))?;
        if legend && j == 0 {
            disk.label("obstacle")
                .legend(move |(x, y)| Circle::new((x + 10, y), 6, obstacle_fill.filled()));
        }
        let ring = chart.draw_series(DashedLineSeries::new(
            circle(o.centre.x, o.centre.y, o.safety_distance, vertices),
            6,
            4,
            safety_line.stroke_width(1),
        ))?;
        if legend && j == 0 {
            ring.label("safety distance").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], safety_line.stroke_width(1))
            });
        }
    }

    let discs = !scene.obstacles.is_empty();
    shapes::draw_shapes(&mut chart, scene, &b, legend, &mut (discs, discs))?;
    // With a tow: the ship's track (dark) and the depressor's (brown).
    if let Some(tow) = &out.tow {
        let ship = RGBColor(40, 40, 40);
        let depressor = RGBColor(140, 86, 75);
        let ship_line = chart.draw_series(DashedLineSeries::new(
            tow.ship.iter().map(|p| (p.x, p.y)),
            8,
            4,
            ship.stroke_width(2),
        ))?;
        if legend {
            ship_line.label("ship").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], ship.stroke_width(2))
            });
        }
        let dep_line = chart.draw_series(LineSeries::new(
            tow.depressor.iter().map(|p| (p.x, p.y)),
            depressor.stroke_width(1),
        ))?;
        if legend {
            dep_line.label("depressor").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], depressor.stroke_width(1))
            });
        }
    }

    if n <= SNAPSHOT_VEHICLE_LIMIT {
        let link_style = RGBColor(60, 60, 60).mix(0.7).stroke_width(1);
        for k in snapshot_indices(rec.len()) {
            let at = rec.at(k);
            let finite = |s: &Sample| s.x.is_finite() && s.y.is_finite();
            chart.draw_series(scene.links.iter().filter_map(|&(a, c)| {
                let (sa, sc) = (at.get(a)?, at.get(c)?);
                (finite(sa) && finite(sc))
                    .then(|| PathElement::new(vec![(sa.x, sa.y), (sc.x, sc.y)], link_style))
            }))?;
            chart.draw_series(
                at.iter()
                    .enumerate()
                    .filter(|(_, s)| finite(s))
                    .map(|(i, s)| {
                        Circle::new(
                            (s.x, s.y),
                            if legend { 4 } else { 2 },
                            colour(i, n).filled(),
                        )
                    }),
            )?;
        }
    }

    let width = line_width(n);
    let per_line = points_per_line(n);
    for i in 0..n {
        let pts =
            decimated(rec.len(), per_line).filter_map(|k| sample(out, k, i).map(|s| (s.x, s.y)));
        let label = legend.then(|| vehicle_name(out, i).into_owned());
        draw_line(
            &mut chart,
            segments(pts, |_, _| false),
            colour(i, n),
            width,
            label,
        )?;
    }

    if let Some(t) = scene.target {
        let target = chart.draw_series(std::iter::once(Cross::new(
            (t.x, t.y),
            9,
            BLACK.stroke_width(3),
        )))?;
        if legend {
            target
                .label("target")
                .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
        }
    }

    if legend {
        draw_legend(&mut chart)?;
    }
    Ok(())
}

pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws one item's line from its runs (split at sharp turns, [`split_sharp_turns`]); the
/// first piece carries the legend `label`, if any.
fn draw_line<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    runs: Vec<Vec<(f64, f64)>>,
    colour: RGBColor,
    width: u32,
    label: Option<String>,
) -> DrawResult<DB> {
    let pieces: Vec<_> = runs
        .into_iter()
        .flat_map(|run| split_sharp_turns(run, |p| chart.backend_coord(p)))
        .collect();
    let mut label = label;
    for piece in pieces {
        let series = chart.draw_series(LineSeries::new(piece, colour.stroke_width(width)))?;
        if let Some(name) = label.take() {
            series.label(name).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
    }
    Ok(())
}

/// The grid, axis descriptions and tick labels every figure shares.
pub(crate) fn draw_mesh<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    x_desc: &str,
    y_desc: &str,
) -> DrawResult<DB> {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(text(16))
        .axis_desc_style(text(18))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()
}

fn draw_legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(text(15))
        .draw()
}

/// The value axis of a time-series figure.
struct ValueAxis {
    /// Axis label.
    desc: &'static str,
    /// The drawn range, from the bounds of the data (empty bounds when there is no data).
    range: fn(Bounds) -> (f64, f64),
    /// Whether a step of more than 180 (a wrapped angle in degrees) breaks the line.
    wraps: bool,
}

/// A time-series figure: one line per item, `value(k, item)` at each recorded time.
fn draw_time_series<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    out: &RunOutput,
    axis: ValueAxis,
    items: usize,
    names: impl Fn(usize) -> String,
    value: impl Fn(usize, usize) -> Option<f64>,
) -> DrawResult<DB> {
    let ValueAxis {
        desc: y_desc,
        range: y_range,
        wraps,
    } = axis;
    let breaks = move |(_, a): (f64, f64), (_, b): (f64, f64)| wraps && (a - b).abs() > 180.0;
    let rec = &out.recording;
    let area = root.titled(&out.scene.name, text(TITLE_SIZE))?;
    let mut b = Bounds::empty();
    for k in 0..rec.len() {
        for item in 0..items {
            if let Some(v) = value(k, item) {
                b.add(rec.times[k], v);
            }
        }
    }
    let (t0, t1) = match (rec.times.first(), rec.times.last()) {
        (Some(&a), Some(&z)) if a.is_finite() && z.is_finite() && z > a => (a, z),
        (Some(&a), _) if a.is_finite() => (a, a + 1.0),
        _ => (0.0, 1.0),
    };
    let (y0, y1) = y_range(b);
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(t0..t1, y0..y1)?;
    draw_mesh(&mut chart, "t (s)", y_desc)?;
    let legend = items <= MANY_VEHICLES;
    let width = line_width(items);
    let per_line = points_per_line(items);
    for item in 0..items {
        let pts = decimated(rec.len(), per_line)
            .filter_map(|k| value(k, item).map(|v| (rec.times[k], v)));
        let label = legend.then(|| names(item));
        draw_line(
            &mut chart,
            segments(pts, breaks),
            colour(item, items),
            width,
            label,
        )?;
    }
    if legend && items > 0 {
        draw_legend(&mut chart)?;
    }
    Ok(())
}

/// The links of the scene, each unordered pair of vehicles once (the paper's incidence matrix
/// lists one link in both directions; their distances are the same line).
fn distinct_links(out: &RunOutput) -> Vec<(usize, usize)> {
    let mut seen = std::collections::HashSet::new();
    out.scene
        .links
        .iter()
        .copied()
        .filter(|&(a, b)| seen.insert((a.min(b), a.max(b))))
        .collect()
}

fn draw_distances<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    out: &RunOutput,
) -> DrawResult<DB> {
    let links = &distinct_links(out);
    draw_time_series(
        root,
        out,
        ValueAxis {
            desc: "distance (m)",
            range: |b| {
                if b.y1 >= b.y0 && b.y1 > 0.0 {
                    (0.0, b.y1 * 1.08)
                } else {
                    (0.0, 1.0)
                }
            },
            wraps: false,
        },
        links.len(),
        |l| {
            let (a, b) = links[l];
            format!("{}–{}", vehicle_name(out, a), vehicle_name(out, b))
        },
        |k, l| {
            let (a, b) = links[l];
            let (sa, sb) = (sample(out, k, a)?, sample(out, k, b)?);
            Some((sa.x - sb.x).hypot(sa.y - sb.y))
        },
    )
}

/// The smallest body gap between two vehicles among `s` (m; `None` for fewer than two), by a
/// sweep along x: `order` is scratch. The gap is centre distance − rᵢ − rⱼ.
fn min_body_gap(s: &[Sample], radii: &[f64], order: &mut Vec<usize>) -> Option<f64> {
    if s.len() < 2 {
        return None;
    }
    let r_max = radii.iter().copied().fold(0.0, f64::max);
    order.clear();
    order.extend(0..s.len());
    order.sort_by(|&a, &b| s[a].x.total_cmp(&s[b].x));
    let mut best = f64::INFINITY;
    for (k, &i) in order.iter().enumerate() {
        for &j in &order[k + 1..] {
            // Every later j is at least this far in x: no closer body among them.
            if s[j].x - s[i].x - 2.0 * r_max >= best {
                break;
            }
            let gap = (s[i].x - s[j].x).hypot(s[i].y - s[j].y) - radii[i] - radii[j];
            best = best.min(gap);
        }
    }
    best.is_finite().then_some(best)
}

/// The smallest margin of any vehicle among `s` to any moving obstacle's safety distance at
/// time `t` (s), m; `None` without moving obstacles. O(vehicles × moving obstacles).
fn min_moving_margin(
    s: &[Sample],
    radii: &[f64],
    moving: &[&towfleet_sim::ObstacleInfo],
    t: f64,
    keep: Keep,
) -> Option<f64> {
    let mut best = f64::INFINITY;
    for o in moving {
        let c = o.centre_at(t);
        for (v, r) in s.iter().zip(radii) {
            best = best.min((v.x - c.x).hypot(v.y - c.y) - keep.of(o) - r);
        }
    }
    best.is_finite().then_some(best)
}

/// What a disc's clearance is measured to: its safety distance (the margin) or its physical
/// radius (the body gap).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Keep {
    Safety,
    Body,
}

impl Keep {
    /// The distance from the disc's centre (m) that the clearance is measured to.
    fn of(self, o: &towfleet_sim::ObstacleInfo) -> f64 {
        match self {
            Keep::Safety => o.safety_distance,
            Keep::Body => o.radius,
        }
    }
}

/// The smallest margin of any vehicle among `s` to any obstacle's safety distance (m):
/// distance to the centre − safety distance − rᵢ; `None` without obstacles. `by_x` are the
/// fixed obstacles sorted by centre x.
fn min_obstacle_margin(
    s: &[Sample],
    radii: &[f64],
    by_x: &[&towfleet_sim::ObstacleInfo],
    keep: Keep,
) -> Option<f64> {
    if by_x.is_empty() {
        return None;
    }
    let reach = by_x.iter().map(|o| o.safety_distance).fold(0.0, f64::max)
        + radii.iter().copied().fold(0.0, f64::max);
    let mut best = f64::INFINITY;
    for (v, r) in s.iter().zip(radii) {
        // Obstacles whose centre is within best + reach in x (all of them while best is ∞).
        let window = if best.is_finite() {
            best + reach
        } else {
            f64::INFINITY
        };
        let lo = by_x.partition_point(|o| o.centre.x < v.x - window);
        for o in &by_x[lo..] {
            if o.centre.x > v.x + window {
                break;
            }
            let m = (v.x - o.centre.x).hypot(v.y - o.centre.y) - keep.of(o) - r;
            best = best.min(m);
        }
    }
    best.is_finite().then_some(best)
}

fn draw_clearance<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    out: &RunOutput,
) -> DrawResult<DB> {
    let rec = &out.recording;
    let radii: Vec<f64> = (0..rec.vehicles)
        .map(|i| out.scene.vehicles.get(i).map_or(0.0, |v| v.radius))
        .collect();
    let (moving, mut by_x): (Vec<&towfleet_sim::ObstacleInfo>, Vec<_>) = out
        .scene
        .obstacles
        .iter()
        .partition(|o| o.motion != ObstacleMotion::Fixed);
    by_x.sort_by(|a, b| a.centre.x.total_cmp(&b.centre.x));
    // Both series at the decimated times only: a figure cannot show more.
    let times: Vec<usize> = decimated(rec.len(), MAX_POINTS_PER_LINE).collect();
    let mut order = Vec::new();
    let gaps: Vec<Option<f64>> = times
        .iter()
        .map(|&k| min_body_gap(rec.at(k), &radii, &mut order))
        .collect();
    let shape_index = shapes::index(&out.scene);
    let margins: Vec<Option<f64>> = times
        .iter()
        .map(|&k| {
            let fixed = min_obstacle_margin(rec.at(k), &radii, &by_x, Keep::Safety);
            let moved = min_moving_margin(rec.at(k), &radii, &moving, rec.times[k], Keep::Safety);
            let discs = match (fixed, moved) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            let shaped = shape_index
                .as_ref()
                .and_then(|i| shapes::min_shape_margin(i, rec.at(k), &radii));
            match (discs, shaped) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            }
        })
        .collect();
    // The discs' body gap, where some disc's safety distance exceeds its radius (otherwise
    // it is the discs' margin, drawn already).
    let body = |k: usize| {
        let fixed = min_obstacle_margin(rec.at(k), &radii, &by_x, Keep::Body);
        let moved = min_moving_margin(rec.at(k), &radii, &moving, rec.times[k], Keep::Body);
        match (fixed, moved) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    };
    let apart = out
        .scene
        .obstacles
        .iter()
        .any(|o| o.safety_distance > o.radius);
    let disc_gaps: Vec<Option<f64>> = if apart {
        times.iter().map(|&k| body(k)).collect()
    } else {
        Vec::new()
    };
    let mut series: Vec<(&str, &[Option<f64>], RGBColor)> = Vec::new();
    if gaps.iter().any(Option::is_some) {
        series.push(("closest vehicles (body gap)", &gaps, RGBColor(31, 119, 180)));
    }
    if margins.iter().any(Option::is_some) {
        series.push((
            "closest obstacle (margin to its safety distance or margin)",
            &margins,
            RGBColor(214, 39, 40),
        ));
    }
    if disc_gaps.iter().any(Option::is_some) {
        series.push((
            "closest disc obstacle (body gap to its radius)",
            &disc_gaps,
            RGBColor(148, 103, 189),
        ));
    }
    let area = root.titled(&out.scene.name, text(TITLE_SIZE))?;
    let mut b = Bounds::empty();
    for (_, values, _) in &series {
        for (&k, v) in times.iter().zip(values.iter()) {
            if let Some(v) = v {
                b.add(rec.times[k], *v);
            }
        }
    }
    let (t0, t1) = match (rec.times.first(), rec.times.last()) {
        (Some(&a), Some(&z)) if a.is_finite() && z.is_finite() && z > a => (a, z),
        (Some(&a), _) if a.is_finite() => (a, a + 1.0),
        _ => (0.0, 1.0),
    };
    // Always show 0 (contact) and a little below it.
    let (y0, y1) = if b.y0 <= b.y1 {
        let span = (b.y1.max(0.0) - b.y0.min(0.0)).max(0.1);
        (b.y0.min(0.0) - 0.05 * span, b.y1.max(0.0) + 0.08 * span)
    } else {
        (-0.1, 1.0)
    };
    let mut chart = ChartBuilder::on(&area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(t0..t1, y0..y1)?;
    draw_mesh(&mut chart, "t (s)", "clearance (m)")?;
    chart
        .draw_series(DashedLineSeries::new(
            [(t0, 0.0), (t1, 0.0)],
            6,
            4,
            BLACK.stroke_width(1),
        ))?
        .label("0: contact (the margin: at the safety distance)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    for (label, values, c) in &series {
        let pts = times
            .iter()
            .zip(values.iter())
            .filter_map(|(&k, v)| v.map(|v| (rec.times[k], v)));
        draw_line(
            &mut chart,
            segments(pts, |_, _| false),
            *c,
            2,
            Some(label.to_string()),
        )?;
    }
    draw_legend(&mut chart)
}

fn draw_yaw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, out: &RunOutput) -> DrawResult<DB> {
    draw_time_series(
        root,
        out,
        ValueAxis {
            desc: "ψ (deg)",
            range: |b| {
                if b.y0 <= b.y1 {
                    let pad = ((b.y1 - b.y0) * 0.05).max(5.0);
                    ((b.y0 - pad).max(-190.0), (b.y1 + pad).min(190.0))
                } else {
                    (-180.0, 180.0)
                }
            },
            // ψ is wrapped to (−180°, 180°]: do not draw the jump across the wrap.
            wraps: true,
        },
        out.recording.vehicles,
        |i| vehicle_name(out, i).into_owned(),
        |k, i| sample(out, k, i).map(|s| s.psi.to_degrees()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn links_in_both_directions_are_plotted_once() {
        let mut out = RunOutput {
            scene: towfleet_sim::SceneInfo {
                name: String::new(),
                vehicles: Vec::new(),
                links: vec![(0, 1), (1, 2), (0, 2), (2, 1), (1, 2)],
                obstacles: Vec::new(),
                shapes: Vec::new(),
                target: None,
            },
            recording: towfleet_sim::Recording::default(),
            summary: summary(),
            tow: None,
        };
        assert_eq!(distinct_links(&out), vec![(0, 1), (1, 2), (0, 2)]);
        out.scene.links.clear();
        assert!(distinct_links(&out).is_empty());
    }

    fn summary() -> towfleet_sim::Summary {
        towfleet_sim::Summary {
            method: "nsb",
            ..towfleet_sim::Summary::default()
        }
    }

    #[test]
    fn bundled_font_is_valid() {
        assert!(register_font("towfleet-test", FontStyle::Normal, FONT_BYTES).is_ok());
    }

    #[test]
    fn decimation_keeps_ends_and_cap() {
        for n in [0, 1, 2, 3, 1999, 2000, 2001, 4001, 10_000, 123_457] {
            let ks: Vec<usize> = decimated(n, MAX_POINTS_PER_LINE).collect();
            assert!(
                ks.len() <= MAX_POINTS_PER_LINE,
                "n = {n}: {} points",
                ks.len()
            );
            assert_eq!(ks.len() == n, n <= MAX_POINTS_PER_LINE);
            if n > 0 {
                assert_eq!(ks.first(), Some(&0));
                assert_eq!(ks.last(), Some(&(n - 1)));
            }
            assert!(ks.windows(2).all(|w| w[0] < w[1]));
        }
        assert_eq!(decimated(5, 2000).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4]);
    }

    #[test]
    fn snapshots_are_first_last_and_five_between() {
        assert_eq!(snapshot_indices(0), Vec::<usize>::new());
        assert_eq!(snapshot_indices(1), vec![0]);
        assert_eq!(snapshot_indices(61), vec![0, 10, 20, 30, 40, 50, 60]);
        assert_eq!(snapshot_indices(3), vec![0, 1, 2]);
    }

    #[test]
    fn equal_aspect_gives_equal_scale() {
        let b = equal_aspect(
            Bounds {
                x0: 0.0,
                x1: 15.0,
                y0: -2.0,
                y1: 4.0,
            },
            900,
            400,
        );
        let (sx, sy) = ((b.x1 - b.x0) / 900.0, (b.y1 - b.y0) / 400.0);
        assert!((sx - sy).abs() < 1e-12 * sx);
        assert!(b.x0 <= 0.0 && b.x1 >= 15.0 && b.y0 <= -2.0 && b.y1 >= 4.0);
    }

    #[test]
    fn sharp_turns_split_the_line_and_keep_it_connected() {
        // Pixels = data: right, right, back left (a reversal), up (a right angle), up again.
        let run = vec![
            (0.0, 0.0),
            (10.0, 0.0),
            (10.4, 0.0),
            (20.0, 0.0),
            (5.0, 0.0),
            (5.0, 10.0),
            (5.0, 20.0),
        ];
        let pieces = split_sharp_turns(run, |&(x, y)| (x.round() as i32, y.round() as i32));
        assert_eq!(
            pieces,
            vec![
                vec![(0.0, 0.0), (10.0, 0.0), (20.0, 0.0)],
                vec![(20.0, 0.0), (5.0, 0.0), (5.0, 10.0), (5.0, 20.0)],
            ]
        );
        // A single point stays a (one-point) piece; nothing is lost.
        assert_eq!(
            split_sharp_turns(vec![(1.0, 1.0)], |_| (0, 0)),
            vec![vec![(1.0, 1.0)]]
        );
    }

    fn sample_at(x: f64, y: f64) -> Sample {
        Sample {
            x,
            y,
            ..Sample::default()
        }
    }

    #[test]
    fn sweeps_match_brute_force() {
        // A seeded scatter of 60 vehicles with radii and 15 obstacles.
        let mut seed = 0x1234_5678_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let s: Vec<Sample> = (0..60)
            .map(|_| sample_at(20.0 * next(), 20.0 * next()))
            .collect();
        let radii: Vec<f64> = (0..60).map(|_| 0.5 * next()).collect();
        let obstacles: Vec<towfleet_sim::ObstacleInfo> = (0..15)
            .map(|_| towfleet_sim::ObstacleInfo {
                centre: nalgebra::Vector2::new(20.0 * next(), 20.0 * next()),
                radius: 0.3 * next(),
                safety_distance: 0.5 + next(),
                motion: towfleet_sim::ObstacleMotion::Fixed,
            })
            .collect();
        let mut brute_gap = f64::INFINITY;
        for i in 0..s.len() {
            for j in i + 1..s.len() {
                let d = (s[i].x - s[j].x).hypot(s[i].y - s[j].y);
                brute_gap = brute_gap.min(d - radii[i] - radii[j]);
            }
        }
        let (mut brute_margin, mut brute_body) = (f64::INFINITY, f64::INFINITY);
        for (v, r) in s.iter().zip(&radii) {
            for o in &obstacles {
                let d = (v.x - o.centre.x).hypot(v.y - o.centre.y);
                brute_margin = brute_margin.min(d - o.safety_distance - r);
                brute_body = brute_body.min(d - o.radius - r);
            }
        }
        let mut order = Vec::new();
        assert_eq!(min_body_gap(&s, &radii, &mut order), Some(brute_gap));
        let mut by_x: Vec<&towfleet_sim::ObstacleInfo> = obstacles.iter().collect();
        by_x.sort_by(|a, b| a.centre.x.total_cmp(&b.centre.x));
        let margin = |keep| min_obstacle_margin(&s, &radii, &by_x, keep);
        assert_eq!(margin(Keep::Safety), Some(brute_margin));
        // The body gap: each disc's own radius, not its safety distance.
        assert_eq!(margin(Keep::Body), Some(brute_body));
        assert!(brute_body > brute_margin);
        assert_eq!(min_body_gap(&s[..1], &radii[..1], &mut order), None);
        assert_eq!(min_obstacle_margin(&s, &radii, &[], Keep::Safety), None);
    }

    #[test]
    fn segments_break_at_non_finite_and_wraps() {
        let pts = [
            (0.0, 170.0),
            (1.0, 179.0),
            (2.0, -179.0),
            (3.0, f64::NAN),
            (4.0, 0.0),
        ];
        let runs = segments(pts.into_iter(), |(_, a), (_, b)| (a - b).abs() > 180.0);
        assert_eq!(
            runs,
            vec![
                vec![(0.0, 170.0), (1.0, 179.0)],
                vec![(2.0, -179.0)],
                vec![(4.0, 0.0)]
            ]
        );
    }
}
