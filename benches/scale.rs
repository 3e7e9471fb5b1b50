//! Issue 6's scaling figures under criterion: compiling (read, validate, network, equations,
//! index reduction) and compiling plus solving the generated chain and ladder at N = 10^2,
//! 10^3, 10^4. `scripts/scaling.sh` prints the per-stage table up to 10^5 and the peak memory;
//! `scripts/vs_ngspice.py` the comparison with ngspice. Results: benches/README.md.

use bondsim::analysis::transient::{self, Settings};
// The allocator the bondsim binary uses (src/main.rs), so the figures are the command's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use std::time::Duration;

fn generated(kind: &str, n: usize) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args(["generate", kind, "--n", &n.to_string()])
        .output()
        .expect("the bondsim binary runs");
    String::from_utf8(out.stdout).expect("a model is text")
}

fn bench(c: &mut Criterion) {
    for kind in ["chain", "ladder"] {
        let mut g = c.benchmark_group(format!("{kind}: compile"));
        g.sample_size(10).measurement_time(Duration::from_secs(5));
        for n in [100usize, 1000, 10000] {
            let source = generated(kind, n);
            g.bench_with_input(BenchmarkId::from_parameter(n), &source, |b, s| {
                b.iter(|| bondsim::compile_source(s, None, &[]).prepared.is_some())
            });
        }
        g.finish();
        let mut g = c.benchmark_group(format!("{kind}: compile and solve 0.2 s"));
        g.sample_size(10).measurement_time(Duration::from_secs(10));
        for n in [100usize, 1000, 10000] {
            let source = generated(kind, n);
            g.bench_with_input(BenchmarkId::from_parameter(n), &source, |b, s| {
                b.iter(|| {
                    let p = bondsim::compile_source(s, None, &[])
                        .prepared
                        .expect("compiles");
                    let a = p.model.analyses[0].clone();
                    let settings = Settings::of(&a);
                    let o = transient::run_analysis(&p, &a, &settings, false, &mut |_| {})
                        .expect("runs");
                    assert!(o.failure.is_none());
                    o.stats.steps
                })
            });
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
