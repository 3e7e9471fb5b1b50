//! The folder's files: its models listed and read, any file under `/files/`, and saves (written
//! atomically, the previous text kept as `F.bak`).
//!
//! Contract: every path goes through [`inside`] first: plain names under the folder, none of
//! them `..`, no link out of it (403 for any other).

use super::{clip, path_decode, Answer, Refusal, Reply, State};
use serde_json::json;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A path inside the folder, from a relative path as the page names it: plain names separated
/// by `/`, none of them `..` or `.`. `Err(403)` for any other; the file need not exist.
fn inside(state: &State, relative: &str) -> Result<PathBuf, Refusal> {
    let forbidden = || {
        Refusal(
            403,
            format!(
                "`{}` is not a path inside the workbench's folder",
                clip(relative)
            ),
        )
    };
    if relative.is_empty() {
        return Err(forbidden());
    }
    let mut path = state.folder.clone();
    for part in relative.split('/') {
        if part.is_empty()
            || part == "."
            || part == ".."
            || part.contains('\\')
            || part.contains('\0')
            || part.chars().any(char::is_control)
        {
            return Err(forbidden());
        }
        path.push(part);
    }
    // A link inside the folder that leads out of it is refused like `..`.
    if let Ok(real) = std::fs::canonicalize(&path) {
        if !real.starts_with(&state.folder) {
            return Err(forbidden());
        }
    } else if let Some(parent) = path.parent() {
        if let Ok(real) = std::fs::canonicalize(parent) {
            if !real.starts_with(&state.folder) {
                return Err(forbidden());
            }
        }
    }
    Ok(path)
}

pub(super) fn serve_file(state: &State, encoded: &str) -> Answer {
    let relative = path_decode(encoded);
    let path = inside(state, &relative)?;
    let meta = std::fs::metadata(&path)
        .map_err(|_| Refusal(404, format!("no file `{}` in the folder", clip(&relative))))?;
    if !meta.is_file() {
        return Err(Refusal(404, format!("`{}` is not a file", clip(&relative))));
    }
    let bytes = std::fs::read(&path)
        .map_err(|e| Refusal(404, format!("cannot read `{}`: {e}", clip(&relative))))?;
    let kind = match path.extension().and_then(|e| e.to_str()) {
        Some("json") => "application/json; charset=utf-8",
        Some("svg") => "image/svg+xml",
        Some("png") => "image/png",
        Some("csv") => "text/csv; charset=utf-8",
        Some("md" | "txt") => "text/plain; charset=utf-8",
        _ => "application/octet-stream",
    };
    Ok(Reply::Bytes(kind, bytes))
}

/// The folder's models: its `.json` files and those of its subfolders, one level down.
pub(super) fn list_models(state: &State) -> Answer {
    let mut files = Vec::new();
    let look = |dir: &Path, prefix: &str, files: &mut Vec<String>| -> Vec<String> {
        let mut subdirs = Vec::new();
        let Ok(entries) = std::fs::read_dir(dir) else {
            return subdirs;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue;
            }
            let Ok(meta) = std::fs::metadata(e.path()) else {
                continue;
            };
            if meta.is_dir() {
                subdirs.push(name);
            } else if name.ends_with(".json") && inside(state, &format!("{prefix}{name}")).is_ok() {
                files.push(format!("{prefix}{name}"));
            }
        }
        subdirs
    };
    let subdirs = look(&state.folder, "", &mut files);
    for d in subdirs {
        if inside(state, &d).is_ok() {
            look(&state.folder.join(&d), &format!("{d}/"), &mut files);
        }
    }
    files.sort();
    let open = state
        .open
        .clone()
        .or_else(|| files.iter().find(|f| !f.contains('/')).cloned())
        .or_else(|| files.first().cloned());
    Ok(Reply::Json(
        200,
        json!({ "folder": state.folder.display().to_string(), "files": files, "open": open }),
    ))
}

pub(super) fn open_model(state: &State, query: &BTreeMap<String, String>) -> Answer {
    let file = query
        .get("file")
        .ok_or_else(|| Refusal(400, "which model? `/api/model?file=NAME.json`".into()))?;
    let path = inside(state, file)?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| Refusal(404, format!("cannot read `{}`: {e}", clip(file))))?;
    Ok(Reply::Json(200, json!({ "file": file, "text": text })))
}

/// The folder a model's imports are found in: its file's folder inside the served one.
pub(super) fn model_dir(
    state: &State,
    query: &BTreeMap<String, String>,
) -> Result<PathBuf, Refusal> {
    match query.get("file") {
        Some(f) => Ok(inside(state, f)?
            .parent()
            .map_or_else(|| state.folder.clone(), Path::to_path_buf)),
        None => Ok(state.folder.clone()),
    }
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SaveRequest {
    file: String,
    text: String,
}

pub(super) fn save(state: &State, body: &str) -> Answer {
    let req: SaveRequest = serde_json::from_str(body).map_err(|e| {
        Refusal(
            400,
            format!("a save is `{{\"file\": NAME, \"text\": TEXT}}`: {e}"),
        )
    })?;
    if !req.file.ends_with(".json") {
        return Err(Refusal(
            403,
            format!(
                "the workbench saves models only (`.json`), not `{}`",
                clip(&req.file)
            ),
        ));
    }
    let path = inside(state, &req.file)?;
    if std::fs::symlink_metadata(&path).is_ok_and(|m| !m.is_file()) {
        return Err(Refusal(
            403,
            format!("`{}` is not a regular file", clip(&req.file)),
        ));
    }
    let backup = format!("{}.bak", req.file);
    if let Ok(previous) = std::fs::read(&path) {
        crate::output::files::write_atomic(
            &path.with_file_name(format!(
                "{}.bak",
                path.file_name()
                    .map(|n| n.to_string_lossy())
                    .unwrap_or_default()
            )),
            &previous,
        )
        .map_err(|e| Refusal(500, format!("cannot write the backup `{backup}`: {e}")))?;
    }
    crate::output::files::write_atomic(&path, req.text.as_bytes())
        .map_err(|e| Refusal(500, format!("cannot write `{}`: {e}", req.file)))?;
    Ok(Reply::Json(
        200,
        json!({ "file": req.file, "backup": backup, "bytes": req.text.len() }),
    ))
}
