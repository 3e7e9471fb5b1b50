//! The clipper's 0.6 s run at 5.2 V (issue 3's performance figure), and the compile stages.
//! Results go to benches/README.md with the machine and the date.

use bondsim::analysis::transient::{self, Settings};
// The allocator the bondsim binary uses (src/main.rs), so the figures are the command's.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use criterion::{criterion_group, criterion_main, Criterion};

fn prepared(path: &str) -> bondsim::analysis::Prepared {
    let source = std::fs::read_to_string(path).expect("run from the crate root");
    bondsim::compile_source(&source, None, &[])
        .prepared
        .expect("the model compiles")
}

fn bench(c: &mut Criterion) {
    let source = std::fs::read_to_string("models/clipper.json").unwrap();
    c.bench_function(
        "compile clipper (read, validate, network, equations, reduce)",
        |b| {
            b.iter(|| {
                bondsim::compile_source(&source, None, &[])
                    .prepared
                    .is_some()
            })
        },
    );
    let p = prepared("models/clipper.json");
    let outputs: Vec<String> = p.model.analyses[0]
        .outputs
        .iter()
        .map(|o| o.0.clone())
        .collect();
    let mut g = c.benchmark_group("clipper 0.6 s");
    g.sample_size(20);
    for (label, rtol, all, step) in [
        (
            "default (rtol 1e-6, states), 6001 samples",
            1e-6,
            false,
            1e-4,
        ),
        ("default, 61 samples", 1e-6, false, 1e-2),
        ("rtol 1e-8, states, 6001 samples", 1e-8, false, 1e-4),
        ("rtol 1e-6, error_test all, 6001 samples", 1e-6, true, 1e-4),
    ] {
        let mut s = Settings::of(&p.model.analyses[0]);
        s.rtol = rtol;
        s.atol = rtol * 1e-3;
        s.error_test_all = all;
        s.step = step;
        let o = transient::run(&p, &s, &outputs, &[], &mut |_| {}).unwrap();
        eprintln!("{label}: {:?}", o.stats);
        g.bench_function(label, |b| {
            b.iter(|| {
                transient::run(&p, &s, &outputs, &[], &mut |_| {})
                    .unwrap()
                    .stats
                    .steps
            })
        });
    }
    g.finish();

    // Issue 4: one `steady` run of models/clipper/ch5.json, the headline target, the study.
    let ch5 = std::fs::read_to_string("models/clipper/ch5.json").unwrap();
    let p5 = bondsim::compile_source(&ch5, None, &[]).prepared.unwrap();
    let steady = p5
        .model
        .analyses
        .iter()
        .find(|a| a.name == "steady")
        .unwrap()
        .clone();
    let s5 = Settings::of(&steady);
    let o = transient::run_analysis(&p5, &steady, &s5, false, &mut |_| {}).unwrap();
    eprintln!(
        "ch5 steady: P = {:?} W, settle {:?}, {:?}",
        o.measure("P"),
        o.settle,
        o.stats
    );
    let mut g = c.benchmark_group("ch5");
    g.sample_size(20);
    g.bench_function("steady run from rest (periodic stop, rtol 1e-8)", |b| {
        b.iter(|| {
            transient::run_analysis(&p5, &steady, &s5, false, &mut |_| {})
                .unwrap()
                .stats
                .steps
        })
    });
    let at_f = p5
        .model
        .analyses
        .iter()
        .find(|a| a.name == "at_f")
        .unwrap()
        .target
        .clone()
        .unwrap();
    g.bench_function("at_f: both variants at 100 Hz (sequential)", |b| {
        b.iter(|| {
            at_f.variants
                .iter()
                .map(|v| bondsim::analysis::study::run_target(&ch5, &[], &at_f, v.as_deref()).value)
                .sum::<f64>()
        })
    });
    g.sample_size(10);
    let sweeps: Vec<_> = [
        "sweep_frequency",
        "sweep_resonance",
        "sweep_mu_x",
        "sweep_mu_y",
        "sweep_Tc",
    ]
    .iter()
    .map(|n| {
        p5.model
            .analyses
            .iter()
            .find(|a| a.name == *n)
            .unwrap()
            .sweep
            .clone()
            .unwrap()
    })
    .collect();
    let inner = p5
        .model
        .analyses
        .iter()
        .find(|a| a.name == "at_f")
        .unwrap()
        .clone();
    g.bench_function(
        "section 5.3: five sweeps, both variants, 104 points (all cores)",
        |b| {
            b.iter(|| {
                sweeps
                    .iter()
                    .map(|sw| {
                        bondsim::analysis::study::run_sweep(&ch5, &[], sw, &inner, &|| {}).len()
                    })
                    .sum::<usize>()
            })
        },
    );
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
