//! Golden diagnostics: one bad model per kind of mistake in `tests/bad/`, named by the code it
//! must produce (`E110-unknown-parameter.json`). Each test asserts the code, then snapshots the
//! full rendered message (review changes with `cargo insta review`).

use std::path::Path;

fn render(path: &Path) -> (bondsim::Checked, String) {
    let source = std::fs::read_to_string(path).unwrap_or_default();
    let outcome = bondsim::check_source(&source);
    let name = format!("tests/bad/{}", path.file_name().unwrap().to_string_lossy());
    let text = outcome.report.render(&name, &source);
    (outcome, text)
}

#[test]
fn every_bad_model_reports_its_own_code_first() {
    let mut codes = Vec::new();
    insta::glob!("bad/*.json", |path| {
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let (outcome, text) = render(path);
        if let Some(code) = stem
            .split('-')
            .next()
            .filter(|c| c.len() == 4 && c[1..].chars().all(|d| d.is_ascii_digit()))
        {
            let first = outcome
                .report
                .items
                .first()
                .unwrap_or_else(|| panic!("{stem}: no diagnostic"));
            assert_eq!(
                first.code.id(),
                code,
                "{stem}: the first diagnostic is\n{text}"
            );
            let expect_error = code.starts_with('E');
            assert_eq!(outcome.report.has_errors(), expect_error, "{stem}:\n{text}");
            codes.push(code.to_string());
        }
        insta::assert_snapshot!(text);
    });
    codes.sort();
    codes.dedup();
    assert!(
        codes.len() >= 20,
        "only {} distinct kinds of mistake are covered",
        codes.len()
    );
}

#[test]
fn all_mistakes_in_a_file_are_collected() {
    let (outcome, text) = render(Path::new("tests/bad/many-mistakes.json"));
    let ids: Vec<&str> = outcome.report.items.iter().map(|d| d.code.id()).collect();
    for code in ["E102", "E108", "E107", "E110", "E203"] {
        assert!(ids.contains(&code), "{code} missing from\n{text}");
    }
}

#[test]
fn every_location_names_line_and_column_inside_the_file() {
    insta::glob!("bad/*.json", |path| {
        let source = std::fs::read_to_string(path).unwrap_or_default();
        let outcome = bondsim::check_source(&source);
        for d in &outcome.report.items {
            let loc = d
                .location
                .as_ref()
                .unwrap_or_else(|| panic!("{}: `{}` has no location", path.display(), d.message));
            assert!(
                loc.span.start <= source.len(),
                "{}: span past the end",
                path.display()
            );
        }
    });
}

/// The same mistakes made inside definitions and their instances (`tests/bad/definitions/`):
/// each reports its own code first, at a place in the file, naming the definition or the
/// instance, and its rendered message is a snapshot.
#[test]
fn every_bad_definition_reports_its_own_code_first() {
    let mut codes = Vec::new();
    insta::glob!("bad/definitions/*.json", |path| {
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let source = std::fs::read_to_string(path).unwrap();
        let outcome = bondsim::check_source(bondsim::ModelText {
            text: &source,
            dir: path.parent(),
            edits: None,
            read: None,
        });
        let name = format!(
            "tests/bad/definitions/{}",
            path.file_name().unwrap().to_string_lossy()
        );
        let text = outcome.report.render(&name, &source);
        let code = stem.split('-').next().unwrap().to_string();
        let first = outcome
            .report
            .items
            .first()
            .unwrap_or_else(|| panic!("{stem}: no diagnostic"));
        assert_eq!(
            first.code.id(),
            code,
            "{stem}: the first diagnostic is\n{text}"
        );
        assert!(first.location.is_some(), "{stem}: no location\n{text}");
        codes.push(code);
        insta::assert_snapshot!(text);
    });
    codes.sort();
    codes.dedup();
    // Every kind of mistake a definition or its instance can make, and the definitions' own.
    for code in [
        "E101", "E102", "E103", "E106", "E107", "E108", "E109", "E110", "E111", "E202", "E203",
        "E204", "E205", "E301", "E302", "E304", "E501", "E601", "E602", "E603", "E604",
    ] {
        assert!(
            codes.contains(&code.to_string()),
            "no definition case for {code}"
        );
    }
}
