//! Every benchmark workload does what it says: its mix (active barriers and separations,
//! kept constraints, the general composition path) stays inside the bounds it states
//! (`bench::mix_bounds`), its runs keep the safety distances, and `large` and `medium` start
//! out of formation on a graph of the stated degree. A workload turned trivial fails here.

use towfleet_sim::{Simulation, bench};

/// Runs workload `name` to its end and checks its mix against its bounds.
fn check(name: &str) -> towfleet_sim::Mix {
    let sc = bench::workload(name, None).expect("builds");
    let mut sim = Simulation::new(&sc).expect("valid");
    sim.set_mix_tracking(true);
    sim.step_n(u64::MAX).expect("runs");
    let mix = sim.mix().expect("tracked");
    let bounds = bench::mix_bounds(name).expect("every workload states its mix");
    let broken = bounds.violations(&mix);
    assert!(broken.is_empty(), "{name}: {broken:?}\n{mix:#?}");
    // Safety holds in every workload (5 mm tolerance, as the marine suites).
    let (margin, separation) = sim.closest();
    assert!(margin >= -5e-3, "{name}: safety margin {margin}");
    let d = sc.avoidance.separation;
    if d > 0.0 && separation.is_finite() {
        assert!(
            separation >= d - 5e-3,
            "{name}: separation {separation} < {d}"
        );
    }
    mix
}

#[test]
fn large_has_barriers_separations_and_two_paths() {
    let mix = check("large");
    assert!(mix.tie_breaks > 0, "head-on encounters need the tie-break");
    assert!(mix.rank_deficient > 0);
    assert!(mix.list_builds > 0);
}

#[test]
fn medium_has_barriers_and_separations() {
    check("medium");
}

#[test]
fn case3_crowd_and_coast_keep_their_mix() {
    check("case3");
    check("crowd");
    check("coast");
}

#[test]
fn the_cruise_workloads_stay_what_they_are() {
    let mix = check("cruise");
    assert_eq!(mix.constrained_share, 0.0);
    check("cruise-marine");
}

/// `large` and `medium` start perturbed from their slots (the formation is still forming) on a
/// nearest-4 graph of about 2 links per vehicle (average degree about 4; 2.19 links per vehicle
/// in the 10 × 10 `medium`, whose edges have more nearest ties).
#[test]
fn large_and_medium_start_out_of_formation_on_the_stated_graph() {
    for (name, spacing) in [("large", 1.2), ("medium", 3.0)] {
        let sc = bench::workload(name, None).expect("builds");
        let f = sc.formation.as_ref().expect("a formation");
        let n = sc.vehicles.len();
        let links = f.graph.link_count() as f64 / n as f64;
        assert!(
            (1.9..=2.25).contains(&links),
            "{name}: {links} links per vehicle"
        );
        let worst = f
            .graph
            .links()
            .map(|(i, j)| {
                let now = sc.vehicles[i].initial.eta.xy() - sc.vehicles[j].initial.eta.xy();
                (now - (f.positions[i] - f.positions[j])).norm()
            })
            .fold(0.0, f64::max);
        assert!(
            worst > 0.3 * spacing,
            "{name}: starts {worst} m from the shape"
        );
    }
}
