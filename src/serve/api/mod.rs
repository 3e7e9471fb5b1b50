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
//!
//! `mod.rs` routes the requests and holds the HTTP plumbing (answers, headers, bodies, queries);
//! `files.rs` the folder's files and saves, `commands.rs` check, draw and equations, `runs.rs`
//! the runs and their progress.

mod commands;
mod files;
mod runs;

use super::{assets, MAX_BODY};
use commands::{check, draw, equations};
use files::{list_models, open_model, save, serve_file};
use runs::start_run;
pub use runs::Run;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::Read;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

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
