//! `report.html` in a real headless browser (Chromium through ChromeDriver's WebDriver API):
//! it loads with no console error, every figure renders at a non-zero size, a screenshot is not
//! blank, and the index over a folder of runs links each run's page.
//!
//! Needs `chromium` and `chromedriver` (Debian's packages; `.ci/run` installs them and sets
//! `ILC_REQUIRE_BROWSER=1`, so CI fails rather than skips). Elsewhere, without them, the test
//! says it is skipped. `ILC_CHROMIUM` / `ILC_CHROMEDRIVER` point at other binaries.

use base64::Engine as _;
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn binary(var: &str, default: &str) -> Option<PathBuf> {
    let p = std::env::var_os(var).map_or_else(|| PathBuf::from(default), PathBuf::from);
    p.exists().then_some(p)
}

/// ChromeDriver on a free port, stopped when dropped.
struct Driver {
    child: Child,
    port: u16,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Driver {
    fn start(exe: &Path) -> Self {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new(exe)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let d = Self { child, port };
        let t0 = Instant::now();
        while d
            .call("GET", "/status", None)
            .map(|v| v["value"]["ready"] != true)
            .unwrap_or(true)
        {
            assert!(t0.elapsed() < Duration::from_secs(30), "chromedriver did not start");
            std::thread::sleep(Duration::from_millis(100));
        }
        d
    }

    /// One WebDriver request; the response's JSON.
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> std::io::Result<Value> {
        let mut s = TcpStream::connect(("127.0.0.1", self.port))?;
        s.set_read_timeout(Some(Duration::from_secs(120)))?;
        let body = body.map(|b| b.to_string()).unwrap_or_default();
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )?;
        // ChromeDriver keeps the connection open: read the head, then Content-Length bytes.
        let mut raw = Vec::new();
        let mut byte = [0u8; 1];
        while !raw.ends_with(b"\r\n\r\n") {
            if s.read(&mut byte)? == 0 {
                break;
            }
            raw.push(byte[0]);
        }
        let head = String::from_utf8_lossy(&raw).to_ascii_lowercase();
        let length: usize = head
            .lines()
            .find_map(|l| l.strip_prefix("content-length:"))
            .and_then(|v| v.trim().parse().ok())
            .ok_or_else(|| std::io::Error::other(format!("no content-length in {head}")))?;
        let mut body = vec![0u8; length];
        s.read_exact(&mut body)?;
        let json_text = String::from_utf8_lossy(&body).into_owned();
        serde_json::from_str(&json_text).map_err(|e| std::io::Error::other(format!("{e}: {json_text}")))
    }

    fn ok(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let v = self.call(method, path, body).unwrap();
        assert!(v["value"].get("error").is_none(), "{method} {path}: {v}");
        v["value"].clone()
    }

    /// Opens `url` in session `id` and waits until the document is parsed to its end.
    ///
    /// ChromeDriver's navigation can return while a large page is still being parsed (seen on
    /// a loaded CI machine: one figure of seven in the DOM), so the test waits for
    /// the new document's `readyState == "complete"` itself before it looks at the page.
    fn open(&self, id: &str, url: &str) {
        self.ok("POST", &format!("/session/{id}/url"), Some(json!({ "url": url })));
        let t0 = Instant::now();
        loop {
            let state = self.ok(
                "POST",
                &format!("/session/{id}/execute/sync"),
                Some(json!({"script": "return [location.href, document.readyState];", "args": []})),
            );
            if state == json!([url, "complete"]) {
                return;
            }
            assert!(t0.elapsed() < Duration::from_secs(60), "{url} still {state} after 60 s");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

const SCRIPT: &str = "const size = e => { const r = e.getBoundingClientRect(); return [r.width, r.height]; };
return {
  title: document.title,
  figures: [...document.querySelectorAll('figure > svg')].map(size),
  images: [...document.images].map(i => [i.naturalWidth, i.naturalHeight]),
  links: [...document.querySelectorAll('a[href]')].map(a => a.getAttribute('href')),
  height: document.documentElement.scrollHeight,
};";

#[test]
fn the_report_page_renders_in_chromium() {
    let (Some(chromium), Some(driver)) = (
        binary("ILC_CHROMIUM", "/usr/bin/chromium"),
        binary("ILC_CHROMEDRIVER", "/usr/bin/chromedriver"),
    ) else {
        assert!(
            std::env::var_os("ILC_REQUIRE_BROWSER").is_none(),
            "ILC_REQUIRE_BROWSER is set but chromium / chromedriver are missing"
        );
        eprintln!("skipped: no /usr/bin/chromium and /usr/bin/chromedriver (apt-get install chromium chromium-driver)");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let runs = tmp.path().join("runs");
    let out = runs.join("case2");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/gantry-tau/experiments/case2.toml");
    let ilc = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_ilc")).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    ilc(&["run", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    ilc(&["report", runs.to_str().unwrap()]);

    let d = Driver::start(&driver);
    let profile = tmp.path().join("profile");
    let caps = json!({"capabilities": {"alwaysMatch": {
        "browserName": "chrome",
        "goog:loggingPrefs": {"browser": "ALL"},
        "goog:chromeOptions": {
            "binary": chromium,
            // No background traffic: this machine's network is closed.
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                     "--disable-background-networking", "--disable-component-update", "--disable-sync",
                     "--no-first-run", "--window-size=1300,1000",
                     format!("--user-data-dir={}", profile.display())]
        }
    }}});
    let session = d.ok("POST", "/session", Some(caps));
    let id = session["sessionId"].as_str().unwrap().to_owned();
    let url = |p: &Path| format!("file://{}", p.canonicalize().unwrap().display());

    d.open(&id, &url(&out.join("report.html")));
    let page = d.ok(
        "POST",
        &format!("/session/{id}/execute/sync"),
        Some(json!({"script": SCRIPT, "args": []})),
    );
    assert_eq!(page["title"], "case2 on gantry-tau");
    let figures = page["figures"].as_array().unwrap();
    assert_eq!(figures.len(), 7, "{page}");
    for f in figures {
        assert!(
            f[0].as_f64().unwrap() > 300.0 && f[1].as_f64().unwrap() > 200.0,
            "a figure of size {f}"
        );
    }
    for i in page["images"].as_array().unwrap() {
        assert!(i[0].as_f64().unwrap() > 0.0, "an image that did not load: {page}");
    }
    // The links to the run's files resolve inside the folder.
    for l in page["links"].as_array().unwrap() {
        let l = l.as_str().unwrap();
        if !l.starts_with('#') {
            assert!(out.join(l).exists(), "link to a missing file: {l}");
        }
    }
    let logs = d.ok(
        "POST",
        &format!("/session/{id}/se/log"),
        Some(json!({"type": "browser"})),
    );
    let errors: Vec<&Value> = logs
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["level"] == "SEVERE" || e["level"] == "WARNING")
        .collect();
    assert!(errors.is_empty(), "console: {errors:?}");

    let shot = d.ok("GET", &format!("/session/{id}/screenshot"), None);
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot.as_str().unwrap())
        .unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(png));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let px = info.color_type.samples();
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(px).collect();
    let white = pixels.iter().filter(|p| p[..3].iter().all(|c| *c > 245)).count();
    let colours: std::collections::BTreeSet<&[u8]> = pixels.iter().copied().collect();
    assert!(
        white < pixels.len() * 97 / 100 && colours.len() > 20,
        "a blank screenshot: {white} of {} pixels white, {} colours",
        pixels.len(),
        colours.len()
    );

    // The index over the folder links the run's page.
    d.open(&id, &url(&runs.join("index.html")));
    let index = d.ok(
        "POST",
        &format!("/session/{id}/execute/sync"),
        Some(json!({"script": SCRIPT, "args": []})),
    );
    assert_eq!(index["links"], json!(["./case2/report.html"]), "{index}");
    d.ok("DELETE", &format!("/session/{id}"), None);
}
