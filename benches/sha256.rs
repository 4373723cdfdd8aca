//! SHA-256 of an input file (the result's provenance): the SHA-NI engine
//! against the portable scalar one, in MB/s, on the sizes of the two sweep
//! cases' measurement files (docs/benchmarks.md "Sweep path, session 5").

use axcal::io::sha256::{sha256_with, Engine};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sha256");
    g.sample_size(30).measurement_time(Duration::from_secs(2)).warm_up_time(Duration::from_millis(300));
    // Text-like bytes (the content does not change the work per block).
    let data: Vec<u8> = (0..404_187u32).map(|i| b"0123456789.,-\n"[(i.wrapping_mul(2654435761) >> 28) as usize % 14]).collect();
    for (name, n) in [("a_40k", 40_524), ("b_404k", data.len())] {
        g.throughput(Throughput::Bytes(n as u64));
        for engine in [Engine::Scalar, Engine::ShaNi] {
            if !engine.available() {
                eprintln!("{engine:?} not available on this CPU: skipped");
                continue;
            }
            g.bench_function(BenchmarkId::new(format!("{engine:?}"), name), |b| b.iter(|| sha256_with(engine, black_box(&data[..n]))));
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
