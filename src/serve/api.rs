//! The workbench's HTTP API: every answer comes from the library's own functions
//! ([`crate::check_source`], [`crate::compile_source`], [`crate::output::draw`],
//! [`crate::output::equations`], [`crate::analysis::transient`], [`crate::analysis::audit`]), so
//! that the page shows what the command line prints.
//!
//! - `GET /api/files`: the models (`.json` files) of the folder; `GET /api/model?file=F`: one's text.
//! - `POST /api/check[?file=F]`, body the model's text: `bondsim check --json`'s answer, and an
//!   `outline` (analyses, variants, parameters with their units) when the base model is valid.
//! - `POST /api/draw?view=circuit|impedance|bondgraph|mechanical[&variant=V][&grouped=1]`: the
//!   SVG (`grouped`: every element in a group naming its component, for the animation; 422 with
//!   the diagnostics when the model does not compile).
//! - `POST /api/equations[?reduced=1][&variant=V]`: `bondsim equations [--reduced]`'s text.
//! - `GET /api/schema`: `bondsim schema`.
//! - `POST /api/run`, body `{text, file?, analysis, variants?, set?}`: starts a run, answers
//!   `{id}`; `GET /api/run/ID/events`: its progress as server-sent events (`progress`, then
//!   `done`); `GET /api/run/ID`: its result; `POST /api/run/ID/cancel`.
//! - `POST /api/save`, body `{file, text}`: the model written atomically, the previous text kept
//!   as `F.bak`.
//! - `GET /files/PATH`: a file of the folder.
//!
//! Errors are JSON `{error}` with the status that says what went wrong.

use super::{assets, MAX_BODY};
use crate::analysis::transient::{self, Outcome, Settings};
use crate::analysis::Prepared;
use crate::output::draw::View;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// Runs going on at once; more are refused (503) until one ends.
pub const MAX_RUNS: usize = 4;

/// Finished runs whose results are kept for the page to fetch.
const KEPT_RUNS: usize = 32;

/// A model with more components than this is not drawn (as `bondsim draw`), nor animated.
const MAX_DRAWN: usize = 400;

pub struct State {
    folder: PathBuf,
    open: Option<String>,
    addr: SocketAddr,
    runs: Mutex<BTreeMap<u64, Arc<Run>>>,
    next_run: AtomicU64,
    running: AtomicUsize,
}

impl State {
    pub fn new(folder: PathBuf, open: Option<String>, addr: SocketAddr) -> State {
        State {
            folder,
            open,
            addr,
            runs: Mutex::new(BTreeMap::new()),
            next_run: AtomicU64::new(1),
            running: AtomicUsize::new(0),
        }
    }
}

/// A status and a message, answered as JSON `{error}`.
struct Refusal(u16, String);

type Answer = Result<Reply, Refusal>;

enum Reply {
    Json(u16, Value),
    Bytes(&'static str, Vec<u8>),
    Static(&'static str, &'static [u8]),
    /// The run's progress as server-sent events.
    Events(Arc<Run>),
}

/// Answers a request that came while [`super::MAX_REQUESTS`] others are handled.
pub fn refuse_busy(request: tiny_http::Request) {
    let _ = request.respond(json_response(
        503,
        &json!({ "error": "the workbench is busy with other requests; try again" }),
    ));
}

pub fn handle(state: &Arc<State>, mut request: tiny_http::Request) {
    let too_large = request.body_length().is_some_and(|n| n > MAX_BODY);
    let answer =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| route(state, &mut request)))
            .unwrap_or_else(|_| Err(Refusal(500, "the workbench failed on this request".into())));
    let response = match answer {
        Ok(Reply::Events(run)) => return run.stream(request),
        Ok(Reply::Json(status, v)) => json_response(status, &v),
        Ok(Reply::Bytes(kind, bytes)) => bytes_response(200, kind, bytes),
        Ok(Reply::Static(kind, bytes)) => bytes_response(200, kind, bytes.to_vec()),
        Err(Refusal(status, message)) => json_response(status, &json!({ "error": message })),
    };
    // A body left unread is not read now: the connection is closed instead.
    let response = if too_large {
        with_header(response, "Connection", "close")
    } else {
        response
    };
    let _ = request.respond(response);
}

/// The response with one more header (the names and values are the server's own, always valid).
fn with_header<R: Read>(
    response: tiny_http::Response<R>,
    name: &str,
    value: &str,
) -> tiny_http::Response<R> {
    match tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes()) {
        Ok(h) => response.with_header(h),
        Err(()) => response,
    }
}

fn json_response(status: u16, v: &Value) -> tiny_http::Response<std::io::Cursor<Vec<u8>>> {
    bytes_response(
        status,
        "application/json; charset=utf-8",
        serde_json::to_vec(v).unwrap_or_default(),
    )
}

fn bytes_response(
    status: u16,
    kind: &str,
    bytes: Vec<u8>,
) -> tiny_http::Response<std::io::Cursor<Vec<u8>>> {
    let r = tiny_http::Response::from_data(bytes).with_status_code(status);
    let r = with_header(r, "Content-Type", kind);
    let r = with_header(r, "Cache-Control", "no-store");
    with_header(r, "X-Content-Type-Options", "nosniff")
}

fn header_value<'a>(request: &'a tiny_http::Request, name: &'static str) -> Option<&'a str> {
    request
        .headers()
        .iter()
        .find(|h| h.field.equiv(name))
        .map(|h| h.value.as_str())
}

/// Whether the request is addressed to this server by a name of its own: the address listened
/// on, or `localhost` with its port. A server listening beyond loopback (`--host`) answers any.
fn host_allowed(state: &State, request: &tiny_http::Request) -> bool {
    if !state.addr.ip().is_loopback() {
        return true;
    }
    let port = state.addr.port();
    let Some(host) = header_value(request, "Host") else {
        return false;
    };
    host == state.addr.to_string()
        || host == format!("localhost:{port}")
        || (state.addr.ip().is_ipv4() && host == format!("127.0.0.1:{port}"))
}

fn origin_allowed(state: &State, request: &tiny_http::Request) -> bool {
    match header_value(request, "Origin") {
        None => true,
        Some(origin) => {
            let host = origin
                .strip_prefix("http://")
                .unwrap_or("")
                .trim_end_matches('/');
            !state.addr.ip().is_loopback()
                || host == state.addr.to_string()
                || host == format!("localhost:{}", state.addr.port())
        }
    }
}

fn route(state: &Arc<State>, request: &mut tiny_http::Request) -> Answer {
    if !host_allowed(state, request) {
        return Err(Refusal(
            403,
            "this request does not name the workbench's address in its Host header".into(),
        ));
    }
    let url = request.url().to_string();
    let (path, query) = url.split_once('?').unwrap_or((&url, ""));
    let query = parse_query(query);
    let method = request.method().clone();
    use tiny_http::Method::{Get, Post};
    if method == Post {
        let json_body = header_value(request, "Content-Type")
            .is_some_and(|c| c.trim_start().starts_with("application/json"));
        if !json_body || !origin_allowed(state, request) {
            return Err(Refusal(
                403,
                "the workbench takes POST requests from its own page only (Content-Type: application/json, no foreign Origin)".into(),
            ));
        }
    }
    if let (Get, Some((bytes, kind))) = (&method, assets::get(path)) {
        return Ok(Reply::Static(kind, bytes));
    }
    if let Some(rest) = path.strip_prefix("/files/") {
        return match method {
            Get => serve_file(state, rest),
            _ => Err(Refusal(405, "files are only read: GET".into())),
        };
    }
    if let Some(rest) = path.strip_prefix("/api/run/") {
        let (id, action) = rest.split_once('/').unwrap_or((rest, ""));
        let id: u64 = id
            .parse()
            .map_err(|_| Refusal(404, format!("no run `{id}`")))?;
        let run = state
            .runs
            .lock()
            .map_err(|_| Refusal(500, "the run table is broken".into()))?
            .get(&id)
            .cloned()
            .ok_or_else(|| {
                Refusal(
                    404,
                    format!("no run {id} (finished runs are kept for a while, then forgotten)"),
                )
            })?;
        return match (&method, action) {
            (Get, "") => Ok(Reply::Json(200, run.result_json())),
            (Get, "events") => Ok(Reply::Events(run)),
            (Post, "cancel") => {
                run.cancel.store(true, Ordering::SeqCst);
                Ok(Reply::Json(200, json!({ "id": id, "cancelled": true })))
            }
            _ => Err(Refusal(404, format!("no such request for run {id}"))),
        };
    }
    match (&method, path) {
        (Get, "/api/files") => list_models(state),
        (Get, "/api/model") => open_model(state, &query),
        (Get, "/api/schema") => Ok(Reply::Json(200, crate::schema::schema())),
        (Post, "/api/check") => {
            let text = body(request)?;
            check(state, &query, &text)
        }
        (Post, "/api/draw") => {
            let text = body(request)?;
            draw(state, &query, &text)
        }
        (Post, "/api/equations") => {
            let text = body(request)?;
            equations(state, &query, &text)
        }
        (Post, "/api/run") => {
            let text = body(request)?;
            start_run(state, &text)
        }
        (Post, "/api/save") => {
            let text = body(request)?;
            save(state, &text)
        }
        (_, p) if p.starts_with("/api/") || assets::get(p).is_some() => {
            Err(Refusal(405, format!("`{p}` does not take this method")))
        }
        (_, p) => Err(Refusal(404, format!("nothing at `{}`", clip(p)))),
    }
}

/// A path as quoted in a message: at most 200 characters.
fn clip(s: &str) -> String {
    let mut out: String = s.chars().take(200).collect();
    if out.len() < s.len() {
        out.push_str("...");
    }
    crate::diagnostics::escape_controls(&out).into_owned()
}

/// The request's body as text, at most [`MAX_BODY`] bytes.
fn body(request: &mut tiny_http::Request) -> Result<String, Refusal> {
    let refuse = || {
        Refusal(
            413,
            format!(
                "the request body is larger than the {} MiB the workbench takes; a model that large is checked and run with the command line",
                MAX_BODY >> 20
            ),
        )
    };
    if request.body_length().is_some_and(|n| n > MAX_BODY) {
        return Err(refuse());
    }
    let mut bytes = Vec::new();
    request
        .as_reader()
        .take(MAX_BODY as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Refusal(400, format!("cannot read the request body: {e}")))?;
    if bytes.len() > MAX_BODY {
        return Err(refuse());
    }
    String::from_utf8(bytes).map_err(|_| Refusal(400, "the request body is not UTF-8 text".into()))
}

fn parse_query(q: &str) -> BTreeMap<String, String> {
    q.split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            (percent_decode(k), percent_decode(v))
        })
        .collect()
}

/// `%XX` and `+` decoded (a query's value); bytes that are not UTF-8 replaced.
fn percent_decode(s: &str) -> String {
    decode(s, true)
}

/// `%XX` decoded, `+` kept (a path).
fn path_decode(s: &str) -> String {
    decode(s, false)
}

fn decode(s: &str, plus_is_space: bool) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'%' if i + 2 < b.len() => {
                let hex = |c: u8| (c as char).to_digit(16);
                match (hex(b[i + 1]), hex(b[i + 2])) {
                    (Some(h), Some(l)) => {
                        out.push((h * 16 + l) as u8);
                        i += 3;
                        continue;
                    }
                    _ => out.push(b'%'),
                }
            }
            b'+' if plus_is_space => out.push(b' '),
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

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

fn serve_file(state: &State, encoded: &str) -> Answer {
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
fn list_models(state: &State) -> Answer {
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

fn open_model(state: &State, query: &BTreeMap<String, String>) -> Answer {
    let file = query
        .get("file")
        .ok_or_else(|| Refusal(400, "which model? `/api/model?file=NAME.json`".into()))?;
    let path = inside(state, file)?;
    let text = std::fs::read_to_string(&path)
        .map_err(|e| Refusal(404, format!("cannot read `{}`: {e}", clip(file))))?;
    Ok(Reply::Json(200, json!({ "file": file, "text": text })))
}

/// The folder a model's imports are found in: its file's folder inside the served one.
fn model_dir(state: &State, query: &BTreeMap<String, String>) -> Result<PathBuf, Refusal> {
    match query.get("file") {
        Some(f) => Ok(inside(state, f)?
            .parent()
            .map_or_else(|| state.folder.clone(), Path::to_path_buf)),
        None => Ok(state.folder.clone()),
    }
}

fn check(state: &State, query: &BTreeMap<String, String>, text: &str) -> Answer {
    let dir = model_dir(state, query)?;
    let file = query.get("file").map_or("model.json", String::as_str);
    let checked = crate::check_source(crate::ModelText {
        text,
        dir: Some(&dir),
        edits: None,
    });
    let mut v = checked.report.to_json(file, text);
    if let (false, Some(base)) = (checked.report.has_errors(), &checked.base) {
        v["outline"] = outline(base);
    }
    Ok(Reply::Json(200, v))
}

/// What the page builds its pickers and sliders from: the analyses, the variants, the
/// top-level parameters with their values in SI units and the unit.
fn outline(m: &crate::validate::Checked) -> Value {
    let analyses: Vec<Value> = m
        .analyses
        .iter()
        .map(|a| {
            let kind = if a.target.is_some() {
                "target"
            } else if a.sweep.is_some() {
                "sweep"
            } else {
                "transient"
            };
            json!({
                "name": a.name, "kind": kind, "periodic": a.periodic.is_some(),
                "outputs": a.outputs.iter().map(|o| o.0.clone()).collect::<Vec<_>>(),
                "measures": a.measures.iter().map(|x| x.name.clone()).collect::<Vec<_>>(),
            })
        })
        .collect();
    let parameters: Vec<Value> = m
        .parameters
        .iter()
        .map(|p| {
            let unit = p.dim.known().filter(|d| !d.is_none()).map(|d| d.unit());
            // The unit the model writes the value in (`3 g`, `0.2 mN*m`): sliders show it.
            let written = crate::output::written_unit(&p.text)
                .map(|(unit, scale)| json!({ "unit": unit, "scale": scale }));
            json!({ "name": p.name, "value": p.value, "unit": unit, "text": p.text, "written": written })
        })
        .collect();
    json!({
        "name": m.name,
        "analyses": analyses,
        "variants": m.variants,
        "parameters": parameters,
        "components": m.components.len(),
    })
}

/// Compiles the body's model for a picture or the equations; 422 with the diagnostics when it
/// does not compile.
fn compile(state: &State, query: &BTreeMap<String, String>, text: &str) -> Result<Prepared, Reply> {
    let dir = match model_dir(state, query) {
        Ok(d) => d,
        Err(Refusal(s, m)) => return Err(Reply::Json(s, json!({ "error": m }))),
    };
    let variant = query.get("variant").map(String::as_str);
    let compiled = crate::compile_source(
        crate::ModelText {
            text,
            dir: Some(&dir),
            edits: None,
        },
        variant,
        &[],
    );
    let file = query.get("file").map_or("model.json", String::as_str);
    compiled.prepared.ok_or_else(|| {
        let mut v = compiled.report.to_json(file, text);
        v["error"] = "the model does not compile; see its diagnostics".into();
        Reply::Json(422, v)
    })
}

fn draw(state: &State, query: &BTreeMap<String, String>, text: &str) -> Answer {
    let view = match query.get("view").map(String::as_str) {
        None | Some("circuit") => View::Circuit,
        Some("impedance") => View::Impedance,
        Some("bondgraph") => View::BondGraph,
        Some("mechanical") => View::Mechanical,
        Some(v) => {
            return Err(Refusal(
                400,
                format!(
                    "no view `{}`: circuit, impedance, bondgraph or mechanical",
                    clip(v)
                ),
            ))
        }
    };
    let p = match compile(state, query, text) {
        Ok(p) => p,
        Err(r) => return Ok(r),
    };
    if p.model.components.len() > MAX_DRAWN {
        return Err(Refusal(
            422,
            format!(
                "`{}` has {} components; the workbench draws up to {MAX_DRAWN}",
                p.model.name,
                p.model.components.len()
            ),
        ));
    }
    let svg = if query.get("grouped").is_some_and(|g| g == "1") {
        crate::output::draw::draw_grouped(&p, view)
    } else {
        crate::output::draw::draw(&p, view)
    };
    Ok(Reply::Bytes("image/svg+xml", svg.into_bytes()))
}

fn equations(state: &State, query: &BTreeMap<String, String>, text: &str) -> Answer {
    let p = match compile(state, query, text) {
        Ok(p) => p,
        Err(r) => return Ok(r),
    };
    let mut out = crate::output::equations::assembled(&p);
    if query
        .get("reduced")
        .is_some_and(|r| r == "1" || r == "true")
    {
        out.push('\n');
        out.push_str(&crate::output::equations::reduced(&p));
    }
    Ok(Reply::Bytes("text/plain; charset=utf-8", out.into_bytes()))
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SaveRequest {
    file: String,
    text: String,
}

fn save(state: &State, body: &str) -> Answer {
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

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RunRequest {
    text: String,
    #[serde(default)]
    file: Option<String>,
    analysis: String,
    /// None or empty: the base model.
    #[serde(default)]
    variants: Vec<String>,
    /// Top-level parameters set as `--set` sets them, after each variant's own settings.
    #[serde(default)]
    set: BTreeMap<String, String>,
}

/// One run of one analysis over its variants.
pub struct Run {
    id: u64,
    cancel: Arc<AtomicBool>,
    progress: Mutex<Progress>,
    changed: Condvar,
}

#[derive(Default)]
struct Progress {
    /// Of the whole run, 0 to 1.
    fraction: f64,
    variant: Option<String>,
    result: Option<Value>,
}

impl Run {
    fn update(&self, f: impl FnOnce(&mut Progress)) {
        if let Ok(mut p) = self.progress.lock() {
            f(&mut p);
        }
        self.changed.notify_all();
    }

    fn result_json(&self) -> Value {
        let p = self.progress.lock();
        match p.as_deref() {
            Ok(Progress {
                result: Some(r), ..
            }) => r.clone(),
            Ok(p) => {
                json!({ "id": self.id, "state": "running", "fraction": p.fraction, "variant": p.variant })
            }
            Err(_) => json!({ "id": self.id, "state": "failed", "error": "the run failed" }),
        }
    }

    /// Server-sent events until the run ends: `progress` (`{fraction, variant}`) as it moves,
    /// then `done` (`{id, state}`; the result is at `/api/run/ID`).
    fn stream(&self, request: tiny_http::Request) {
        // The answer is written by hand: tiny_http's own would buffer the events.
        let mut w = request.into_writer();
        let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
        if w.write_all(head.as_bytes())
            .and_then(|_| w.flush())
            .is_err()
        {
            return;
        }
        let mut sent = f64::NAN;
        let Ok(mut p) = self.progress.lock() else {
            return;
        };
        loop {
            if let Some(r) = &p.result {
                let event = json!({ "id": self.id, "state": r["state"] });
                let _ = write!(w, "event: done\ndata: {event}\n\n").and_then(|_| w.flush());
                return;
            }
            if p.fraction != sent {
                sent = p.fraction;
                let event = json!({ "fraction": p.fraction, "variant": p.variant });
                if write!(w, "event: progress\ndata: {event}\n\n")
                    .and_then(|_| w.flush())
                    .is_err()
                {
                    return;
                }
            }
            p = match self.changed.wait_timeout(p, Duration::from_millis(100)) {
                Ok((guard, _)) => guard,
                Err(_) => return,
            };
        }
    }
}

fn start_run(state: &Arc<State>, body: &str) -> Answer {
    let req: RunRequest = serde_json::from_str(body).map_err(|e| {
        Refusal(
            400,
            format!("a run is `{{\"text\": MODEL, \"analysis\": NAME, \"variants\": [...], \"set\": {{NAME: VALUE}}}}`: {e}"),
        )
    })?;
    let query: BTreeMap<String, String> = req
        .file
        .iter()
        .map(|f| ("file".to_string(), f.clone()))
        .collect();
    let dir = model_dir(state, &query)?;
    if state.running.fetch_add(1, Ordering::SeqCst) >= MAX_RUNS {
        state.running.fetch_sub(1, Ordering::SeqCst);
        return Err(Refusal(
            503,
            format!("{MAX_RUNS} runs are going already; wait for one to end, or cancel one"),
        ));
    }
    let id = state.next_run.fetch_add(1, Ordering::SeqCst);
    let run = Arc::new(Run {
        id,
        cancel: Arc::new(AtomicBool::new(false)),
        progress: Mutex::new(Progress::default()),
        changed: Condvar::new(),
    });
    if let Ok(mut runs) = state.runs.lock() {
        runs.insert(id, Arc::clone(&run));
        // Forget the oldest finished runs.
        let finished: Vec<u64> = runs
            .iter()
            .filter(|(_, r)| r.progress.lock().is_ok_and(|p| p.result.is_some()))
            .map(|(k, _)| *k)
            .collect();
        for k in finished
            .iter()
            .take(finished.len().saturating_sub(KEPT_RUNS))
        {
            runs.remove(k);
        }
    }
    let worker = Arc::clone(&run);
    // The counter is given back however the run ends.
    struct Slot(Arc<State>);
    impl Drop for Slot {
        fn drop(&mut self) {
            self.0.running.fetch_sub(1, Ordering::SeqCst);
        }
    }
    let slot = Slot(Arc::clone(state));
    let spawned = super::spawn("bondsim-run", move || {
        let _slot = slot;
        let cancel = Arc::clone(&worker.cancel);
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crate::interrupt::with_cancel(cancel, || run_all(&worker, &req, &dir))
        }))
        .unwrap_or_else(|_| json!({ "state": "failed", "error": "the run failed inside bondsim" }));
        worker.update(|p| {
            p.fraction = 1.0;
            p.result = Some(outcome);
        });
    });
    if let Err(e) = spawned {
        // The closure, and the slot in it, was dropped: the counter is back.
        return Err(Refusal(500, format!("cannot start the run: {e}")));
    }
    Ok(Reply::Json(200, json!({ "id": id })))
}

/// Each node and the sampled column that is its across value (its velocity, speed or
/// potential against ground), for the animation: a component with no other port off ground
/// whose `v` or `w` it is, else the `w` of a shaft on it. Null when none is sampled.
fn node_across(p: &Prepared, outputs: &[(String, usize, String)]) -> Vec<Value> {
    use crate::validate::NodeRef;
    let sampled = |name: &str| outputs.iter().any(|o| o.0 == name);
    p.model
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let on =
                |c: &crate::validate::Component| c.ports.iter().any(|x| x.node == NodeRef::Node(i));
            let alone = p.model.components.iter().filter(|c| on(c)).find_map(|c| {
                let off_ground = c.ports.iter().filter(|x| x.node != NodeRef::Ground).count();
                (off_ground == 1)
                    .then(|| {
                        ["v", "w"]
                            .iter()
                            .map(|v| format!("{}.{v}", c.name))
                            .find(|x| sampled(x))
                    })
                    .flatten()
            });
            let shaft = || {
                p.model.components.iter().find_map(|c| {
                    let name = format!("{}.w", c.name);
                    (c.ports
                        .iter()
                        .any(|x| x.port == "shaft" && x.node == NodeRef::Node(i))
                        && sampled(&name))
                    .then_some(name)
                })
            };
            json!({ "name": n.name, "across": alone.or_else(shaft) })
        })
        .collect()
}

/// Every variant of the request, one after another: the result JSON.
fn run_all(run: &Run, req: &RunRequest, dir: &Path) -> Value {
    let variants: Vec<Option<&str>> = if req.variants.is_empty() {
        vec![None]
    } else {
        req.variants.iter().map(|v| Some(v.as_str())).collect()
    };
    let sets: Vec<(String, String)> = req
        .set
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let n = variants.len() as f64;
    let started = Instant::now();
    let mut results = Vec::new();
    let mut state = "done";
    for (i, variant) in variants.iter().enumerate() {
        run.update(|p| {
            p.fraction = i as f64 / n;
            p.variant = variant.map(str::to_string);
        });
        let r = run_variant(run, req, dir, *variant, &sets, &|f| i as f64 / n + f / n);
        let r_state = r["state"].as_str().unwrap_or("failed");
        if r_state != "done" {
            state = if r_state == "cancelled" {
                "cancelled"
            } else {
                "failed"
            };
        }
        results.push(r);
        if run.cancel.load(Ordering::SeqCst) {
            state = "cancelled";
            break;
        }
    }
    json!({
        "id": run.id,
        "state": state,
        "analysis": req.analysis,
        "set": req.set,
        "wall_time_s": started.elapsed().as_secs_f64(),
        "variants": results,
    })
}

fn run_variant(
    run: &Run,
    req: &RunRequest,
    dir: &Path,
    variant: Option<&str>,
    sets: &[(String, String)],
    overall: &dyn Fn(f64) -> f64,
) -> Value {
    let file = req.file.as_deref().unwrap_or("model.json");
    let compiled = crate::compile_source(
        crate::ModelText {
            text: &req.text,
            dir: Some(dir),
            edits: None,
        },
        variant,
        sets,
    );
    let Some(p) = compiled.prepared else {
        return json!({
            "variant": variant, "state": "failed",
            "error": "the model does not compile; see its diagnostics",
            "check": compiled.report.to_json(file, &req.text),
        });
    };
    let Some(analysis) = p.model.analyses.iter().find(|a| a.name == req.analysis) else {
        let names: Vec<&str> = p.model.analyses.iter().map(|a| a.name.as_str()).collect();
        return json!({
            "variant": variant, "state": "failed",
            "error": format!("the model has no analysis `{}`; its analyses: {}", req.analysis, names.join(", ")),
        });
    };
    if analysis.target.is_some() || analysis.sweep.is_some() {
        return json!({
            "variant": variant, "state": "failed",
            "error": format!("`{}` is a {}: the workbench runs transients (a target or sweep runs with `bondsim run --analysis {}`)",
                analysis.name, if analysis.target.is_some() { "target" } else { "sweep" }, analysis.name),
        });
    }
    transient_json(run, &p, analysis, variant, overall)
}

/// One transient with the audit's measures, and every component's variables sampled too
/// (for the animation), as JSON.
fn transient_json(
    run: &Run,
    p: &Prepared,
    analysis: &crate::validate::Analysis,
    variant: Option<&str>,
    overall: &dyn Fn(f64) -> f64,
) -> Value {
    let settings = Settings::of(analysis);
    let mut with_extras = analysis.clone();
    with_extras
        .measures
        .extend(crate::analysis::audit::measures(p, analysis));
    let declared = analysis.outputs.len();
    if p.model.components.len() <= MAX_DRAWN {
        for (ci, c) in p.model.components.iter().enumerate() {
            for v in c.kind.variables {
                let name = format!("{}.{}", c.name, v.name);
                if with_extras.outputs.iter().any(|o| o.0 == name) || p.expr_of(&name).is_err() {
                    continue;
                }
                with_extras.outputs.push((name, ci, v.name.to_string()));
            }
        }
    }
    let nodes = node_across(p, &with_extras.outputs);
    let span = (settings.stop - settings.start).max(f64::MIN_POSITIVE);
    let mut last = -1.0;
    let started = Instant::now();
    let result = transient::run_analysis(p, &with_extras, &settings, true, &mut |t| {
        let f = ((t - settings.start) / span).clamp(0.0, 1.0);
        if f - last >= 0.005 {
            last = f;
            run.update(|pr| pr.fraction = overall(f));
        }
    });
    let wall = started.elapsed().as_secs_f64();
    let mut outcome: Outcome = match result {
        Ok(o) => o,
        Err(e) => {
            return json!({ "variant": variant, "state": "failed", "error": format!("the run could not be set up: {e}") })
        }
    };
    let audit = crate::analysis::audit::audit(p, &mut outcome, analysis);
    let columns: Vec<Value> = outcome
        .columns
        .iter()
        .enumerate()
        .map(|(i, name)| {
            json!({ "name": name, "unit": p.output_unit(name).unwrap_or_default(), "declared": i < declared })
        })
        .collect();
    let values: Vec<Vec<f64>> = (0..outcome.columns.len())
        .map(|c| outcome.rows.iter().map(|r| r[c]).collect())
        .collect();
    let cancelled = outcome.failure.as_ref().is_some_and(|f| f.interrupted());
    let failure = outcome.failure.as_ref().map(|f| {
        if cancelled {
            format!(
                "cancelled; samples up to t = {} are kept",
                crate::output::format_si(f.last_good, "s")
            )
        } else {
            f.to_string()
        }
    });
    json!({
        "variant": variant,
        "state": if cancelled { "cancelled" } else if failure.is_some() { "failed" } else { "done" },
        "model": p.model.name,
        "settings": { "start": settings.start, "stop": settings.stop, "step": settings.step, "rtol": settings.rtol, "atol": settings.atol },
        "columns": columns,
        "nodes": nodes,
        "times": outcome.times,
        "values": values,
        "measures": outcome.measures,
        "audit": audit,
        "periodic": outcome.settle,
        "failure": failure,
        "warnings": outcome.warnings,
        "wall_time_s": wall,
    })
}
