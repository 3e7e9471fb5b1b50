//! `bondsim serve`: the workbench's server, driven over HTTP as its page drives it. Files only
//! from its folder, bodies capped, runs concurrent and cancellable, loopback only by default,
//! and the same answers as the command line's.

mod common;
use common::Scratch;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// A `bondsim serve` process on a free port, ended when dropped.
pub struct Served {
    child: Child,
    pub port: u16,
}

impl Served {
    pub fn start(path: &Path) -> Served {
        let mut child = Command::new(env!("CARGO_BIN_EXE_bondsim"))
            .args(["serve", &path.display().to_string(), "--port", "0"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let port = line
            .trim()
            .strip_prefix("http://127.0.0.1:")
            .and_then(|r| r.strip_suffix('/'))
            .unwrap_or_else(|| panic!("the first line is not the page's address: {line:?}"))
            .parse()
            .unwrap();
        Served { child, port }
    }
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One HTTP/1.1 request on its own connection: (status, body). `target` is sent as written
/// (no normalisation of `..`).
fn request(
    port: u16,
    method: &str,
    target: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> (u16, String) {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    let mut head = format!("{method} {target} HTTP/1.1\r\nConnection: close\r\n");
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("host")) {
        head.push_str(&format!("Host: 127.0.0.1:{port}\r\n"));
    }
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str(&format!("Content-Length: {}\r\n\r\n", body.len()));
    s.write_all(head.as_bytes()).unwrap();
    // The server may answer (413) and close before the whole body is sent.
    let _ = s.write_all(body);
    read_response(s)
}

fn read_response(s: TcpStream) -> (u16, String) {
    let mut r = BufReader::new(s);
    let mut status = String::new();
    r.read_line(&mut status).unwrap();
    let code: u16 = status.split(' ').nth(1).unwrap().parse().unwrap();
    let mut length = None;
    let mut chunked = false;
    loop {
        let mut line = String::new();
        r.read_line(&mut line).unwrap();
        if line.trim().is_empty() {
            break;
        }
        let lower = line.to_ascii_lowercase();
        if let Some(v) = lower.strip_prefix("content-length:") {
            length = Some(v.trim().parse::<usize>().unwrap());
        }
        if lower.starts_with("transfer-encoding:") && lower.contains("chunked") {
            chunked = true;
        }
    }
    let mut body = Vec::new();
    if chunked {
        loop {
            let mut size = String::new();
            r.read_line(&mut size).unwrap();
            let n = usize::from_str_radix(size.trim(), 16).unwrap();
            let mut chunk = vec![0; n + 2];
            r.read_exact(&mut chunk).unwrap();
            if n == 0 {
                break;
            }
            body.extend_from_slice(&chunk[..n]);
        }
    } else if let Some(n) = length {
        body.resize(n, 0);
        r.read_exact(&mut body).unwrap();
    } else {
        r.read_to_end(&mut body).unwrap();
    }
    (code, String::from_utf8_lossy(&body).into_owned())
}

const JSON: (&str, &str) = ("Content-Type", "application/json");

fn get(port: u16, target: &str) -> (u16, String) {
    request(port, "GET", target, &[], b"")
}

fn post(port: u16, target: &str, body: &str) -> (u16, String) {
    request(port, "POST", target, &[JSON], body.as_bytes())
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap_or_else(|e| panic!("not JSON ({e}): {s}"))
}

/// Copies `models/clipper/` into `dir`, made for it.
fn copy_clipper(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    for e in std::fs::read_dir("models/clipper").unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
    }
}

/// A copy of `models/clipper/` in a fresh temporary folder: saves never touch the repository.
/// The folder goes when the returned value is dropped: declare it before the server on it.
fn clipper_copy(name: &str) -> Scratch {
    let dir = Scratch::new(&format!("serve-{name}"));
    copy_clipper(&dir);
    dir
}

/// Starts a run and follows its server-sent events to the end: (the events, the result).
fn run_to_end(
    port: u16,
    body: &serde_json::Value,
    on_progress: &mut dyn FnMut(f64),
) -> (Vec<String>, serde_json::Value) {
    let (code, started) = post(port, "/api/run", &body.to_string());
    assert_eq!(code, 200, "{started}");
    let id = json(&started)["id"].as_u64().unwrap();
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(300))).unwrap();
    write!(
        s,
        "GET /api/run/{id}/events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n"
    )
    .unwrap();
    let mut r = BufReader::new(s);
    let mut events = Vec::new();
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    assert!(line.starts_with("HTTP/1.1 200"), "{line}");
    let mut event = String::new();
    loop {
        line.clear();
        if r.read_line(&mut line).unwrap() == 0 {
            panic!("the event stream ended before `done`: {events:?}");
        }
        if let Some(e) = line.strip_prefix("event: ") {
            event = e.trim().to_string();
            events.push(event.clone());
        } else if let Some(d) = line.strip_prefix("data: ") {
            if event == "progress" {
                on_progress(json(d)["fraction"].as_f64().unwrap());
            }
            if event == "done" {
                break;
            }
        }
    }
    let (code, result) = get(port, &format!("/api/run/{id}"));
    assert_eq!(code, 200);
    (events, json(&result))
}

fn measure(result: &serde_json::Value, variant: usize, name: &str) -> f64 {
    result["variants"][variant]["measures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == name)
        .unwrap_or_else(|| panic!("no measure {name}: {result}"))["value"]
        .as_f64()
        .unwrap()
}

#[test]
fn files_come_only_from_the_folder_it_was_started_on() {
    // The copy and a file beside it, outside the folder served, both in one scratch folder.
    let scratch = Scratch::new("serve-files");
    let dir = scratch.join("clipper");
    copy_clipper(&dir);
    let outside = dir.with_extension("secret");
    std::fs::write(&outside, "not for the page").unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink(&outside, dir.join("link.json")).unwrap();
    let s = Served::start(&dir);
    let (code, body) = get(s.port, "/files/ch5.json");
    assert_eq!(code, 200);
    assert_eq!(body, std::fs::read_to_string(dir.join("ch5.json")).unwrap());
    for bad in [
        "/files/../bondsim-serve-x.secret",
        "/files/%2e%2e/%2e%2e/etc/passwd",
        "/files/..%2fetc%2fpasswd",
        "/files//etc/passwd",
        "/files/%2Fetc%2Fpasswd",
        "/files/./ch5.json",
        "/files/sub\\..\\ch5.json",
        "/files/link.json",
    ] {
        let (code, body) = get(s.port, bad);
        assert_eq!(code, 403, "{bad}: {body}");
        assert!(body.contains("not a path inside"), "{bad}: {body}");
    }
    assert_eq!(get(s.port, "/files/missing.json").0, 404);
    assert_eq!(get(s.port, "/api/model?file=../ch5.json").0, 403);
    // Saving through a link out of the folder, or to a non-model, is refused as well.
    let save = |file: &str| {
        post(
            s.port,
            "/api/save",
            &serde_json::json!({ "file": file, "text": "{}" }).to_string(),
        )
    };
    assert_eq!(save("link.json").0, 403);
    assert_eq!(save("../escape.json").0, 403);
    assert_eq!(save("notes.txt").0, 403);
    assert_eq!(
        std::fs::read_to_string(&outside).unwrap(),
        "not for the page"
    );
}

#[test]
fn a_100_mb_upload_is_refused_with_413_and_the_server_goes_on() {
    let s = Served::start(Path::new("models/clipper"));
    let big = vec![b' '; 100 << 20];
    let (code, body) = request(s.port, "POST", "/api/check", &[JSON], &big);
    assert_eq!(code, 413);
    assert!(json(&body)["error"]
        .as_str()
        .unwrap()
        .contains("larger than the 16 MiB"));
    // Without a Content-Length (chunked), the cap holds while reading.
    let mut c = TcpStream::connect(("127.0.0.1", s.port)).unwrap();
    write!(c, "POST /api/check HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n", s.port).unwrap();
    let block = vec![b' '; 1 << 20];
    for _ in 0..100 {
        if write!(c, "{:x}\r\n", block.len())
            .and_then(|_| c.write_all(&block))
            .and_then(|_| c.write_all(b"\r\n"))
            .is_err()
        {
            break;
        }
    }
    let _ = c.write_all(b"0\r\n\r\n");
    assert_eq!(read_response(c).0, 413);
    let (code, body) = get(s.port, "/api/files");
    assert_eq!(code, 200);
    assert!(body.contains("ch5.json"));
}

#[test]
fn check_answers_what_check_json_prints() {
    let s = Served::start(Path::new("tests/bad"));
    for file in ["E104-duplicate-key.json", "E102-unknown-key.json"] {
        let text = std::fs::read_to_string(Path::new("tests/bad").join(file)).unwrap();
        let (code, body) = post(s.port, &format!("/api/check?file={file}"), &text);
        assert_eq!(code, 200);
        let (_, cli, _) = common::bondsim(&["check", "--json", &format!("tests/bad/{file}")]);
        let mut cli = json(&cli);
        cli["file"] = file.into();
        // The page's outline comes only with a valid model.
        assert_eq!(json(&body), cli, "{file}");
        assert!(cli["diagnostics"][0]["line"].as_u64().unwrap() > 1);
    }
}

#[test]
fn the_pictures_and_equations_are_the_command_lines() {
    let s = Served::start(Path::new("models/clipper"));
    let text = std::fs::read_to_string("models/clipper/ch5.json").unwrap();
    for view in ["circuit", "impedance", "bondgraph", "mechanical"] {
        let (code, svg) = post(
            s.port,
            &format!("/api/draw?view={view}&file=ch5.json"),
            &text,
        );
        assert_eq!(code, 200);
        let (_, cli, _) = common::bondsim(&[
            "draw",
            "models/clipper/ch5.json",
            "--view",
            view,
            "--svg",
            "-",
        ]);
        assert_eq!(svg, cli, "{view}");
    }
    let (code, eq) = post(s.port, "/api/equations?reduced=1&file=ch5.json", &text);
    assert_eq!(code, 200);
    let (_, cli, _) = common::bondsim(&["equations", "models/clipper/ch5.json", "--reduced"]);
    assert_eq!(eq, cli);
    let (code, body) = post(s.port, "/api/draw?view=sketch", &text);
    assert_eq!(code, 400);
    assert!(body.contains("no view `sketch`"));
    let broken = text.replacen("\"mass\"", "\"mas\"", 1);
    let (code, body) = post(s.port, "/api/draw?view=circuit", &broken);
    assert_eq!(code, 422);
    assert_eq!(json(&body)["valid"], false);
}

#[test]
fn concurrent_runs_agree_with_the_command_line_and_with_each_other() {
    let s = Served::start(Path::new("models/clipper"));
    let text = std::fs::read_to_string("models/clipper/ch5.json").unwrap();
    let body = serde_json::json!({ "text": text, "file": "ch5.json", "analysis": "steady",
        "variants": ["springs", "no_springs"], "set": { "k": "1000 N/m" } });
    let port = s.port;
    let runs: Vec<_> = (0..3)
        .map(|_| {
            let body = body.clone();
            std::thread::spawn(move || run_to_end(port, &body, &mut |_| {}))
        })
        .collect();
    let results: Vec<serde_json::Value> = runs.into_iter().map(|r| r.join().unwrap().1).collect();
    let (_, cli, _) = common::bondsim(&[
        "run",
        "models/clipper/ch5.json",
        "--analysis",
        "steady",
        "--variant",
        "no_springs",
        "--set",
        "k=1000 N/m",
        "--json",
        // The workbench always audits; the audit's integrals are under error control too.
        "--audit",
    ]);
    let cli = json(&cli);
    let cli_p = cli["measures"]["P"].as_f64().unwrap();
    for r in &results {
        assert_eq!(r["state"], "done", "{r}");
        assert_eq!(r["variants"][1]["variant"], "no_springs");
        // A run repeats to the last digit, on any thread.
        assert_eq!(measure(r, 1, "P"), cli_p);
        assert_eq!(measure(r, 0, "P"), measure(&results[0], 0, "P"));
        let audit = &r["variants"][0]["audit"];
        assert!(
            audit["balance"].as_f64().unwrap().abs() < 1e-3 * audit["supplied"].as_f64().unwrap()
        );
        let columns = r["variants"][0]["columns"].as_array().unwrap();
        assert_eq!(columns[0]["name"], "supply.power");
        assert_eq!(columns[0]["unit"], "W");
        assert_eq!(columns[0]["declared"], true);
    }
    // The springs tuned to 100 Hz save power at 100 Hz; at 1000 N/m they are off tune.
    assert_ne!(measure(&results[0], 0, "P"), measure(&results[0], 1, "P"));
}

#[test]
fn a_run_is_cancelled_mid_way_and_keeps_what_it_computed() {
    let dir = Scratch::new("serve-cancel");
    // A kilohertz sine resolved over 1000 s: minutes of work, stopped after its first progress.
    let text = std::fs::read_to_string("models/rlc.json")
        .unwrap()
        .replace(
            r#"{ "waveform": "step", "initial": "0 V", "final": "1 V", "at": "0 s" }"#,
            r#""1 V * sin(2*pi*1 kHz*t)""#,
        )
        .replace(
            r#""stop": "50 ms", "step": "0.1 ms""#,
            r#""stop": "1000 s", "step": "1 s", "max_step": "10 us""#,
        );
    assert!(text.contains("max_step"));
    let s = Served::start(&dir);
    let port = s.port;
    let body = serde_json::json!({ "text": text, "analysis": "step" });
    let mut cancelled = false;
    let (code, started) = post(port, "/api/run", &body.to_string());
    assert_eq!(code, 200);
    let id = json(&started)["id"].as_u64().unwrap();
    // The events of the run, with a cancel after the first progress.
    let mut c = TcpStream::connect(("127.0.0.1", port)).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(120))).unwrap();
    write!(
        c,
        "GET /api/run/{id}/events HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n\r\n"
    )
    .unwrap();
    let mut r = BufReader::new(c);
    let mut line = String::new();
    let mut fractions = Vec::new();
    loop {
        line.clear();
        assert!(
            r.read_line(&mut line).unwrap() > 0,
            "the stream ended early"
        );
        if let Some(d) = line.strip_prefix("data: ") {
            let v = json(d);
            if let Some(f) = v["fraction"].as_f64() {
                fractions.push(f);
                if f > 0.0 && !cancelled {
                    let (code, _) = post(port, &format!("/api/run/{id}/cancel"), "{}");
                    assert_eq!(code, 200);
                    cancelled = true;
                }
            }
            if v["state"].is_string() {
                assert_eq!(v["state"], "cancelled");
                break;
            }
        }
    }
    assert!(cancelled);
    let (_, result) = get(port, &format!("/api/run/{id}"));
    let result = json(&result);
    assert_eq!(result["state"], "cancelled");
    let v = &result["variants"][0];
    assert!(
        v["failure"].as_str().unwrap().starts_with("cancelled"),
        "{}",
        v["failure"]
    );
    let times = v["times"].as_array().unwrap();
    let last = times.last().unwrap().as_f64().unwrap();
    assert!(last > 0.0 && last < 1000.0, "{last}");
    // The samples kept are those computed: one per second of simulated time so far.
    assert_eq!(times.len(), last as usize + 1);
    // The slot is free again: another run starts and ends.
    let quick = serde_json::json!({ "text": std::fs::read_to_string("models/rlc.json").unwrap(), "analysis": "step" });
    let (_, done) = run_to_end(port, &quick, &mut |_| {});
    assert_eq!(done["state"], "done");
}

#[test]
fn saving_is_atomic_and_keeps_a_backup() {
    let dir = clipper_copy("save");
    let s = Served::start(&dir.join("ch5.json"));
    let (_, files) = get(s.port, "/api/files");
    assert_eq!(json(&files)["open"], "ch5.json");
    let before = std::fs::read_to_string(dir.join("ch5.json")).unwrap();
    let after = before.replace("\"5.2 V\"", "\"6 V\"");
    let (code, body) = post(
        s.port,
        "/api/save",
        &serde_json::json!({ "file": "ch5.json", "text": after }).to_string(),
    );
    assert_eq!(code, 200, "{body}");
    assert_eq!(
        std::fs::read_to_string(dir.join("ch5.json")).unwrap(),
        after
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("ch5.json.bak")).unwrap(),
        before
    );
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(names.is_empty(), "{names:?}");
}

#[test]
fn another_site_cannot_reach_it() {
    let s = Served::start(Path::new("models/clipper"));
    // DNS rebinding: a page of evil.example whose name now points to 127.0.0.1.
    let (code, _) = request(
        s.port,
        "GET",
        "/api/files",
        &[("Host", "evil.example")],
        b"",
    );
    assert_eq!(code, 403);
    // A form of another site posting text/plain, or a fetch from it.
    let text = std::fs::read_to_string("models/clipper/ch5.json").unwrap();
    let (code, _) = request(
        s.port,
        "POST",
        "/api/check",
        &[("Content-Type", "text/plain")],
        text.as_bytes(),
    );
    assert_eq!(code, 403);
    let (code, _) = request(
        s.port,
        "POST",
        "/api/check",
        &[JSON, ("Origin", "http://evil.example")],
        text.as_bytes(),
    );
    assert_eq!(code, 403);
    let origin = format!("http://127.0.0.1:{}", s.port);
    let (code, _) = request(
        s.port,
        "POST",
        "/api/check",
        &[JSON, ("Origin", &origin)],
        text.as_bytes(),
    );
    assert_eq!(code, 200);
}

/// The sockets listening on `port`, from the kernel's table: (local address, hex as in
/// /proc/net/tcp*).
#[cfg(target_os = "linux")]
fn listening_on(port: u16) -> Vec<String> {
    let mut out = Vec::new();
    for table in ["/proc/net/tcp", "/proc/net/tcp6"] {
        let Ok(text) = std::fs::read_to_string(table) else {
            continue;
        };
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            // local_address is ADDR:PORT in hex; st 0A is LISTEN.
            if f.len() > 3 && f[3] == "0A" && f[1].ends_with(&format!(":{port:04X}")) {
                out.push(f[1].to_string());
            }
        }
    }
    out
}

#[cfg(target_os = "linux")]
#[test]
fn nothing_listens_beyond_loopback_by_default() {
    let s = Served::start(Path::new("models/clipper"));
    // 127.0.0.1 is 0100007F in the table's byte order; and nothing else, IPv6 included.
    assert_eq!(
        listening_on(s.port),
        vec![format!("0100007F:{:04X}", s.port)]
    );
    let (code, page) = get(s.port, "/");
    assert_eq!(code, 200);
    assert!(page.contains("<title>"));
}

#[test]
fn another_host_is_said_to_be_beyond_this_machine() {
    let (code, _, err) = common::bondsim(&["serve", "models/nope", "--port", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("no such file or folder"), "{err}");
    let mut child = Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args([
            "serve",
            "models/clipper",
            "--port",
            "0",
            "--host",
            "0.0.0.0",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stderr.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert!(line.starts_with("warning: listening on 0.0.0.0:"), "{line}");
    assert!(line.contains("beyond this machine"), "{line}");
}
