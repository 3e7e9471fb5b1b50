//! Structural snapshots: the DAE of every shipped model (and variant) as assembled and after
//! index reduction, as `bondsim equations --reduced` prints it. A change to the equations, the
//! aliases, the differentiated equations, the dummy derivatives or the states shows up here;
//! review it with `cargo insta review`.

#[test]
fn every_model_before_and_after_index_reduction() {
    insta::glob!("..", "models/**/*.json", |path| {
        // Library files hold definitions only: they are checked through the models importing them.
        if path.components().any(|c| c.as_os_str() == "lib") {
            return;
        }
        let source = std::fs::read_to_string(path).unwrap();
        let checked = bondsim::check_source(bondsim::ModelText {
            text: &source,
            dir: std::path::Path::new(&path).parent(),
            edits: None,
            read: None,
        });
        let variants: Vec<Option<String>> = std::iter::once(None)
            .chain(checked.variants.iter().map(|v| Some(v.clone())))
            .collect();
        let mut text = String::new();
        for v in variants {
            let c = bondsim::compile_source(
                bondsim::ModelText {
                    text: &source,
                    dir: std::path::Path::new(&path).parent(),
                    edits: None,
                    read: None,
                },
                v.as_deref(),
                &[],
            );
            let p = c.prepared.expect("shipped models compile");
            text.push_str(&format!(
                "===== variant: {} =====\n",
                v.as_deref().unwrap_or("(base)")
            ));
            text.push_str(&bondsim::output::equations::assembled(&p));
            text.push('\n');
            text.push_str(&bondsim::output::equations::reduced(&p));
            // The reduced system is square and every block determines as many unknowns as it has
            // equations.
            let r = &p.reduced;
            assert_eq!(r.equations.len(), r.y_vars.len());
            for (rows, cols) in &r.blocks {
                assert_eq!(rows.len(), cols.len());
            }
        }
        insta::assert_snapshot!(text);
    });
}
