//! `bondsim serve`: the workbench, a page on the user's own machine that edits a model, draws it
//! in its four pictures, runs its analyses and plots them (`docs/workbench.md`).
//!
//! Contract: the server listens on the address it is given (the command line's default is
//! loopback) and serves the page compiled into the binary (`assets.rs`), a JSON API over the
//! library's own functions (`api/`: what a page shows is what the CLI prints), and the files
//! of the one folder it was started on. It answers a request only when its `Host` names the
//! address listened on (or `localhost`), so that a page of another site cannot reach it by DNS
//! rebinding, and a POST only with `Content-Type: application/json` and no foreign `Origin`:
//! another site's page cannot send one without a CORS preflight, which is never granted. A path
//! under `/files/` that leaves the folder (`..`, an absolute path, a link out) is refused (403);
//! a file that is not there is 404. A body above [`MAX_BODY`] is refused (413) before it is
//! read. Every request is handled on its own thread, at most [`MAX_REQUESTS`] at once (503
//! beyond); runs go on threads of their own, at most [`api::MAX_RUNS`] at once, each with its
//! own stop request ([`crate::interrupt::with_cancel`]). Never panics on a request.

pub mod api;
mod assets;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// The largest request body: a model is rarely above a megabyte, and `check` reads files of up to
/// 512 MiB, but a page sends what its user typed.
pub const MAX_BODY: usize = 16 << 20;

/// Requests handled at once.
pub const MAX_REQUESTS: usize = 64;

/// The stack of every request and run thread: a model's expressions are walked recursively, as
/// on the command line's work thread (`src/main.rs`).
const STACK: usize = 256 << 20;

/// What to serve, and where.
pub struct Config {
    /// The folder whose files are served and where models are opened and saved.
    pub folder: PathBuf,
    /// The model the page opens first, as a path inside `folder`.
    pub open: Option<String>,
    pub addr: SocketAddr,
}

pub struct Server {
    http: Arc<tiny_http::Server>,
    state: Arc<api::State>,
    addr: SocketAddr,
}

impl Server {
    /// Listens on `config.addr` (port 0: any free port).
    pub fn bind(config: Config) -> Result<Server, String> {
        let folder = std::fs::canonicalize(&config.folder)
            .map_err(|e| format!("cannot open the folder {}: {e}", config.folder.display()))?;
        if !folder.is_dir() {
            return Err(format!("{} is not a folder", config.folder.display()));
        }
        let http = tiny_http::Server::http(config.addr)
            .map_err(|e| format!("cannot listen on {}: {e}", config.addr))?;
        let addr = http
            .server_addr()
            .to_ip()
            .ok_or_else(|| "the server has no IP address".to_string())?;
        let state = api::State::new(folder, config.open, addr);
        Ok(Server {
            http: Arc::new(http),
            state: Arc::new(state),
            addr,
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// Answers requests until the process ends.
    pub fn run(&self) {
        let busy = Arc::new(AtomicUsize::new(0));
        for request in self.http.incoming_requests() {
            if busy.fetch_add(1, Ordering::SeqCst) >= MAX_REQUESTS {
                busy.fetch_sub(1, Ordering::SeqCst);
                api::refuse_busy(request);
                continue;
            }
            let state = Arc::clone(&self.state);
            let done = Arc::clone(&busy);
            let spawned = std::thread::Builder::new()
                .name("bondsim-serve".into())
                .stack_size(STACK)
                .spawn(move || {
                    api::handle(&state, request);
                    done.fetch_sub(1, Ordering::SeqCst);
                });
            if spawned.is_err() {
                busy.fetch_sub(1, Ordering::SeqCst);
            }
        }
    }
}

/// Runs `work` on a thread of its own with the stack every request gets.
fn spawn(name: &str, work: impl FnOnce() + Send + 'static) -> std::io::Result<()> {
    std::thread::Builder::new()
        .name(name.into())
        .stack_size(STACK)
        .spawn(work)
        .map(|_| ())
}
