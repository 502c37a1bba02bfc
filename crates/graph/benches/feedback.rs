//! One formation-feedback evaluation `u = −(D ⊗ I_2) ψ((Dᵀ ⊗ I_2) x)` for N = 10, 1,000 and
//! 10,000 vehicles on a nearest-4 graph (about 2.7 links per vehicle, each vehicle on about 5.4
//! links). Inputs are seeded and built outside the timed closures; throughput is in links, so
//! criterion reports time per link, which must stay flat (O(N + ℓ)) across sizes.
//!
//! Variants: `three_pass` (relative, ψ per link, feedback: the API the simulation calls),
//! `fused` (one pass, no z / ψ buffers), and `fused_bounded_distance` (the costliest
//! built-in potential).

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector2;
use towfleet_graph::{
    BoundedPotential, DisplacementPotential, DistancePotential, Formation, Graph, LinkId, Potential,
};

/// SplitMix64: a small seeded generator so the bench needs no `rand` dependency.
struct SplitMix(u64);

impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

struct Case {
    g: Graph,
    x: Vec<Vector2<f64>>,
    displacement: DisplacementPotential<2>,
    distance: BoundedPotential<DistancePotential>,
}

/// `n` vehicles uniformly in a square with about 4 m² per vehicle, nearest-4 graph, targets
/// from those positions, current state a seeded perturbation of them.
fn case(n: usize, seed: u64) -> Case {
    let mut rng = SplitMix(seed);
    let side = 2.0 * (n as f64).sqrt();
    let xf = Formation::new(
        (0..n)
            .map(|_| Vector2::new(rng.next_f64() * side, rng.next_f64() * side))
            .collect(),
    );
    let g = Graph::nearest_k(&xf.positions, 4);
    let x = xf
        .positions
        .iter()
        .map(|p| p + Vector2::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5))
        .collect();
    let displacement = DisplacementPotential::from_formation(&xf, &g, 1.0).expect("valid");
    let distance = BoundedPotential::new(
        DistancePotential::from_formation(&xf, &g, 0.5).expect("valid"),
        1.0,
    )
    .expect("valid");
    Case {
        g,
        x,
        displacement,
        distance,
    }
}

fn bench_feedback(c: &mut Criterion) {
    let mut group = c.benchmark_group("feedback");
    for n in [10usize, 1_000, 10_000] {
        let Case {
            g,
            x,
            displacement,
            distance,
        } = case(n, 0x5EED ^ n as u64);
        let l = g.link_count();
        group.throughput(Throughput::Elements(l as u64));
        let mut z = vec![Vector2::zeros(); l];
        let mut psi = vec![Vector2::zeros(); l];
        let mut u = vec![Vector2::zeros(); n];

        group.bench_function(
            BenchmarkId::new("three_pass", format!("N={n}/links={l}")),
            |b| {
                b.iter(|| {
                    g.relative(black_box(&x), &mut z).expect("sizes");
                    for (k, (p, zk)) in psi.iter_mut().zip(&z).enumerate() {
                        *p = displacement.psi(LinkId(k), zk);
                    }
                    g.feedback(&psi, &mut u).expect("sizes");
                    black_box(&u);
                });
            },
        );
        group.bench_function(BenchmarkId::new("fused", format!("N={n}/links={l}")), |b| {
            b.iter(|| {
                g.formation_feedback(&displacement, black_box(&x), &mut u)
                    .expect("sizes");
                black_box(&u);
            });
        });
        group.bench_function(
            BenchmarkId::new("fused_bounded_distance", format!("N={n}/links={l}")),
            |b| {
                b.iter(|| {
                    g.formation_feedback(&distance, black_box(&x), &mut u)
                        .expect("sizes");
                    black_box(&u);
                });
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench_feedback);
criterion_main!(benches);
