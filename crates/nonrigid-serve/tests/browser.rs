//! The page in a real browser: Debian's headless `chromium` driven through `chromedriver` by
//! the W3C WebDriver protocol (plain JSON over HTTP, spoken with the crate's own client, so no
//! WebDriver crate is needed). It uploads a member's mesh with the file picker, waits for the
//! results, checks that the first result is the query's own class and shape, opens that
//! shape's 3-D view (WebGL through SwiftShader), drags it and saves a screenshot
//! (`$NONRIGID_TEST_ARTIFACTS/serve-page.png`, else under Cargo's target tmp dir).
//!
//! Needs `chromium` and `chromium-driver` (`chromedriver` on the PATH or
//! `$NONRIGID_CHROMEDRIVER`). In CI (`CI=true`) a missing or failing browser fails the test;
//! elsewhere a missing driver skips it with a message.

mod common;

use nonrigid_serve::client;
use nonrigid_serve::Limits;
use serde_json::{json, Value};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Driver {
    child: Child,
    addr: SocketAddr,
    session: String,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = client::request(
            self.addr,
            "DELETE",
            &format!("/session/{}", self.session),
            &[],
            b"",
        );
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn call(addr: SocketAddr, method: &str, path: &str, body: &Value) -> Value {
    let bytes = if body.is_null() {
        Vec::new()
    } else {
        serde_json::to_vec(body).unwrap()
    };
    let r = client::request(
        addr,
        method,
        path,
        &[("Content-Type", "application/json; charset=utf-8")],
        &bytes,
    )
    .unwrap_or_else(|e| panic!("webdriver {method} {path}: {e}"));
    let v: Value = r.json().unwrap_or_else(|e| {
        panic!(
            "webdriver {method} {path}: {e}: {}",
            String::from_utf8_lossy(&r.body)
        )
    });
    assert_eq!(r.status, 200, "webdriver {method} {path}: {v}");
    v["value"].clone()
}

impl Driver {
    fn cmd(&self, method: &str, path: &str, body: Value) -> Value {
        call(
            self.addr,
            method,
            &format!("/session/{}{path}", self.session),
            &body,
        )
    }
    fn script(&self, js: &str) -> Value {
        self.cmd("POST", "/execute/sync", json!({ "script": js, "args": [] }))
    }
    fn element(&self, css: &str) -> String {
        let v = self.cmd(
            "POST",
            "/element",
            json!({ "using": "css selector", "value": css }),
        );
        v.as_object()
            .and_then(|o| o.values().next())
            .and_then(Value::as_str)
            .unwrap_or_else(|| panic!("no element {css}: {v}"))
            .to_string()
    }
    /// Polls `js` until it returns a value other than null / false / "" (30 s at most).
    fn wait_for(&self, what: &str, js: &str) -> Value {
        let t = Instant::now();
        loop {
            let v = self.script(js);
            if !(v.is_null() || v == json!(false) || v == json!("")) {
                return v;
            }
            let status = self.script("return document.getElementById('status').textContent");
            assert!(
                t.elapsed() < Duration::from_secs(30),
                "timed out waiting for {what}; page status: {status}"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

fn driver_binary() -> Option<PathBuf> {
    if let Ok(p) = std::env::var("NONRIGID_CHROMEDRIVER") {
        return Some(PathBuf::from(p));
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|d| d.join("chromedriver"))
            .find(|p| p.is_file())
    })
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn start_driver(profile: &std::path::Path) -> Driver {
    let binary = driver_binary().expect("chromedriver");
    let port = free_port();
    let mut child = Command::new(&binary)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {}: {e}", binary.display()));
    let addr: SocketAddr = ([127, 0, 0, 1], port).into();
    let t = Instant::now();
    while !client::get(addr, "/status")
        .ok()
        .and_then(|r| r.json().ok())
        .is_some_and(|v| v["value"]["ready"] == json!(true))
    {
        if t.elapsed() > Duration::from_secs(20) || child.try_wait().unwrap().is_some() {
            let _ = child.kill();
            panic!("chromedriver did not become ready on port {port}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut chrome = json!({
        "args": [
            "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--no-first-run", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--window-size=1280,900",
            format!("--user-data-dir={}", profile.display()),
        ]
    });
    if let Ok(b) = std::env::var("NONRIGID_CHROMIUM") {
        chrome["binary"] = json!(b);
    } else if std::path::Path::new("/usr/bin/chromium").is_file() {
        chrome["binary"] = json!("/usr/bin/chromium");
    }
    let caps = json!({ "capabilities": { "alwaysMatch": {
        "browserName": "chrome", "goog:chromeOptions": chrome } } });
    let session = match client::request(
        addr,
        "POST",
        "/session",
        &[("Content-Type", "application/json")],
        &serde_json::to_vec(&caps).unwrap(),
    ) {
        Ok(r) if r.status == 200 => r.json().unwrap()["value"]["sessionId"]
            .as_str()
            .unwrap()
            .to_string(),
        other => {
            let _ = child.kill();
            panic!(
                "the browser did not start: {:?}",
                other.map(|r| String::from_utf8_lossy(&r.body).into_owned())
            );
        }
    };
    Driver {
        child,
        addr,
        session,
    }
}

#[test]
fn the_page_finds_an_uploaded_member_and_turns_it_in_3d() {
    if driver_binary().is_none() {
        assert!(
            std::env::var("CI").as_deref() != Ok("true"),
            "CI: chromedriver is missing (install chromium and chromium-driver)"
        );
        eprintln!(
            "skipping the browser test: no chromedriver (apt-get install chromium chromium-driver)"
        );
        return;
    }
    let fx = common::fixture();
    let server = common::start(fx.index.path(), Limits::default());
    let profile = tempfile::tempdir().unwrap();
    let d = start_driver(profile.path());
    d.cmd(
        "POST",
        "/url",
        json!({ "url": format!("http://{}/", server.addr()) }),
    );
    // The page has loaded the runs and the browse grid.
    d.wait_for(
        "the browse grid",
        "return document.querySelectorAll('#browse li').length === 9",
    );
    let run = d.script("return document.getElementById('run').value");
    assert_eq!(run, "D2");

    // Upload member 4 (a torus) through the file picker.
    let input = d.element("#file");
    d.cmd(
        "POST",
        &format!("/element/{input}/value"),
        json!({ "text": fx.files[4].display().to_string() }),
    );
    d.wait_for("the results", "return document.body.dataset.state");
    let state = d.script("return document.body.dataset.state");
    assert_eq!(
        state,
        "results",
        "{}",
        d.script("return document.getElementById('status').textContent")
    );
    let first = d.script(
        "const li = document.querySelector('#results li'); return [li.dataset.id, li.dataset.cls, document.querySelectorAll('#results li').length]",
    );
    assert_eq!(first, json!(["4", "torus", 9]));
    // The query's own thumbnail came back inline and was decoded by the browser.
    d.wait_for(
        "the query thumbnail",
        "const i = document.getElementById('query-thumb'); return i.complete && i.naturalWidth === 256",
    );

    // Open the first result in the 3-D viewer, drag it round, and check that it drew.
    let card = d.element("#results li");
    d.cmd("POST", &format!("/element/{card}/click"), json!({}));
    let shown = d.wait_for(
        "the 3-D view",
        "const s = document.body.dataset.viewer; return s === 'loading' ? null : s",
    );
    assert_eq!(
        shown,
        "shown",
        "{}",
        d.script("return document.getElementById('viewer-title').textContent")
    );
    let canvas = d.element("#gl");
    let rect = d.cmd("GET", &format!("/element/{canvas}/rect"), Value::Null);
    let at = |k: &str, size: &str| {
        (rect[k].as_f64().unwrap() + rect[size].as_f64().unwrap() / 2.0).round() as i64
    };
    let (cx, cy) = (at("x", "width"), at("y", "height"));
    d.cmd(
        "POST",
        "/actions",
        json!({ "actions": [{ "type": "pointer", "id": "mouse", "parameters": { "pointerType": "mouse" },
            "actions": [
                { "type": "pointerMove", "origin": "viewport", "x": cx, "y": cy },
                { "type": "pointerDown", "button": 0 },
                { "type": "pointerMove", "origin": "viewport", "x": cx + 80, "y": cy + 30, "duration": 100 },
                { "type": "pointerUp", "button": 0 }
            ] }] }),
    );
    // Pixels differing from the clear colour: the mesh covers part of the canvas.
    let covered = d.script(
        "const gl = document.getElementById('gl').getContext('webgl');
         const w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
         const px = new Uint8Array(w * h * 4);
         gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
         let n = 0; for (let i = 0; i < px.length; i += 4) if (Math.abs(px[i] - 236) > 8) n++;
         return n / (w * h);",
    );
    let covered = covered.as_f64().unwrap();
    assert!(
        (0.02..0.9).contains(&covered),
        "the viewer drew {covered} of the canvas"
    );

    let png = d.cmd("GET", "/screenshot", Value::Null);
    use base64::Engine;
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(png.as_str().unwrap())
        .unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let dir = std::env::var_os("NONRIGID_TEST_ARTIFACTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_TARGET_TMPDIR")));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("serve-page.png");
    std::fs::write(&out, &bytes).unwrap();
    eprintln!("screenshot: {}", out.display());
}
