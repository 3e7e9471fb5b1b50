//! The workbench in a real browser: `bondsim serve` on a copy of models/clipper, driven in
//! headless Chromium (Debian's `chromium`, installed by scripts/deps-browser.sh) over the
//! DevTools protocol. The flow a user follows: open ch5.json, make a typo and see the
//! diagnostic at its line, fix it, run, read P, move the spring stiffness's slider and see P
//! change, switch variants, save; every view is screenshot to target/browser-artifacts/ and
//! checked for content.

mod common;
use common::Scratch;
use resvg::tiny_skia::Pixmap;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn chromium() -> PathBuf {
    let path = std::env::var_os("BONDSIM_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    assert!(
        path.exists(),
        "the browser tests need Chromium at {}: run scripts/deps-browser.sh (make test does), or set BONDSIM_CHROMIUM",
        path.display()
    );
    path
}

/// A child process ended when dropped.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn serve(dir: &Path) -> (Killed, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args(["serve", &dir.display().to_string(), "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut url = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut url)
        .unwrap();
    assert!(url.starts_with("http://127.0.0.1:"), "{url}");
    (Killed(child), url.trim().to_string())
}

/// A DevTools session with one page.
struct Page {
    ws: tungstenite::WebSocket<TcpStream>,
    next: u64,
    _browser: Killed,
    /// Dropped after the browser that writes in it (fields are dropped in order).
    _profile: Scratch,
}

impl Page {
    fn open() -> Page {
        let profile = Scratch::new("browser-profile");
        let user_data = profile.join("profile");
        let mut child = Command::new(chromium())
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                "--no-default-browser-check",
                "--hide-scrollbars",
                "--window-size=1600,1000",
                "--remote-debugging-port=0",
                "--remote-allow-origins=*",
                &format!("--user-data-dir={}", user_data.display()),
                "about:blank",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // "DevTools listening on ws://127.0.0.1:PORT/devtools/browser/ID"
        let mut stderr = BufReader::new(child.stderr.take().unwrap());
        let mut port = None;
        let mut line = String::new();
        while stderr.read_line(&mut line).unwrap_or(0) > 0 {
            if let Some(rest) = line.split("ws://127.0.0.1:").nth(1) {
                port = rest.split('/').next().and_then(|p| p.parse::<u16>().ok());
                break;
            }
            line.clear();
        }
        // The rest of what it says is read and dropped, so that it never waits on a full pipe.
        std::thread::spawn(move || std::io::copy(&mut stderr, &mut std::io::sink()));
        let browser = Killed(child);
        let port = port.expect("Chromium did not say where its DevTools listen");
        let targets: Value = serde_json::from_str(&http_get(port, "/json/list")).unwrap();
        let page = targets
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["type"] == "page")
            .expect("no page target");
        let url = page["webSocketDebuggerUrl"].as_str().unwrap().to_string();
        let stream = TcpStream::connect(("127.0.0.1", port)).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_secs(60)))
            .unwrap();
        let (ws, _) = tungstenite::client(url.as_str(), stream).unwrap();
        let mut p = Page {
            ws,
            next: 1,
            _browser: browser,
            _profile: profile,
        };
        p.call("Page.enable", json!({}));
        p.call("Runtime.enable", json!({}));
        p
    }

    /// A DevTools command and its result (events in between are passed over).
    fn call(&mut self, method: &str, params: Value) -> Value {
        let id = self.next;
        self.next += 1;
        let msg = json!({ "id": id, "method": method, "params": params }).to_string();
        self.ws.send(tungstenite::Message::text(msg)).unwrap();
        loop {
            let m = self.ws.read().unwrap();
            let tungstenite::Message::Text(text) = m else {
                continue;
            };
            let v: Value = serde_json::from_str(text.as_str()).unwrap();
            if v["id"] == id {
                assert!(v["error"].is_null(), "{method}: {}", v["error"]);
                return v["result"].clone();
            }
        }
    }

    /// A JavaScript expression's value (promises awaited).
    fn eval(&mut self, expr: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expr, "returnByValue": true, "awaitPromise": true }),
        );
        assert!(
            r["exceptionDetails"].is_null(),
            "{expr}: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    /// Waits until `expr` is truthy (an exception counts as not yet: the page may still be
    /// loading), for at most a minute; its value.
    fn wait(&mut self, what: &str, expr: &str) -> Value {
        let start = Instant::now();
        loop {
            let r = self.call(
                "Runtime.evaluate",
                json!({ "expression": expr, "returnByValue": true, "awaitPromise": true }),
            );
            let v = r["result"]["value"].clone();
            let truthy = match &v {
                Value::Null => false,
                Value::Bool(b) => *b,
                Value::String(s) => !s.is_empty(),
                Value::Number(n) => n.as_f64() != Some(0.0),
                _ => true,
            };
            if truthy {
                return v;
            }
            let status = self.call(
                "Runtime.evaluate",
                json!({ "expression": "document.getElementById('status')?.textContent", "returnByValue": true }),
            )["result"]["value"]
                .clone();
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "waited a minute for {what}; the page says: {status}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn screenshot(&mut self, name: &str) -> Pixmap {
        let r = self.call("Page.captureScreenshot", json!({ "format": "png" }));
        let png = base64(r["data"].as_str().unwrap());
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .parent()
            .unwrap()
            .join("browser-artifacts");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(format!("{name}.png")), &png).unwrap();
        Pixmap::decode_png(&png).unwrap()
    }
}

fn http_get(port: u16, path: &str) -> String {
    let mut s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    // Chromium keeps the connection open: the body is Content-Length bytes.
    let mut r = BufReader::new(s);
    let mut length = 0;
    loop {
        let mut line = String::new();
        r.read_line(&mut line).unwrap();
        if line.trim().is_empty() {
            break;
        }
        if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
            length = v.trim().parse().unwrap();
        }
    }
    let mut body = vec![0; length];
    r.read_exact(&mut body).unwrap();
    String::from_utf8(body).unwrap()
}

fn base64(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').map(value).collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |acc, (i, &b)| acc | (u32::from(b) << (18 - 6 * i)));
        for i in 0..chunk.len().saturating_sub(1) {
            out.push((n >> (16 - 8 * i)) as u8);
        }
    }
    out
}

/// The share of pixels inside the page's element `id` that are not white: content, not a
/// blank box.
fn inked(page: &mut Page, shot: &Pixmap, id: &str) -> f64 {
    let r = page.eval(&format!(
        "(() => {{ const r = document.getElementById('{id}').getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; }})()"
    ));
    let r: Vec<f64> = r
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let (x0, y0) = (r[0].max(0.0) as u32, r[1].max(0.0) as u32);
    let (x1, y1) = (
        ((r[0] + r[2]) as u32).min(shot.width()),
        ((r[1] + r[3]) as u32).min(shot.height()),
    );
    let (mut ink, mut all) = (0usize, 0usize);
    for y in y0..y1 {
        for x in x0..x1 {
            let p = shot.pixel(x, y).unwrap();
            all += 1;
            if p.red() < 200 || p.green() < 200 || p.blue() < 200 {
                ink += 1;
            }
        }
    }
    ink as f64 / all.max(1) as f64
}

fn measure(page: &mut Page, name: &str, variant: &str) -> f64 {
    let v = page.eval(&format!(
        "(() => {{ const td = document.querySelector('td[data-measure=\"{name}\"][data-variant=\"{variant}\"]'); return td ? +td.dataset.value : null; }})()"
    ));
    v.as_f64()
        .unwrap_or_else(|| panic!("no measure {name} of {variant} on the page"))
}

fn runs(page: &mut Page) -> u64 {
    page.eval("+(document.body.dataset.runs || 0)")
        .as_u64()
        .unwrap()
}

/// P as `bondsim run --audit` finds it: the workbench always audits, and the audit's
/// integrals are under the solver's error control too.
fn cli_p(args: &[&str]) -> f64 {
    let out = Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args([
            "run",
            "models/clipper/ch5.json",
            "--analysis",
            "steady",
            "--json",
            "--audit",
        ])
        .args(args)
        .output()
        .unwrap();
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    v["measures"]["P"].as_f64().unwrap()
}

#[test]
fn the_workbench_edits_checks_runs_slides_and_saves_the_clipper() {
    // Declared before the server and the page, so it outlives them.
    let dir = Scratch::new("browser-clipper");
    for e in std::fs::read_dir("models/clipper").unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
    }
    let original = std::fs::read_to_string(dir.join("ch5.json")).unwrap();
    let (_server, url) = serve(&dir);
    let mut page = Page::open();
    page.call(
        "Page.navigate",
        json!({ "url": format!("{url}?file=ch5.json") }),
    );

    // Opened, checked, drawn, and run once.
    page.wait(
        "the model checked",
        "document.body.dataset.valid === 'true'",
    );
    page.wait(
        "the circuit",
        "!!document.querySelector('#view[data-view=circuit] svg g[data-component=springs]')",
    );
    page.wait("the first run", "+(document.body.dataset.runs || 0) >= 1");
    let p_springs = measure(&mut page, "P", "springs");
    assert_eq!(p_springs, cli_p(&["--variant", "springs"]));

    // Every view, screenshot and looked at.
    for (view, selector) in [
        ("circuit", "svg g[data-component=motor]"),
        ("impedance", "svg g[data-component=cutter]"),
        ("bondgraph", "svg"),
        ("mechanical", "svg g[data-component=cutter]"),
        ("equations", "pre.equations"),
        ("reduced", "pre.equations"),
    ] {
        page.eval(&format!("workbench.selectView('{view}')"));
        page.wait(
            view,
            &format!("!!document.querySelector('#view[data-view={view}] {selector}')"),
        );
        if view == "reduced" {
            let text = page.eval("document.querySelector('#view pre').textContent");
            assert!(text.as_str().unwrap().contains("dummy"), "{text}");
        }
        let shot = page.screenshot(&format!("workbench-{view}"));
        let ink = inked(&mut page, &shot, "view");
        assert!(ink > 0.01, "{view}: {ink} of the view is ink");
    }
    let shot = page.screenshot("workbench-run");
    assert!(inked(&mut page, &shot, "plot") > 0.02);
    assert!(inked(&mut page, &shot, "audit") > 0.05);

    // A typo in a component's kind: the diagnostic at its line, in the list and in the editor.
    let kind_line = original
        .lines()
        .position(|l| l.contains("\"type\": \"mass\""))
        .unwrap()
        + 1;
    page.eval(
        "(() => { const e = workbench.editor; const t = e.state.doc.toString(); const i = t.indexOf('\"mass\"'); \
         e.dispatch({ changes: { from: i + 1, to: i + 5, insert: 'mas' } }); })()",
    );
    let line = page.wait(
        "the typo's diagnostic",
        "(() => { const li = document.querySelector('#problems li.error'); return li ? +li.dataset.line : 0; })()",
    );
    assert_eq!(line.as_u64().unwrap() as usize, kind_line);
    let marked = page.wait(
        "the typo marked in the editor",
        "(() => { const m = document.querySelector('.cm-lintRange-error'); if (!m) return 0; \
         const e = workbench.editor; return e.state.doc.lineAt(e.posAtDOM(m)).number; })()",
    );
    assert_eq!(marked.as_u64().unwrap() as usize, kind_line);
    let message = page.eval("document.querySelector('#problems li.error').textContent");
    assert!(message.as_str().unwrap().contains("mas"), "{message}");
    page.screenshot("workbench-diagnostic");

    // Fixed: valid again.
    page.eval(
        "(() => { const e = workbench.editor; const t = e.state.doc.toString(); const i = t.indexOf('\"mas\"'); \
         e.dispatch({ changes: { from: i + 1, to: i + 4, insert: 'mass' } }); })()",
    );
    page.wait(
        "the fix checked",
        "document.body.dataset.valid === 'true' && !document.querySelector('#problems li.error')",
    );

    // Run by the button.
    let before = runs(&mut page);
    page.eval("document.getElementById('run').click()");
    page.wait(
        "the run",
        &format!("+(document.body.dataset.runs || 0) > {before}"),
    );
    assert_eq!(measure(&mut page, "P", "springs"), p_springs);

    // The spring stiffness twice the tuned value: the springs off tune cost power.
    let before = runs(&mut page);
    page.eval(
        "(() => { const i = document.querySelector('.slider[data-parameter=k] input'); i.value = 0.5; \
         i.dispatchEvent(new Event('input')); })()",
    );
    page.wait(
        "the slider's run",
        &format!("+(document.body.dataset.runs || 0) > {before}"),
    );
    let p_stiff = measure(&mut page, "P", "springs");
    let k = page.eval("workbench.state.sets.k");
    assert_eq!(
        p_stiff,
        cli_p(&[
            "--variant",
            "springs",
            "--set",
            &format!("k={}", k.as_str().unwrap())
        ])
    );
    assert!(p_stiff > p_springs * 1.02, "{p_stiff} vs {p_springs}");
    let latency = page.eval("+document.body.dataset.sliderLatencyMs");
    eprintln!("slider to new P: {latency} ms");
    let was = page.eval(
        "document.querySelector('td[data-measure=P][data-variant=springs] .previous').textContent",
    );
    assert!(was.as_str().unwrap().contains("was"), "{was}");
    page.eval("workbench.selectView('circuit')");
    page.wait(
        "the circuit again",
        "!!document.querySelector('#view[data-view=circuit] svg')",
    );
    page.screenshot("workbench-slider");

    // The time cursor colours the circuit's branches by their through values.
    page.eval(
        "(() => { const c = document.getElementById('cursor'); c.value = Math.floor(c.max * 0.9); \
         c.dispatchEvent(new Event('input')); })()",
    );
    let flowing = page.eval("document.querySelectorAll('#view g.flowing').length");
    assert!(flowing.as_u64().unwrap() >= 5, "{flowing}");
    // ... and its nodes by their across values: the velocity of `cut` is the cutter's.
    let across = page.eval(
        "[...document.querySelectorAll('#view text.across')].map((t) => t.dataset.node).sort().join(' ')",
    );
    assert_eq!(across, "a cut rotor slot");
    page.screenshot("workbench-animation-circuit");
    page.eval("workbench.selectView('mechanical')");
    page.wait("the sketch", "!!document.querySelector('#view[data-view=mechanical] svg g[data-component=cutter].moving')");
    let moved = page
        .eval("document.querySelector('#view g[data-component=cutter]').getAttribute('transform')");
    assert!(moved.as_str().unwrap().starts_with("translate("), "{moved}");
    page.screenshot("workbench-animation-mechanical");

    // The other variant.
    let before = runs(&mut page);
    page.eval(
        "(() => { for (const i of document.querySelectorAll('#variants input')) i.checked = i.value === 'no_springs'; \
         document.getElementById('variants').dispatchEvent(new Event('change')); })()",
    );
    page.wait(
        "the variant's run",
        &format!("+(document.body.dataset.runs || 0) > {before}"),
    );
    let p_none = measure(&mut page, "P", "no_springs");
    assert_eq!(
        p_none,
        cli_p(&[
            "--variant",
            "no_springs",
            "--set",
            &format!("k={}", k.as_str().unwrap())
        ])
    );

    // Save to the copy: the new text written, the old kept as .bak.
    page.eval(
        "(() => { const e = workbench.editor; const t = e.state.doc.toString(); const i = t.indexOf('\"5.2 V\"'); \
         e.dispatch({ changes: { from: i + 1, to: i + 6, insert: '5.5 V' } }); })()",
    );
    page.eval("document.getElementById('save').click()");
    page.wait(
        "the save",
        "document.getElementById('status').textContent.startsWith('saved')",
    );
    let saved = std::fs::read_to_string(dir.join("ch5.json")).unwrap();
    assert_eq!(saved, original.replacen("\"5.2 V\"", "\"5.5 V\"", 1));
    assert_eq!(
        std::fs::read_to_string(dir.join("ch5.json.bak")).unwrap(),
        original
    );

    let errors = page.eval("window.workbenchErrors");
    assert_eq!(errors, json!([]), "the page threw");
    drop(page);
}
