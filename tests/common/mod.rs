//! Helpers the integration tests share.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A scratch folder under the system's temporary folder, named after the test and this
/// process, made afresh (empty) when created; removed with everything in it when dropped,
/// unless the thread is panicking (a failing test), in which case it is kept and its path
/// printed on stderr so it can be looked into.
///
/// Whatever uses the folder (a server, a browser) must be dropped before it: declare the
/// `Scratch` first, as locals are dropped in the reverse order of their declaration.
pub struct Scratch {
    path: PathBuf,
}

impl Scratch {
    /// `bondsim-{name}-{pid}` in the temporary folder, empty. `name` must be unique among the
    /// tests of one test binary (they run on threads of one process).
    pub fn new(name: &str) -> Scratch {
        let path = std::env::temp_dir().join(format!("bondsim-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path)
            .unwrap_or_else(|e| panic!("cannot make {}: {e}", path.display()));
        Scratch { path }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn join(&self, p: impl AsRef<Path>) -> PathBuf {
        self.path.join(p)
    }
}

impl Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<OsStr> for Scratch {
    fn as_ref(&self) -> &OsStr {
        self.path.as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!(
                "kept the failing test's scratch folder {}",
                self.path.display()
            );
            return;
        }
        // A process just ended (a browser's helpers) may still be closing files in it: a few
        // tries before giving up, which is said and never fails the test.
        for attempt in 0..5 {
            match std::fs::remove_dir_all(&self.path) {
                Ok(()) => return,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => return,
                Err(e) if attempt == 4 => {
                    eprintln!("could not remove {}: {e}", self.path.display())
                }
                Err(_) => std::thread::sleep(std::time::Duration::from_millis(100)),
            }
        }
    }
}

/// One scratch file, `file` in a [`Scratch`] folder of its own (so that its name is this
/// process's and its folder goes with it): removed when dropped, kept on a panic.
pub struct ScratchFile {
    path: PathBuf,
    _dir: Scratch,
}

impl ScratchFile {
    /// `file` (not yet written) in the fresh folder `Scratch::new(name)`.
    pub fn new(name: &str, file: &str) -> ScratchFile {
        let dir = Scratch::new(name);
        ScratchFile {
            path: dir.join(file),
            _dir: dir,
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Deref for ScratchFile {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<Path> for ScratchFile {
    fn as_ref(&self) -> &Path {
        &self.path
    }
}

impl AsRef<OsStr> for ScratchFile {
    fn as_ref(&self) -> &OsStr {
        self.path.as_os_str()
    }
}

/// Runs the bondsim binary: (exit code, stdout, stderr).
pub fn bondsim(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Every shipped model, `models/` and `models/clipper/`, sorted.
pub fn model_files() -> Vec<String> {
    let mut out: Vec<String> = ["models", "models/clipper"]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|p| p.display().to_string())
        .collect();
    out.sort();
    out
}

/// Compiles a model text, failing the test with the rendered diagnostics on any error.
pub fn compile_text(source: &str) -> bondsim::analysis::Prepared {
    let c = bondsim::compile_source(source, None, &[]);
    assert!(
        !c.report.has_errors(),
        "{}",
        c.report.render("model", source)
    );
    c.prepared.unwrap()
}

/// Runs the model's first analysis (a transient) with `outputs`; a failure fails the test.
pub fn run_first(
    p: &bondsim::analysis::Prepared,
    outputs: &[&str],
) -> bondsim::analysis::transient::Outcome {
    use bondsim::analysis::transient::{self, Settings};
    let s = Settings::of(&p.model.analyses[0]);
    let outputs: Vec<String> = outputs.iter().map(|s| s.to_string()).collect();
    let o = transient::run(p, &s, &outputs, &[], &mut |_| {}).unwrap();
    assert!(o.failure.is_none(), "{:?}", o.failure);
    o
}

/// One output's samples.
pub fn column(o: &bondsim::analysis::transient::Outcome, name: &str) -> Vec<f64> {
    let c = o.columns.iter().position(|x| x == name).unwrap();
    o.rows.iter().map(|r| r[c]).collect()
}
