//! The figures of a sweep, from its aggregate groups, as SVG and PNG in the house style of
//! [`crate::plot`] (the embedded DejaVu Sans, the same margins and grid):
//!
//! - `success.svg/png`: the success rate against one axis (the others pooled), with the 95 %
//!   Wilson interval of each point as an error bar;
//! - `success-map.svg/png`: a heat map of the success rate over two axes (the others pooled),
//!   each cell labelled with its rate and its number of valid runs; a cell without a valid run
//!   is grey.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::ranged1d::{IntoSegmentedCoord, SegmentValue};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use towfleet_sim::sweep::Group;

use crate::output::OutputError;
use crate::plot::{
    Draw, DrawResult, MARGIN, TITLE_SIZE, WIDTH, X_LABEL_AREA, Y_LABEL_AREA, draw_mesh, save, text,
};

/// File stem of the success-rate line plot.
pub const LINE_STEM: &str = "success";
/// File stem of the heat map.
pub const MAP_STEM: &str = "success-map";

/// Cells per axis above which the heat map's cells carry no text.
const LABELLED_CELLS: usize = 24;

/// One point of the line plot: the axis value, the rate and its interval.
#[derive(Clone, Copy, Debug)]
struct Point {
    x: f64,
    rate: f64,
    low: f64,
    high: f64,
}

/// Writes the success rate of `groups` (grouped by the one axis `axis`) against it into `dir`.
/// Groups without a valid run are left out. Returns the SVG and PNG paths.
pub fn plot_line(
    dir: &Path,
    title: &str,
    axis: &str,
    groups: &[Group],
) -> Result<[PathBuf; 2], OutputError> {
    let mut points: Vec<Point> = groups
        .iter()
        .filter_map(|g| {
            let x = g.key.first()?.parse::<f64>().ok()?;
            let rate = g.success_rate?;
            let (low, high) = g.interval?;
            Some(Point { x, rate, low, high })
        })
        .collect();
    points.sort_by(|a, b| a.x.total_cmp(&b.x));
    let runs = groups.iter().map(|g| g.valid).max().unwrap_or(0);
    struct Line<'a> {
        title: &'a str,
        axis: &'a str,
        points: Vec<Point>,
        runs: u64,
    }
    impl Draw for Line<'_> {
        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
            root.fill(&WHITE)?;
            let area = root.titled(self.title, text(TITLE_SIZE))?;
            let (x0, x1) = match (self.points.first(), self.points.last()) {
                (Some(a), Some(b)) if b.x > a.x => {
                    let pad = (b.x - a.x) * 0.04;
                    (a.x - pad, b.x + pad)
                }
                (Some(a), _) => (a.x - 1.0, a.x + 1.0),
                _ => (0.0, 1.0),
            };
            let mut chart = ChartBuilder::on(&area)
                .margin(MARGIN)
                .x_label_area_size(X_LABEL_AREA)
                .y_label_area_size(Y_LABEL_AREA)
                .build_cartesian_2d(x0..x1, -0.02..1.05)?;
            draw_mesh(&mut chart, self.axis, "success rate")?;
            let blue = RGBColor(31, 119, 180);
            for p in &self.points {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(p.x, p.low), (p.x, p.high)],
                    blue.mix(0.6).stroke_width(2),
                )))?;
                let cap = (x1 - x0) * 0.006;
                for y in [p.low, p.high] {
                    chart.draw_series(std::iter::once(PathElement::new(
                        vec![(p.x - cap, y), (p.x + cap, y)],
                        blue.mix(0.6).stroke_width(2),
                    )))?;
                }
            }
            chart
                .draw_series(LineSeries::new(
                    self.points.iter().map(|p| (p.x, p.rate)),
                    blue.stroke_width(2),
                ))?
                .label(format!("success rate (up to {} runs per point)", self.runs))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2))
                });
            chart
                .draw_series(
                    self.points
                        .iter()
                        .map(|p| Circle::new((p.x, p.rate), 4, blue.filled())),
                )?
                .label("95 % Wilson interval")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x + 10, y - 6), (x + 10, y + 6)], blue.mix(0.6))
                });
            // Lower left: success rates are mostly high, so the upper corners are taken.
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(160, 160, 160))
                .label_font(text(15))
                .draw()
        }
    }
    save(
        dir,
        LINE_STEM,
        (WIDTH, 600),
        &Line {
            title,
            axis,
            points,
            runs,
        },
    )
}

/// The viridis colour map at `t` ∈ [0, 1] (five anchors, linear between).
fn viridis(t: f64) -> RGBColor {
    const ANCHORS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f64;
    let (a, b) = (ANCHORS[i], ANCHORS[i + 1]);
    let lerp = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(lerp(a.0, b.0), lerp(a.1, b.1), lerp(a.2, b.2))
}

/// A heat-map cell: its column, row, rate and valid runs.
type Cell = (usize, usize, Option<f64>, u64);

/// Writes the heat map of the success rate of `groups` (grouped by the two axes `x` then `y`)
/// into `dir`. Returns the SVG and PNG paths.
pub fn plot_map(
    dir: &Path,
    title: &str,
    x: &str,
    y: &str,
    groups: &[Group],
) -> Result<[PathBuf; 2], OutputError> {
    let values = |k: usize| {
        let mut v: Vec<f64> = groups
            .iter()
            .filter_map(|g| g.key.get(k)?.parse::<f64>().ok())
            .collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (xs, ys) = (values(0), values(1));
    let find = |v: &[f64], s: Option<&String>| {
        let x = s?.parse::<f64>().ok()?;
        v.iter().position(|&u| u == x)
    };
    let cells: Vec<Cell> = groups
        .iter()
        .filter_map(|g| {
            Some((
                find(&xs, g.key.first())?,
                find(&ys, g.key.get(1))?,
                g.success_rate,
                g.valid,
            ))
        })
        .collect();
    struct Map<'a> {
        title: &'a str,
        x: &'a str,
        y: &'a str,
        xs: Vec<f64>,
        ys: Vec<f64>,
        cells: Vec<Cell>,
    }
    impl Draw for Map<'_> {
        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
            root.fill(&WHITE)?;
            let area = root.titled(self.title, text(TITLE_SIZE))?;
            let (w, _) = area.dim_in_pixel();
            let (main, bar) = area.split_horizontally(w.saturating_sub(130));
            let (nx, ny) = (self.xs.len().max(1) as i32, self.ys.len().max(1) as i32);
            // `(0..n).into_segmented()` has the n + 1 segments 0 ..= n: n − 1 for n cells (a
            // single cell keeps two segments, the second empty).
            let mut chart = ChartBuilder::on(&main)
                .margin(MARGIN)
                .x_label_area_size(X_LABEL_AREA)
                .y_label_area_size(Y_LABEL_AREA)
                .build_cartesian_2d(
                    (0..(nx - 1).max(1)).into_segmented(),
                    (0..(ny - 1).max(1)).into_segmented(),
                )?;
            // The far edge of a cell: the next segment's start, or the axis's end.
            let edge = |k: i32, n: i32| {
                if k + 1 >= n && n > 1 {
                    SegmentValue::Last
                } else {
                    SegmentValue::Exact(k + 1)
                }
            };
            let label = |v: &[f64], s: &SegmentValue<i32>| match s {
                SegmentValue::CenterOf(i) => v
                    .get(*i as usize)
                    .map_or_else(String::new, |x| format!("{x}")),
                _ => String::new(),
            };
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc(self.x)
                .y_desc(self.y)
                .x_labels(self.xs.len().min(30))
                .y_labels(self.ys.len().min(30))
                .x_label_formatter(&|s| label(&self.xs, s))
                .y_label_formatter(&|s| label(&self.ys, s))
                .label_style(text(15))
                .axis_desc_style(text(18))
                .draw()?;
            let labelled = self.xs.len() <= LABELLED_CELLS && self.ys.len() <= LABELLED_CELLS;
            for &(i, j, rate, valid) in &self.cells {
                let (i, j) = (i as i32, j as i32);
                let fill = rate.map_or(RGBColor(200, 200, 200), viridis);
                chart.draw_series(std::iter::once(Rectangle::new(
                    [
                        (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                        (edge(i, nx), edge(j, ny)),
                    ],
                    fill.filled(),
                )))?;
                if labelled {
                    let ink = if rate.is_some_and(|r| r > 0.6) {
                        BLACK
                    } else {
                        WHITE
                    };
                    let words = match rate {
                        Some(r) => format!("{:.0}% ({valid})", 100.0 * r),
                        None => "no run".into(),
                    };
                    let style = text(13)
                        .color(&ink)
                        .pos(Pos::new(HPos::Center, VPos::Center));
                    chart.draw_series(std::iter::once(Text::new(
                        words,
                        (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j)),
                        style,
                    )))?;
                }
            }
            // The colour bar.
            let mut scale = ChartBuilder::on(&bar)
                .margin(MARGIN)
                .margin_left(10)
                .x_label_area_size(X_LABEL_AREA)
                .y_label_area_size(55)
                .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
            scale
                .configure_mesh()
                .disable_mesh()
                .disable_x_axis()
                .y_labels(6)
                .y_label_formatter(&|v| format!("{:.0}%", 100.0 * v))
                .label_style(text(14))
                .draw()?;
            let steps = 100;
            scale.draw_series((0..steps).map(|k| {
                let (a, b) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
                Rectangle::new([(0.0, a), (1.0, b)], viridis((a + b) / 2.0).filled())
            }))?;
            Ok(())
        }
    }
    save(
        dir,
        MAP_STEM,
        (WIDTH, 700),
        &Map {
            title,
            x,
            y,
            xs,
            ys,
            cells,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn viridis_runs_from_purple_to_yellow() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(0.5), RGBColor(33, 145, 140));
        assert_eq!(viridis(-1.0), viridis(0.0));
    }
}
