//! Kernel evaluation: W, dW/dr and dW/dh together for each of the six kernels,
//! over separations spread across the support (what the density and force
//! loops evaluate per pair).
#![allow(missing_docs)] // criterion_group! generates undocumented functions

use criterion::{BenchmarkId, Criterion, Throughput, black_box, criterion_group, criterion_main};
use sph_kernels::{Kernel, KernelChoice, with_kernel};

const PAIRS: usize = 100_000;

fn separations<K: Kernel>(k: K) -> Vec<f64> {
    // A quasi-random spread of r/h over [0, R) (golden-ratio sequence), h = 1.
    (0..PAIRS)
        .map(|i| (i as f64 * 0.618_033_988_749_894_9).fract() * k.radius())
        .collect()
}

fn evaluate_all<K: Kernel>(k: K, rs: &[f64]) -> f64 {
    let mut sum = 0.0;
    for &r in rs {
        let v = k.evaluate(r, 1.0);
        sum += v.w + v.dw_dr + v.dw_dh;
    }
    sum
}

fn kernels(c: &mut Criterion) {
    let mut group = c.benchmark_group("kernel_evaluate");
    group.throughput(Throughput::Elements(PAIRS as u64));
    for choice in KernelChoice::ALL {
        with_kernel!(choice, |k| {
            let rs = separations(k);
            group.bench_with_input(BenchmarkId::from_parameter(choice.name()), &rs, |b, rs| {
                b.iter(|| evaluate_all(k, black_box(rs)))
            });
        });
    }
    group.finish();
}

criterion_group!(benches, kernels);
criterion_main!(benches);
