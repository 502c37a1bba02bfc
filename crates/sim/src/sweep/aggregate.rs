//! The aggregate table of a sweep: its rows grouped by the values of some of the axes (all of
//! them for `aggregate.csv`, so that a group is one grid point and its Monte Carlo
//! repetitions), with, per group:
//!
//! - `runs`, `valid` (status `ok`), `successes` (`success` true), `reached`
//!   (`reached_target` true, among the valid runs) and `touched` (valid runs in which a body
//!   touched an obstacle: `min_obstacle_gap_m` below −[`crate::CONTACT_TOLERANCE_M`]; empty
//!   for a table without that column);
//! - `success_rate` = successes / valid, with its 95 % Wilson score interval
//!   `success_rate_low`, `success_rate_high` ([`wilson_interval`]);
//! - the mean, the smallest value and the 5 %, 50 % and 95 % quantiles of
//!   `time_to_target_s` (over the runs that reached the target), `min_safety_margin_m`,
//!   `min_obstacle_gap_m` and `min_vehicle_gap_m` (over the valid runs that have one; a table
//!   without the `min_obstacle_gap_m` column, written before it, gives empty cells for it).
//!   Quantiles interpolate linearly between order statistics (Hyndman and Fan's type 7,
//!   numpy's default).
//!
//! An empty set gives empty cells. Groups come in the order of their first run, which for the
//! full grid is the grid's order.

use super::columns::{Cell, CsvTable, csv_header, csv_line};

/// The z of a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// The Wilson score interval of `successes` out of `n` at 95 % (`None` for n = 0).
///
/// ```
/// let (lo, hi) = towfleet_sim::sweep::wilson_interval(10, 10).unwrap();
/// assert!((lo - 0.7225).abs() < 1e-4 && hi == 1.0);
/// ```
pub fn wilson_interval(successes: u64, n: u64) -> Option<(f64, f64)> {
    if n == 0 {
        return None;
    }
    let (s, n) = (successes as f64, n as f64);
    let p = s / n;
    let z2 = Z95 * Z95;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = Z95 / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // The ends are exact at 0 and n successes (rounding would leave 1e-16 of them).
    let low = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let high = if s == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    Some((low, high))
}

/// Summary statistics of a set of numbers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// How many.
    pub n: usize,
    /// Mean (`None` when empty).
    pub mean: Option<f64>,
    /// Smallest.
    pub min: Option<f64>,
    /// 5 % quantile.
    pub q05: Option<f64>,
    /// Median.
    pub q50: Option<f64>,
    /// 95 % quantile.
    pub q95: Option<f64>,
}

impl Stats {
    /// The statistics of `xs` (any order).
    pub fn of(mut xs: Vec<f64>) -> Stats {
        xs.sort_by(f64::total_cmp);
        let n = xs.len();
        if n == 0 {
            return Stats::default();
        }
        let q = |p: f64| {
            let h = (n - 1) as f64 * p;
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            xs[lo] + (h - lo as f64) * (xs[hi] - xs[lo])
        };
        Stats {
            n,
            mean: Some(xs.iter().sum::<f64>() / n as f64),
            min: Some(xs[0]),
            q05: Some(q(0.05)),
            q50: Some(q(0.5)),
            q95: Some(q(0.95)),
        }
    }
}

/// One group of the aggregate table.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    /// The group's values of the grouping columns, as written in the rows.
    pub key: Vec<String>,
    /// Runs in the group.
    pub runs: u64,
    /// Runs with status `ok`.
    pub valid: u64,
    /// Runs that succeeded.
    pub successes: u64,
    /// Valid runs whose leader reached its target.
    pub reached: u64,
    /// Valid runs in which a vehicle's body touched an obstacle (`None`: the table has no
    /// `min_obstacle_gap_m`).
    pub touched: Option<u64>,
    /// successes / valid.
    pub success_rate: Option<f64>,
    /// Its 95 % Wilson interval.
    pub interval: Option<(f64, f64)>,
    /// Time to target (s) of the runs that reached it.
    pub time_to_target: Stats,
    /// Smallest safety margin (m).
    pub safety_margin: Stats,
    /// Smallest body gap between a vehicle and an obstacle (m; negative: they touched).
    pub obstacle_gap: Stats,
    /// Smallest vehicle body gap (m).
    pub vehicle_gap: Stats,
}

/// A results table that cannot be aggregated.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the results have no column '{0}'")]
pub struct AggregateError(pub String);

/// The groups of `table` by the columns `by` (module docs).
///
/// # Errors
///
/// A column of `by`, or one the statistics need, missing from the table.
pub fn aggregate(table: &CsvTable, by: &[String]) -> Result<Vec<Group>, AggregateError> {
    let mut a = Aggregator::new(&table.header, by)?;
    a.add(&table.rows);
    Ok(a.finish())
}

/// The aggregation of rows that come in parts (a sweep's chunks), so that a large sweep's
/// results are never all in memory: [`Aggregator::add`] each part, then
/// [`Aggregator::finish`].
#[derive(Debug)]
pub struct Aggregator {
    keys: Vec<usize>,
    /// status, success, reached_target, time_to_target_s, min_safety_margin_m,
    /// min_vehicle_gap_m.
    cols: [usize; 6],
    /// min_obstacle_gap_m, if the table has it.
    obstacle_gap: Option<usize>,
    groups: Vec<Acc>,
    index: std::collections::HashMap<Vec<String>, usize>,
}

#[derive(Debug)]
struct Acc {
    group: Group,
    ttt: Vec<f64>,
    margin: Vec<f64>,
    obstacle_gap: Vec<f64>,
    gap: Vec<f64>,
}

impl Aggregator {
    /// An aggregation of rows of columns `header` by the columns `by`.
    ///
    /// # Errors
    ///
    /// A column of `by`, or one the statistics need, missing from `header`.
    pub fn new(header: &[String], by: &[String]) -> Result<Aggregator, AggregateError> {
        let col = |name: &str| {
            header
                .iter()
                .position(|h| h == name)
                .ok_or_else(|| AggregateError(name.to_string()))
        };
        let keys: Vec<usize> = by.iter().map(|c| col(c)).collect::<Result<_, _>>()?;
        let mut cols = [0; 6];
        for (slot, name) in cols.iter_mut().zip([
            "status",
            "success",
            "reached_target",
            "time_to_target_s",
            "min_safety_margin_m",
            "min_vehicle_gap_m",
        ]) {
            *slot = col(name)?;
        }
        Ok(Aggregator {
            keys,
            cols,
            obstacle_gap: col("min_obstacle_gap_m").ok(),
            groups: Vec::new(),
            index: Default::default(),
        })
    }

    /// Adds rows (each as long as the header).
    pub fn add(&mut self, rows: &[Vec<String>]) {
        let [status, success, reached, ttt, margin, gap] = self.cols;
        for row in rows {
            let key: Vec<String> = self.keys.iter().map(|&k| row[k].clone()).collect();
            let groups = &mut self.groups;
            let g = *self.index.entry(key.clone()).or_insert_with(|| {
                groups.push(Acc {
                    group: Group {
                        key,
                        runs: 0,
                        valid: 0,
                        successes: 0,
                        reached: 0,
                        touched: self.obstacle_gap.map(|_| 0),
                        success_rate: None,
                        interval: None,
                        time_to_target: Stats::default(),
                        safety_margin: Stats::default(),
                        obstacle_gap: Stats::default(),
                        vehicle_gap: Stats::default(),
                    },
                    ttt: Vec::new(),
                    margin: Vec::new(),
                    obstacle_gap: Vec::new(),
                    gap: Vec::new(),
                });
                groups.len() - 1
            });
            let acc = &mut self.groups[g];
            acc.group.runs += 1;
            if row[status] != "ok" {
                continue;
            }
            acc.group.valid += 1;
            acc.group.successes += u64::from(row[success] == "true");
            if row[reached] == "true" {
                acc.group.reached += 1;
                acc.ttt.extend(row[ttt].parse::<f64>().ok());
            }
            acc.margin.extend(row[margin].parse::<f64>().ok());
            if let Some(c) = self.obstacle_gap {
                let gap = row[c].parse::<f64>().ok();
                acc.obstacle_gap.extend(gap);
                if let (Some(t), Some(g)) = (&mut acc.group.touched, gap)
                    && g < -crate::CONTACT_TOLERANCE_M
                {
                    *t += 1;
                }
            }
            acc.gap.extend(row[gap].parse::<f64>().ok());
        }
    }

    /// The groups, in the order of their first row.
    pub fn finish(self) -> Vec<Group> {
        self.groups
            .into_iter()
            .map(|mut a| {
                let g = &mut a.group;
                g.success_rate = (g.valid > 0).then(|| g.successes as f64 / g.valid as f64);
                g.interval = wilson_interval(g.successes, g.valid);
                g.time_to_target = Stats::of(a.ttt);
                g.safety_margin = Stats::of(a.margin);
                g.obstacle_gap = Stats::of(a.obstacle_gap);
                g.vehicle_gap = Stats::of(a.gap);
                a.group
            })
            .collect()
    }
}

/// The aggregate table as CSV: the grouping columns, then the counts, the rate and the
/// statistics (module docs), in that order.
pub fn aggregate_csv(by: &[String], groups: &[Group]) -> String {
    let mut header: Vec<String> = by.to_vec();
    for c in [
        "runs",
        "valid",
        "successes",
        "reached",
        "touched",
        "success_rate",
        "success_rate_low",
        "success_rate_high",
    ] {
        header.push(c.into());
    }
    for (name, with_min) in [
        ("time_to_target_s", false),
        ("min_safety_margin_m", true),
        ("min_obstacle_gap_m", true),
        ("min_vehicle_gap_m", true),
    ] {
        header.push(format!("{name}_mean"));
        if with_min {
            header.push(format!("{name}_min"));
        }
        for q in ["q05", "q50", "q95"] {
            header.push(format!("{name}_{q}"));
        }
    }
    let mut text = csv_header(&header);
    let opt = |x: Option<f64>| x.map_or(Cell::Empty, Cell::Float);
    for g in groups {
        let mut cells: Vec<Cell> = g
            .key
            .iter()
            .map(|k| match k.parse::<f64>() {
                Ok(x) => Cell::Float(x),
                Err(_) => Cell::Text(k.clone()),
            })
            .collect();
        cells.extend([
            Cell::UInt(g.runs),
            Cell::UInt(g.valid),
            Cell::UInt(g.successes),
            Cell::UInt(g.reached),
            g.touched.map_or(Cell::Empty, Cell::UInt),
            opt(g.success_rate),
            opt(g.interval.map(|i| i.0)),
            opt(g.interval.map(|i| i.1)),
        ]);
        for (s, with_min) in [
            (&g.time_to_target, false),
            (&g.safety_margin, true),
            (&g.obstacle_gap, true),
            (&g.vehicle_gap, true),
        ] {
            cells.push(opt(s.mean));
            if with_min {
                cells.push(opt(s.min));
            }
            cells.extend([opt(s.q05), opt(s.q50), opt(s.q95)]);
        }
        text.push_str(&csv_line(&cells));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let s = Stats::of(vec![4.0, 1.0, 3.0, 2.0, 5.0]);
        assert_eq!(s.n, 5);
        assert_eq!(s.mean, Some(3.0));
        assert_eq!(s.min, Some(1.0));
        // h = 4p: 0.2 → 1.2, 2 → 3, 3.8 → 4.8.
        assert_eq!(s.q05, Some(1.2));
        assert_eq!(s.q50, Some(3.0));
        assert_eq!(s.q95, Some(4.8));
        let one = Stats::of(vec![7.0]);
        assert_eq!((one.q05, one.q95), (Some(7.0), Some(7.0)));
        assert_eq!(Stats::of(vec![]).mean, None);
    }

    #[test]
    fn wilson_matches_hand_values() {
        // 8 of 10: p = 0.8, z² = 3.8415; centre = (0.8 + 0.19207)/1.38415 = 0.71674,
        // half = 1.95996/1.38415·sqrt(0.016 + 0.0096037) = 0.22657.
        let (lo, hi) = wilson_interval(8, 10).expect("n > 0");
        assert!((lo - 0.4902).abs() < 1e-4, "{lo}");
        assert!((hi - 0.9433).abs() < 1e-4, "{hi}");
        let (lo, hi) = wilson_interval(0, 5).expect("n > 0");
        assert_eq!(lo, 0.0);
        assert!((hi - 0.4345).abs() < 1e-4, "{hi}");
        assert_eq!(wilson_interval(0, 0), None);
    }

    #[test]
    fn groups_count_by_key_in_first_seen_order() {
        let text = "a,status,success,reached_target,time_to_target_s,min_safety_margin_m,min_vehicle_gap_m\n\
                    1,ok,true,true,10,0.5,1\n\
                    2,ok,false,true,20,-0.1,2\n\
                    1,ok,false,false,,0.2,\n\
                    1,invalid,false,,,,\n\
                    2,ok,true,true,30,0.3,3\n";
        let table = CsvTable::parse(text).expect("parse");
        let groups = aggregate(&table, &["a".to_string()]).expect("aggregate");
        assert_eq!(groups.len(), 2);
        let g1 = &groups[0];
        assert_eq!(g1.key, vec!["1"]);
        assert_eq!((g1.runs, g1.valid, g1.successes, g1.reached), (3, 2, 1, 1));
        assert_eq!(g1.success_rate, Some(0.5));
        assert_eq!(g1.time_to_target.mean, Some(10.0));
        assert_eq!(g1.safety_margin.mean, Some(0.35));
        assert_eq!(g1.vehicle_gap.n, 1);
        let g2 = &groups[1];
        assert_eq!((g2.runs, g2.valid, g2.successes, g2.reached), (2, 2, 1, 2));
        assert_eq!(g2.time_to_target.q50, Some(25.0));
        assert_eq!(g2.safety_margin.min, Some(-0.1));
        let csv = aggregate_csv(&["a".to_string()], &groups);
        let back = CsvTable::parse(&csv).expect("parse");
        assert_eq!(back.rows.len(), 2);
        assert_eq!(
            back.rows[0][back.column("success_rate").expect("col")],
            "0.5"
        );
        assert!(matches!(
            aggregate(&table, &["b".to_string()]),
            Err(AggregateError(c)) if c == "b"
        ));
        // Written before the body gap to obstacles: its cells are empty.
        assert_eq!((g1.obstacle_gap.n, g1.touched), (0, None));
        assert_eq!(back.rows[0][back.column("touched").expect("col")], "");
        let i = back.column("min_obstacle_gap_m_min").expect("col");
        assert_eq!(back.rows[0][i], "");
    }

    #[test]
    fn the_body_gap_to_obstacles_is_aggregated_when_the_table_has_it() {
        let text = "a,status,success,reached_target,time_to_target_s,min_safety_margin_m,min_obstacle_gap_m,min_vehicle_gap_m\n\
                    1,ok,true,true,10,0.5,0.6,1\n\
                    1,ok,false,true,20,-0.3,-0.2,2\n\
                    1,failed,false,,,,-9,\n";
        let table = CsvTable::parse(text).expect("parse");
        let groups = aggregate(&table, &["a".to_string()]).expect("aggregate");
        let g = &groups[0].obstacle_gap;
        assert_eq!((g.n, g.min, g.q50), (2, Some(-0.2), Some(0.2)));
        // The run whose body went 0.2 m into an obstacle; not the failed one's cell.
        assert_eq!(groups[0].touched, Some(1));
        let csv = aggregate_csv(&["a".to_string()], &groups);
        let back = CsvTable::parse(&csv).expect("parse");
        let i = back.column("min_obstacle_gap_m_min").expect("col");
        assert_eq!(back.rows[0][i], "-0.2");
    }
}
