//! The files bondsim writes: whole or not at all, and only where they were asked for.
//!
//! Contract: [`write_atomic`] and [`write_atomic_with`] write into a temporary file in the
//! target's folder (`.NAME.PID.N.tmp`), flush it to disk and rename it over the target. A crash,
//! a full disk or ^C leaves the previous file or the new one, never half of one; on an error the
//! temporary file is removed (a kill can leave it behind, under its own name). A symbolic link is
//! followed: the file it points to is replaced. A target that is not a regular file (`/dev/null`,
//! a FIFO, a terminal) or is under `/dev` or `/proc` (`/dev/stdout`) is written in place: there
//! is nothing to replace, and renaming over a device would destroy it. [`file_in`] names a file under `--out` after names
//! the model gave (an analysis, a measure) and refuses any that is not a plain name
//! ([`crate::validate::valid_file_name`], which validation also checks), so that no file is
//! written outside that folder.

use std::fs::OpenOptions;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Writes `bytes` to `path` atomically (see the module's contract).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes an SVG atomically, and with `--png` (`png::also_write_png`) the same picture as PNG
/// beside it (`x.svg` -> `x.png`).
pub fn write_svg(path: &Path, svg: &str) -> Result<(), String> {
    write_atomic(path, svg.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    if super::png::png_asked() && path.extension().is_some_and(|e| e == "svg") {
        let png_path = path.with_extension("png");
        let png = super::png::render(svg, 1.0)
            .map_err(|e| format!("cannot draw {}: {e}", png_path.display()))?;
        write_atomic(&png_path, &png)
            .map_err(|e| format!("cannot write {}: {e}", png_path.display()))?;
    }
    Ok(())
}

/// Writes what `fill` writes to `path` atomically: for files too large to hold as one string.
pub fn write_atomic_with(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    match replaced_file(path) {
        Some(target) => replace(&target, fill),
        None => {
            let file = OpenOptions::new()
                .write(true)
                .create(true)
                .truncate(true)
                .open(path)?;
            let mut w = BufWriter::new(file);
            fill(&mut w)?;
            w.flush()
        }
    }
}

/// The regular file that writing `path` replaces (a link's target), or None when `path` is to
/// be written in place: a device, a FIFO, anything under `/dev` or `/proc` (`/dev/stdout` is a
/// link to whatever standard output is, a file too: replacing that file would cut the shell's
/// redirection off from it), or a link to nothing yet (opening it creates what it names).
fn replaced_file(path: &Path) -> Option<PathBuf> {
    if path.starts_with("/dev") || path.starts_with("/proc") {
        return None;
    }
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
        return None;
    }
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => std::fs::canonicalize(path).ok(),
        _ => Some(path.to_path_buf()),
    }
}

/// Fills a temporary file next to `target` and renames it over `target`.
fn replace(target: &Path, fill: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> io::Result<()> {
    let name = target
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path names no file"))?;
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    // Unique within the process (a sweep writes many files), and across processes by the pid.
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let tmp = dir.join(format!(
        ".{}.{}.{}.tmp",
        name.to_string_lossy(),
        std::process::id(),
        COUNT.fetch_add(1, Ordering::Relaxed)
    ));
    let file = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
    let written = (|| {
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        // A file replaced keeps its permissions.
        if let Ok(m) = std::fs::metadata(target) {
            file.set_permissions(m.permissions())?;
        }
        file.sync_all()?;
        std::fs::rename(&tmp, target)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// `dir/PART_PART.ext`, when every part is a plain name; an error naming the part otherwise.
pub fn file_in(dir: &Path, parts: &[&str], ext: &str) -> Result<PathBuf, String> {
    for p in parts {
        if !crate::validate::valid_file_name(p) {
            return Err(format!(
                "will not write a file named after `{}` in {}: file names use letters, digits, `_` and `-`",
                crate::diagnostics::escape_controls(p),
                dir.display()
            ));
        }
    }
    Ok(dir.join(format!("{}.{ext}", parts.join("_"))))
}

/// Creates the `--out` folder; an error when the path exists and is not a folder.
pub fn ensure_dir(dir: &Path) -> Result<(), String> {
    if dir.exists() && !dir.is_dir() {
        return Err(format!(
            "--out must be a directory, and {} is not one",
            dir.display()
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("bondsim-files-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_failed_write_keeps_the_previous_file_and_leaves_no_temporary() {
        let d = scratch("keep");
        let f = d.join("out.csv");
        write_atomic(&f, b"good\n").unwrap();
        let e = write_atomic_with(&f, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("interrupted"))
        });
        assert!(e.is_err());
        assert_eq!(std::fs::read_to_string(&f).unwrap(), "good\n");
        let names: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("out.csv")]);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[cfg(unix)]
    #[test]
    fn devices_are_written_in_place_and_links_followed() {
        write_atomic(Path::new("/dev/null"), b"x").unwrap();
        // Standard output, whatever it is (the test's log file, say), is not replaced.
        assert_eq!(replaced_file(Path::new("/dev/stdout")), None);
        assert_eq!(replaced_file(Path::new("/proc/self/fd/1")), None);
        let d = scratch("link");
        let real = d.join("real.svg");
        write_atomic(&real, b"old").unwrap();
        let link = d.join("link.svg");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(&real).unwrap(), "new");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn file_names_from_the_model_stay_in_the_folder() {
        let d = Path::new("out");
        assert_eq!(
            file_in(d, &["sweep_Tc", "P"], "svg").unwrap(),
            d.join("sweep_Tc_P.svg")
        );
        for bad in [
            "../../x",
            "/etc/passwd",
            "",
            "a/b",
            ".hidden",
            "-rf",
            "a\u{1b}b",
        ] {
            assert!(file_in(d, &["ok", bad], "csv").is_err(), "{bad:?}");
        }
        assert!(ensure_dir(Path::new("/dev/null"))
            .unwrap_err()
            .contains("must be a directory"));
    }
}
