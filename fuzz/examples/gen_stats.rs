//! How many generated models check and compile: `cargo run --release --example gen_stats [N]`
//! (from fuzz/, with the same inputs every run: a fixed xorshift stream of random byte strings).
//! Prints the fractions and the most frequent error codes of the models that do not compile.
//! `gen_stats DIR` takes the inputs from the files of DIR instead (a fuzzing corpus); with
//! `PRINT=1` it only prints each generated model.

use arbitrary::{Arbitrary, Unstructured};
use bondsim_fuzz::gen::GenModel;
use std::collections::BTreeMap;

fn main() {
    let arg = std::env::args().nth(1);
    let files: Option<Vec<Vec<u8>>> = arg
        .as_deref()
        .filter(|a| std::path::Path::new(a).is_dir())
        .map(|d| {
            let mut paths: Vec<_> = std::fs::read_dir(d)
                .expect("a directory")
                .map(|e| e.expect("an entry").path())
                .collect();
            paths.sort();
            paths
                .iter()
                .map(|p| std::fs::read(p).expect("readable"))
                .collect()
        });
    let n: usize = match &files {
        Some(f) => f.len(),
        None => arg.and_then(|s| s.parse().ok()).unwrap_or(2000),
    };
    let show = std::env::var_os("SHOW").is_some();
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let (mut checked, mut compiled, mut simulated, mut sim_ok) = (0, 0, 0, 0);
    let mut codes: BTreeMap<&'static str, usize> = BTreeMap::new();
    let started = std::time::Instant::now();
    for i in 0..n {
        let bytes: Vec<u8> = match &files {
            Some(f) => f[i].clone(),
            None => {
                let len = 64 + (next() % 2048) as usize;
                (0..len).map(|_| next() as u8).collect()
            }
        };
        let Ok(m) = GenModel::arbitrary(&mut Unstructured::new(&bytes)) else {
            continue;
        };
        if std::env::var_os("PRINT").is_some() {
            // The model as generated, before it is compiled (for an input that hangs).
            println!("--- model {i}\n{m:?}");
            continue;
        }
        let o = bondsim_fuzz::on_big_stack(m.clone(), |m| bondsim_fuzz::compile_generated(&m));
        checked += o.checked as usize;
        compiled += o.compiled as usize;
        if let Some(ok) = o.simulated {
            simulated += 1;
            sim_ok += ok as usize;
        }
        let mut seen: Vec<_> = o.errors.clone();
        seen.sort();
        seen.dedup();
        for c in seen {
            *codes.entry(c).or_default() += 1;
        }
        if show && !o.compiled {
            let r = bondsim_fuzz::on_big_stack(m.json.clone(), |j| {
                bondsim::compile_source(&j, None, &[])
                    .report
                    .render("model.json", &j)
            });
            println!("--- model {i}: {:?}\n{}\n{r}", o.errors, m.json);
        }
    }
    let pct = |x: usize| 100.0 * x as f64 / n as f64;
    println!(
        "{n} models in {:.1} s: {checked} check clean ({:.1} %), {compiled} compile ({:.1} %), \
         {simulated} simulated ({sim_ok} to the end)",
        started.elapsed().as_secs_f64(),
        pct(checked),
        pct(compiled)
    );
    let mut by: Vec<_> = codes.into_iter().collect();
    by.sort_by(|a, b| b.1.cmp(&a.1));
    for (c, k) in by {
        println!("  {c}: in {k} models ({:.1} %)", pct(k));
    }
}
