//! Prints what `check` and a compile of the base model report for a file (reproducing a finding
//! without the CLI): `cargo run --release --example check_file -- MODEL.json [--run]`; with
//! `--run`, also the first transient (wall time, steps, how it ended).

fn main() {
    let path = std::env::args().nth(1).expect("a model file");
    let run = std::env::args().any(|a| a == "--run");
    let text = String::from_utf8_lossy(&std::fs::read(&path).expect("readable")).into_owned();
    let out = bondsim_fuzz::on_big_stack((text, run), |(t, run)| {
        let c = bondsim::check_source(&t);
        let p = bondsim::compile_source(&t, None, &[]);
        let mut s = format!(
            "check:\n{}\ncompile: {}\n{}",
            c.report.render("model.json", &t),
            if p.prepared.is_some() { "ok" } else { "failed" },
            p.report.render("model.json", &t)
        );
        if let (true, Some(p)) = (run, &p.prepared) {
            use bondsim::analysis::transient;
            if let Some(a) = p.model.analyses.iter().find(|a| a.kind == "transient") {
                let set = transient::Settings::of(a);
                let started = std::time::Instant::now();
                let r = transient::run_analysis(p, a, &set, true, &mut |_| {});
                s += &format!("\nrun: {:.2} s wall, ", started.elapsed().as_secs_f64());
                match r {
                    Ok(o) => {
                        s += &format!(
                            "{:?}; events {}, mode switches {}, failure {:?}",
                            o.stats,
                            o.events.len(),
                            o.mode_switches,
                            o.failure.map(|f| f.to_string())
                        )
                    }
                    Err(e) => s += &format!("not set up: {e}"),
                }
            }
        }
        s
    });
    println!("{out}");
}
