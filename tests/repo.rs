//! The project's own files as a new user meets them: every relative path the docs point to
//! exists, and `make`'s dependency step leaves a machine that has the packages alone.

mod common;
use std::path::{Path, PathBuf};
use std::process::Command;

/// `scripts/deps.sh` as `make` runs it, on this machine (which built bondsim, so it has cmake
/// and libclang): with `sudo`, `apt-get` and `apt-cache` replaced by recorders that fail, it
/// must exit 0 without calling any of them and print nothing.
#[test]
fn deps_script_installs_nothing_when_the_packages_are_present() {
    let shims = common::Scratch::new("deps-shims");
    let calls = shims.join("calls");
    std::fs::write(&calls, "").unwrap();
    for tool in ["sudo", "apt-get", "apt-cache"] {
        let shim = shims.join(tool);
        std::fs::write(
            &shim,
            format!(
                "#!/bin/sh\necho \"{tool} $*\" >> '{}'\nexit 1\n",
                calls.display()
            ),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&shim, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let path = format!(
        "{}:{}",
        shims.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let out = Command::new("scripts/deps.sh")
        .env("PATH", path)
        .env_remove("LIBCLANG_PATH")
        .output()
        .unwrap();
    let recorded = std::fs::read_to_string(&calls).unwrap();
    drop(shims);
    assert!(
        out.status.success() && recorded.is_empty() && out.stdout.is_empty(),
        "exit {:?}, called: {recorded:?}\nstdout: {}\nstderr: {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every relative path that README.md, ARCHITECTURE.md, docs/*.md and benches/*.md name (a
/// word with a `/` that ends in a file extension, or a folder of two or more parts ending in
/// `/`) exists inside the project. A path may be relative to the page's own folder, to the
/// project, to `src/` (the code map names modules so) or to `models/` (a model's imports).
/// Placeholders (`<target>`, `*`) and what the build or the fuzzer writes are not checked.
#[test]
fn every_path_the_docs_name_exists_in_the_project() {
    let root = std::fs::canonicalize(".").unwrap();
    let mut pages = vec![PathBuf::from("README.md"), PathBuf::from("ARCHITECTURE.md")];
    for dir in ["docs", "benches"] {
        let mut md: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "md"))
            .collect();
        md.sort();
        pages.extend(md);
    }
    let extensions = [
        ".json", ".md", ".rs", ".sh", ".py", ".svg", ".csv", ".txt", ".toml", ".png", ".snap",
    ];
    let generated = ["fuzz/corpus", "fuzz/artifacts", "target/"];
    let mut checked = 0;
    let mut dead = Vec::new();
    for page in &pages {
        let text = std::fs::read_to_string(page).unwrap();
        let bases = [
            page.parent().unwrap_or(Path::new("")).to_path_buf(),
            PathBuf::new(),
            PathBuf::from("src"),
            PathBuf::from("models"),
        ];
        let words = text.split(|c: char| {
            !(c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '/' | '-' | '<' | '>' | '*'))
        });
        for word in words {
            let word = word.trim_end_matches('.');
            let folder = word.ends_with('/') && word[..word.len() - 1].contains('/');
            if !word.contains('/')
                || word.starts_with("//")
                || word.contains(['<', '*'])
                || !(folder || extensions.iter().any(|x| word.ends_with(x)))
                || generated.iter().any(|g| word.starts_with(g))
            {
                continue;
            }
            checked += 1;
            let inside = bases
                .iter()
                .any(|b| std::fs::canonicalize(b.join(word)).is_ok_and(|p| p.starts_with(&root)));
            if !inside {
                dead.push(format!("{}: {word}", page.display()));
            }
        }
    }
    assert!(
        checked > 100,
        "only {checked} paths found: the scan is broken"
    );
    assert!(
        dead.is_empty(),
        "paths that are not in the project:\n{}",
        dead.join("\n")
    );
}
