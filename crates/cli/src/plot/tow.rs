//! The tow's figures (issue 15): the cable's shape at the snapshot times, seen from above and
//! from the side, and the tensions at both ends of both cables over time.

use plotters::coord::Shift;
use plotters::prelude::*;
use towfleet_sim::RunOutput;
use towfleet_sim::tow::TowRecording;

use super::{
    Bounds, DrawResult, MARGIN, TITLE_SIZE, ValueAxis, X_LABEL_AREA, Y_LABEL_AREA, colour,
    draw_legend, draw_mesh, draw_time_series, equal_aspect, snapshot_indices, text,
};

/// The tensions' names, in [`TowRecording::tensions`] order.
const TENSIONS: [&str; 4] = [
    "primary, at the ship",
    "primary, at the depressor",
    "secondary, at the depressor",
    "secondary, at the towfish",
];

/// Tension at both ends of both cables over time: the primary's (kN) above, the secondary's
/// (N) below, as their scales differ by orders of magnitude.
pub(super) fn draw_tension<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    out: &RunOutput,
) -> DrawResult<DB> {
    let Some(tow) = &out.tow else {
        return Ok(());
    };
    let (upper, lower) = root.split_vertically(root.dim_in_pixel().1 / 2);
    let range = |b: Bounds| {
        if b.y0 <= b.y1 {
            (0.0, (b.y1 * 1.1).max(1e-3))
        } else {
            (0.0, 1.0)
        }
    };
    for (area, first, scale, desc) in [
        (&upper, 0, 1e-3, "primary tension (kN)"),
        (&lower, 2, 1.0, "secondary tension (N)"),
    ] {
        draw_time_series(
            area,
            out,
            ValueAxis {
                desc,
                range,
                wraps: false,
            },
            2,
            |i| TENSIONS[first + i].to_string(),
            |k, i| tow.tensions.get(k).map(|t| t[first + i] * scale),
        )?;
    }
    Ok(())
}

/// The nodes of record `k`: the primary cable's, then the secondary's.
fn nodes(tow: &TowRecording, k: usize) -> (&[nalgebra::Vector3<f64>], &[nalgebra::Vector3<f64>]) {
    let row = &tow.nodes[k * tow.nodes_per_record..(k + 1) * tow.nodes_per_record];
    row.split_at(tow.primary_nodes)
}

/// The cable from above (x–y, equal axes) with the ship's, the depressor's and the towfish's
/// tracks, and from the side (depth against the horizontal distance from the ship), at the
/// formation snapshot times.
pub(super) fn draw_cable<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    out: &RunOutput,
) -> DrawResult<DB> {
    let Some(tow) = &out.tow else {
        return Ok(());
    };
    let area = root.titled(&format!("{}: tow cable", out.scene.name), text(TITLE_SIZE))?;
    let (top, side) = area.split_horizontally(area.dim_in_pixel().0 * 11 / 20);
    let snaps = snapshot_indices(tow.times.len());
    let ship = RGBColor(40, 40, 40);
    let depressor = RGBColor(140, 86, 75);
    let (primary_c, secondary_c) = (RGBColor(31, 119, 180), RGBColor(214, 39, 40));
    // From above.
    let mut b = Bounds::empty();
    for p in &tow.nodes {
        b.add(p.x, p.y);
    }
    for p in &tow.ship {
        b.add(p.x, p.y);
    }
    let b = b.padded(0.05, 1.0);
    let (w, h) = top.dim_in_pixel();
    let b = equal_aspect(
        b,
        w as i32 - 2 * MARGIN - Y_LABEL_AREA,
        h as i32 - 2 * MARGIN - X_LABEL_AREA,
    );
    let mut chart = ChartBuilder::on(&top)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(b.x0..b.x1, b.y0..b.y1)?;
    draw_mesh(&mut chart, "x (m)", "y (m)")?;
    chart
        .draw_series(LineSeries::new(
            tow.ship.iter().map(|p| (p.x, p.y)),
            ship.stroke_width(2),
        ))?
        .label("ship")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ship.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            tow.depressor.iter().map(|p| (p.x, p.y)),
            depressor.stroke_width(1),
        ))?
        .label("depressor")
        .legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], depressor.stroke_width(1))
        });
    for (j, &k) in snaps.iter().enumerate() {
        let (p, s) = nodes(tow, k);
        let first = j == 0;
        let a = chart.draw_series(LineSeries::new(
            p.iter().map(|q| (q.x, q.y)),
            primary_c.stroke_width(2),
        ))?;
        if first {
            a.label("primary cable").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], primary_c.stroke_width(2))
            });
        }
        let c = chart.draw_series(LineSeries::new(
            s.iter().map(|q| (q.x, q.y)),
            secondary_c.stroke_width(2),
        ))?;
        if first {
            c.label("secondary cable").legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], secondary_c.stroke_width(2))
            });
        }
        if let Some(end) = s.last() {
            chart.draw_series(std::iter::once(Circle::new(
                (end.x, end.y),
                4,
                colour(0, 1).filled(),
            )))?;
        }
    }
    draw_legend(&mut chart)?;

    // From the side: depth against the horizontal distance from the ship.
    let mut b = Bounds::empty();
    for (k, s) in tow.ship.iter().enumerate() {
        let (p, q) = nodes(tow, k);
        for n in p.iter().chain(q) {
            b.add((n.xy() - s).norm(), n.z);
        }
    }
    let b = b.padded(0.05, 1.0);
    let mut chart = ChartBuilder::on(&side)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(b.x0.min(0.0)..b.x1, b.y1..b.y0.min(0.0))?;
    draw_mesh(
        &mut chart,
        "horizontal distance from the ship (m)",
        "depth (m)",
    )?;
    for (j, &k) in snaps.iter().enumerate() {
        let s = tow.ship[k];
        let (p, q) = nodes(tow, k);
        let shade = |c: RGBColor| c.mix(0.35 + 0.65 * (j + 1) as f64 / snaps.len() as f64);
        chart.draw_series(LineSeries::new(
            p.iter().map(|n| ((n.xy() - s).norm(), n.z)),
            shade(primary_c).stroke_width(2),
        ))?;
        chart.draw_series(LineSeries::new(
            q.iter().map(|n| ((n.xy() - s).norm(), n.z)),
            shade(secondary_c).stroke_width(2),
        ))?;
    }
    Ok(())
}
