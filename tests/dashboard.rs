//! End-to-end tests of the dashboard and the exports against the real `weldforce demo`
//! binary on a loopback port: sign-in flows, every page and link of a small demo network
//! over HTTP, the CSV/JSON exports, and the pages in headless Chromium (charts present with
//! data points, no console errors, no broken links; screenshots under target/screenshots/).
//!
//! Chromium (Debian package `chromium`) is found on PATH or through `$CHROMIUM`. Without it
//! the browser test is skipped with a message, unless `CI` is set: then it fails.

mod common;

use std::collections::{BTreeSet, HashSet, VecDeque};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_weldforce");

// ---------------------------------------------------------------------------------------------
// A running demo

struct Demo {
    child: Child,
    /// `127.0.0.1:PORT`
    host: String,
    /// Path of the one-time sign-in link.
    link_path: String,
    token: String,
    /// The dashboard session (cookie value) of a form sign-in with `token`.
    session: String,
    db: PathBuf,
    lines: mpsc::Receiver<String>,
    _dir: tempfile::TempDir,
}

impl Demo {
    fn start(welds_per_section: usize) -> Demo {
        let dir = tempfile::tempdir().expect("temp dir");
        let db = dir.path().join("demo.db");
        let mut child = Command::new(BIN)
            .args(["demo", "--listen", "127.0.0.1:0", "--workers", "2"])
            .arg("--database")
            .arg(&db)
            .args(["--welds-per-section", &welds_per_section.to_string()])
            .env_remove("WELDFORCE_LISTEN")
            .env_remove("WELDFORCE_DATABASE")
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn weldforce demo");
        let stdout = child.stdout.take().expect("stdout");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let (mut link, mut token) = (None, None);
        let deadline = Instant::now() + Duration::from_secs(120);
        while link.is_none() || token.is_none() {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = rx
                .recv_timeout(left)
                .expect("demo printed its link and token in time");
            if let Some(rest) = line.strip_prefix("open the dashboard") {
                link = rest.split_whitespace().last().map(str::to_string);
            }
            if let Some(t) = line.strip_prefix("read token: ") {
                token = Some(t.trim().to_string());
            }
        }
        let link = link.expect("link");
        let after_scheme = link.strip_prefix("http://").expect("http link");
        let (host, path) = after_scheme.split_at(after_scheme.find('/').expect("path"));
        let token = token.expect("token");
        // The cookie holds a session id, not the token: sign in once with the form.
        let signed_in = http(
            host,
            "POST",
            "/dashboard/sign-in",
            &[("Content-Type", "application/x-www-form-urlencoded")],
            format!("token={}&next=%2Fdashboard", form_encode(&token)).as_bytes(),
        );
        assert_eq!(signed_in.status, 303, "demo sign-in");
        let session = signed_in
            .header("set-cookie")
            .and_then(|c| c.strip_prefix("weldforce_token="))
            .and_then(|c| c.split(';').next())
            .expect("session cookie")
            .to_string();
        Demo {
            child,
            host: host.to_string(),
            link_path: path.to_string(),
            token,
            session,
            db,
            lines: rx,
            _dir: dir,
        }
    }

    fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.host)
    }

    /// Waits for the demo's "all N measurements computed" line.
    fn wait_computed(&self, timeout: Duration) -> usize {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = self
                .lines
                .recv_timeout(left)
                .expect("every measurement computed in time");
            if let Some(rest) = line.strip_prefix("all ") {
                return rest
                    .split_whitespace()
                    .next()
                    .and_then(|n| n.parse().ok())
                    .expect("count");
            }
        }
    }

    fn cookie(&self) -> String {
        format!("weldforce_token={}", self.session)
    }

    fn get(&self, path: &str) -> Resp {
        http(&self.host, "GET", path, &[("Cookie", &self.cookie())], b"")
    }
}

impl Drop for Demo {
    fn drop(&mut self) {
        // Graceful stop first (SIGTERM), then the hard way.
        common::stop_child(&mut self.child, Duration::from_secs(15));
    }
}

// ---------------------------------------------------------------------------------------------
// A minimal HTTP/1.1 client (one request per connection)

#[derive(Debug)]
struct Resp {
    status: u16,
    headers: Vec<(String, String)>,
    body: Vec<u8>,
}

impl Resp {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
    fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
}

fn decode_chunked(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let Some(eol) = b.windows(2).position(|w| w == b"\r\n") else {
            panic!("truncated chunked body");
        };
        let size_txt = std::str::from_utf8(&b[..eol]).expect("chunk size");
        let size = usize::from_str_radix(size_txt.split(';').next().unwrap_or("").trim(), 16)
            .expect("hex chunk size");
        b = &b[eol + 2..];
        if size == 0 {
            return out;
        }
        out.extend_from_slice(&b[..size]);
        b = &b[size + 2..];
    }
}

fn http(host: &str, method: &str, path: &str, headers: &[(&str, &str)], body: &[u8]) -> Resp {
    let mut s = TcpStream::connect(host).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(60))).ok();
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n");
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    if !body.is_empty() || method == "POST" {
        req.push_str(&format!("Content-Length: {}\r\n", body.len()));
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).expect("write");
    s.write_all(body).expect("write body");
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).expect("read");
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("end of headers");
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let mut lines = head.split("\r\n");
    let status: u16 = lines
        .next()
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|c| c.parse().ok())
        .expect("status line");
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    let mut body = raw[split + 4..].to_vec();
    let chunked = headers.iter().any(|(k, v)| {
        k.eq_ignore_ascii_case("transfer-encoding") && v.eq_ignore_ascii_case("chunked")
    });
    if chunked {
        body = decode_chunked(&body);
    }
    Resp {
        status,
        headers,
        body,
    }
}

fn form_encode(s: &str) -> String {
    s.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' => (b as char).to_string(),
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// Every `href="..."` of an HTML document, unescaped.
fn hrefs(html: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("href=\"") {
        rest = &rest[i + 6..];
        let Some(j) = rest.find('"') else { break };
        out.push(
            rest[..j]
                .replace("&amp;", "&")
                .replace("&quot;", "\"")
                .replace("&#39;", "'"),
        );
        rest = &rest[j..];
    }
    out
}

/// The `<svg class="chart" ...>` elements of a page and whether each shows data.
fn charts(html: &str) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    for part in html.split("<svg").skip(1) {
        let end = part.find("</svg>").unwrap_or(part.len());
        let svg = &part[..end];
        if !svg.contains("class=\"chart\"") {
            continue;
        }
        let id = svg
            .split("id=\"")
            .nth(1)
            .and_then(|s| s.split('"').next())
            .unwrap_or("?")
            .to_string();
        let has_points = svg.contains("class=\"pt\"");
        let has_line = svg.split("data-n=\"").skip(1).any(|s| {
            s.split('"')
                .next()
                .and_then(|n| n.parse::<usize>().ok())
                .is_some_and(|n| n > 1)
        });
        out.push((id, (has_points || has_line) && !svg.contains("no data")));
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Over HTTP: sign-in, all pages and links, exports

#[test]
fn sign_in_pages_links_and_exports_over_http() {
    let demo = Demo::start(12);
    let n = demo.wait_computed(Duration::from_secs(300));
    assert!(n >= 60, "{n} measurements");

    // Without a token: pages redirect to the sign-in form, the API says 401.
    let r = http(&demo.host, "GET", "/dashboard", &[], b"");
    assert_eq!(r.status, 303);
    assert_eq!(
        r.header("location"),
        Some("/dashboard/sign-in?next=%2Fdashboard")
    );
    let r = http(
        &demo.host,
        "GET",
        "/dashboard/sign-in?next=%2Fdashboard",
        &[],
        b"",
    );
    assert_eq!(r.status, 200);
    assert!(r.text().contains("name=\"token\"") && r.text().contains("type=\"password\""));
    assert_eq!(
        http(&demo.host, "GET", "/api/v1/export/welds.csv", &[], b"").status,
        401
    );

    // The form: wrong token 401, ingest token 403, cross-site 403, read token sets the cookie.
    let post = |token: &str, origin: Option<&str>| {
        let body = format!(
            "token={}&next=%2Fdashboard%2Fsections%2Fregional-north",
            form_encode(token)
        );
        let mut h = vec![("Content-Type", "application/x-www-form-urlencoded")];
        if let Some(o) = origin {
            h.push(("Origin", o));
        }
        http(
            &demo.host,
            "POST",
            "/dashboard/sign-in",
            &h,
            body.as_bytes(),
        )
    };
    assert_eq!(post("wf_0000_1111", None).status, 401);
    let ingest = common::cli_token(&demo.db, "ingest");
    let r = post(&ingest, None);
    assert_eq!(r.status, 403);
    assert!(r.text().contains("scope ingest"));
    assert_eq!(post(&demo.token, Some("http://evil.example")).status, 403);
    let own_origin = format!("http://{}", demo.host);
    let r = post(&demo.token, Some(&own_origin));
    assert_eq!(r.status, 303);
    assert_eq!(
        r.header("location"),
        Some("/dashboard/sections/regional-north")
    );
    let cookie = r.header("set-cookie").expect("cookie set").to_string();
    // The cookie holds a fresh session id, never the token.
    assert!(cookie.starts_with("weldforce_token=") && !cookie.contains(&demo.token));
    assert!(!cookie.contains(&demo.session), "a new session per sign-in");
    assert!(cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"));
    // A token in the cookie (ingest or read) is no credential: back to the sign-in form.
    for t in [&ingest, &demo.token] {
        let r = http(
            &demo.host,
            "GET",
            "/dashboard",
            &[("Cookie", &format!("weldforce_token={t}"))],
            b"",
        );
        assert_eq!(r.status, 303);
        assert!(r
            .header("location")
            .is_some_and(|l| l.starts_with("/dashboard/sign-in")));
    }
    // Sign out clears the cookie.
    let r = http(&demo.host, "POST", "/dashboard/sign-out", &[], b"");
    assert_eq!(r.status, 303);
    assert!(r
        .header("set-cookie")
        .is_some_and(|c| c.contains("Max-Age=0")));

    // The one-time link works once.
    let r = http(&demo.host, "GET", &demo.link_path, &[], b"");
    assert_eq!(r.status, 303);
    assert!(r
        .header("set-cookie")
        .is_some_and(|c| c.starts_with("weldforce_token=") && !c.contains(&demo.token)));
    assert_eq!(
        http(&demo.host, "GET", &demo.link_path, &[], b"").status,
        404
    );

    // Crawl: every dashboard page reachable from the overview, and every link on them.
    let mut queue = VecDeque::from(["/dashboard".to_string()]);
    let mut seen: HashSet<String> = queue.iter().cloned().collect();
    let (mut pages, mut others) = (0, 0);
    while let Some(path) = queue.pop_front() {
        let r = demo.get(&path);
        assert_eq!(
            r.status,
            200,
            "GET {path}: {}",
            r.text().chars().take(300).collect::<String>()
        );
        if !path.starts_with("/dashboard") || path.starts_with("/dashboard/assets/") {
            others += 1;
            continue;
        }
        pages += 1;
        let html = r.text();
        assert!(r
            .header("content-type")
            .is_some_and(|c| c.starts_with("text/html")));
        assert!(r.header("content-security-policy").is_some());
        let cs = charts(&html);
        let is_content = path == "/dashboard" || path.starts_with("/dashboard/sections/");
        if is_content {
            assert!(!cs.is_empty(), "{path} has charts");
            for (id, ok) in &cs {
                assert!(ok, "{path}: chart {id} has data points");
            }
        }
        for h in hrefs(&html) {
            assert!(h.starts_with('/'), "{path}: link {h} stays on this service");
            // A page with a query (a sort, a filter, a speed) is checked but not crawled from:
            // its links are its base page's with other parameters, a closure of many thousands.
            if path.contains('?') && h.starts_with("/dashboard/sections/") {
                continue;
            }
            let h = h.split('#').next().unwrap_or(&h).to_string();
            if seen.insert(h.clone()) {
                queue.push_back(h);
            }
        }
        assert!(seen.len() < 20_000, "crawl bounded");
    }
    // 5 sections, 60 welds (plus variants per speed and direction), assets and API links.
    assert!(pages > 60 + 5, "{pages} pages");
    assert!(others >= 5, "{others} other links");

    // Exports: one row per weld and speed.
    let csv = demo.get("/api/v1/export/welds.csv");
    assert_eq!(csv.status, 200);
    assert!(csv
        .header("content-type")
        .is_some_and(|c| c.starts_with("text/csv")));
    assert_eq!(csv.header("transfer-encoding"), Some("chunked"), "streamed");
    let text = csv.text();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header[0], "section_id");
    assert!(
        header.contains(&"max_abs_force_kn")
            && header.contains(&"qi")
            && header.contains(&"contact_loss")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.iter().all(|r| r.len() == header.len()));
    // Default speeds 40, 80, 140, 200, 300 contain every line speed of the demo: 5 per weld.
    assert_eq!(rows.len(), 60 * 5);
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let welds: BTreeSet<&str> = rows.iter().map(|r| r[col("weld_id")]).collect();
    assert_eq!(welds.len(), 60);

    let json = demo.get("/api/v1/export/welds.json?measurements=all");
    assert_eq!(json.status, 200);
    let spec = common::Spec::load();
    let check = |path: &str, r: &Resp| {
        spec.check_response("GET", path, r.status, r.header("content-type"), &r.body)
            .unwrap_or_else(|e| panic!("{path} against openapi.yaml: {e}"))
    };
    check("/api/v1/export/welds.json", &json);
    check("/api/v1/export/welds.csv", &csv);
    let v: serde_json::Value = serde_json::from_slice(&json.body).expect("valid JSON");
    let arr = v.as_array().expect("array");
    assert_eq!(arr.len(), n * 5, "every measurement at every speed");
    for row in arr {
        let f = row["forward_max_abs_force_kn"].as_f64().expect("forward");
        let r = row["reverse_max_abs_force_kn"].as_f64().expect("reverse");
        let m = row["max_abs_force_kn"].as_f64().expect("max");
        assert!((m - f.max(r)).abs() < 1e-9);
        assert!(row["qi"].as_f64().is_some_and(|q| q > 0.0));
        assert!(row["contact_loss"].is_boolean());
    }
    // One row checked against the measurement resource of the API.
    let first = &arr[0];
    let mid = first["measurement_id"].as_str().expect("id");
    let m = demo.get(&format!("/api/v1/measurements/{mid}"));
    assert_eq!(m.status, 200);
    let mv: serde_json::Value = serde_json::from_slice(&m.body).expect("json");
    assert_eq!(
        mv["max_abs_inclination_mrad"].as_f64(),
        first["max_abs_inclination_mrad"].as_f64()
    );
    let speed = first["speed_kmh"].as_f64().expect("speed");
    let api_max = mv["results"]
        .as_array()
        .expect("results")
        .iter()
        .filter(|r| r["speed_kmh"].as_f64() == Some(speed))
        .filter_map(|r| r["max_abs_force_kn"].as_f64())
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(Some(api_max), first["max_abs_force_kn"].as_f64());

    let one = demo.get("/api/v1/export/welds.json?section_id=highspeed-link&speed_kmh=300");
    let v: serde_json::Value = serde_json::from_slice(&one.body).expect("json");
    let arr = v.as_array().expect("array");
    assert_eq!(arr.len(), 12);
    assert!(arr.iter().all(|r| r["section_id"] == "highspeed-link"
        && r["speed_kmh"] == 300.0
        && r["is_line_speed"] == true));

    let r = demo.get("/api/v1/export/welds.csv?section_id=nowhere");
    assert_eq!(r.status, 404);
    check("/api/v1/export/welds.csv", &r);
    check("/dashboard", &demo.get("/dashboard"));
    assert_eq!(r.header("content-type"), Some("application/problem+json"));
    let r = demo.get("/api/v1/export/welds.csv?speed_kmh=fast&colour=red");
    assert_eq!(r.status, 400);
    let p: serde_json::Value = serde_json::from_slice(&r.body).expect("problem");
    assert_eq!(p["errors"].as_array().map(|a| a.len()), Some(2));

    // Unknown pages are HTML 404s, bad parameters 400s — never 500.
    assert_eq!(demo.get("/dashboard/sections/nowhere").status, 404);
    assert_eq!(
        demo.get("/dashboard/sections/regional-north/welds/nope")
            .status,
        404
    );
    assert_eq!(
        demo.get("/dashboard/sections/regional-north?direction=up")
            .status,
        400
    );
    assert_eq!(
        demo.get("/dashboard/sections/regional-north/welds/regional-north-00001?speed_kmh=9999")
            .status,
        400
    );
}

// ---------------------------------------------------------------------------------------------
// In headless Chromium

fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser", "google-chrome"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

fn screenshot_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("target"));
    let dir = target.join("screenshots");
    std::fs::create_dir_all(&dir).expect("screenshot dir");
    dir
}

struct Browser {
    exe: PathBuf,
    profile: tempfile::TempDir,
}

impl Browser {
    fn command(&self) -> Command {
        let mut c = Command::new(&self.exe);
        c.args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            "--hide-scrollbars",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", self.profile.path().display()));
        c
    }

    /// Loads a page; returns the DOM after scripts ran and the console lines Chromium logged.
    fn dump(&self, url: &str) -> (String, Vec<String>) {
        let out = self
            .command()
            .arg("--dump-dom")
            .arg(url)
            .output()
            .expect("run chromium");
        assert!(out.status.success(), "chromium --dump-dom {url}");
        let console = String::from_utf8_lossy(&out.stderr)
            .lines()
            .filter(|l| {
                l.contains(":CONSOLE") || l.contains("Uncaught") || l.contains("Refused to")
            })
            .map(str::to_string)
            .collect();
        (String::from_utf8_lossy(&out.stdout).into_owned(), console)
    }

    fn screenshot(&self, url: &str, file: &Path, height: u32) {
        let out = self
            .command()
            .arg(format!("--window-size=1400,{height}"))
            .arg(format!("--screenshot={}", file.display()))
            .arg(url)
            .output()
            .expect("run chromium");
        assert!(out.status.success(), "chromium --screenshot {url}");
        assert!(
            file.metadata().map(|m| m.len() > 10_000).unwrap_or(false),
            "{} written",
            file.display()
        );
    }
}

#[test]
fn pages_in_headless_chromium() {
    let Some(exe) = find_chromium() else {
        if std::env::var_os("CI").is_some() {
            panic!(
                "chromium is not installed but CI is set: install the Debian package `chromium`"
            );
        }
        eprintln!("SKIPPED pages_in_headless_chromium: no chromium on PATH (install the Debian package `chromium`, or set CHROMIUM=/path)");
        return;
    };
    let demo = Demo::start(30);
    demo.wait_computed(Duration::from_secs(300));
    let browser = Browser {
        exe,
        profile: tempfile::tempdir().expect("profile dir"),
    };
    let shots = screenshot_dir();

    // Sign in through the printed one-time link: it lands on the overview, signed in.
    let (dom, console) = browser.dump(&demo.url(&demo.link_path));
    assert!(
        dom.contains("<h1>Weld network</h1>"),
        "the link signs in: {}",
        &dom[..dom.len().min(400)]
    );
    assert!(console.is_empty(), "console: {console:?}");

    // A weld measured twice, for the re-measurement view.
    let export = demo.get("/api/v1/export/welds.json?speed_kmh=140");
    let rows: serde_json::Value = serde_json::from_slice(&export.body).expect("json");
    let all = rows.as_array().expect("array");
    // Prefer another section than the worst weld's screenshot below, for variety.
    let twice = all
        .iter()
        .find(|r| r["measurement_count"] == 2 && r["section_id"] == "intercity-east")
        .or_else(|| all.iter().find(|r| r["measurement_count"] == 2))
        .expect("a re-measured weld");
    let twice_path = format!(
        "/dashboard/sections/{}/welds/{}",
        twice["section_id"].as_str().expect("s"),
        twice["weld_id"].as_str().expect("w")
    );

    // (name, path, min charts, screenshot height)
    let mut pages: Vec<(String, String, usize, u32)> =
        vec![("overview".into(), "/dashboard".into(), 2, 3000)];
    let sections = [
        "regional-north",
        "intercity-east",
        "intercity-west",
        "upgraded-south",
        "highspeed-link",
    ];
    for s in sections {
        // 5 speeds × scatter + 2 densities + 2 probability plots + Fig. 12.
        pages.push((
            format!("section-{s}"),
            format!("/dashboard/sections/{s}"),
            10,
            5600,
        ));
    }
    pages.push((
        "section-both-directions".into(),
        "/dashboard/sections/highspeed-link?direction=both".into(),
        10,
        5600,
    ));
    pages.push(("weld-remeasured".into(), twice_path, 3, 2000));

    let mut links: BTreeSet<String> = BTreeSet::new();
    for (name, path, min_charts, height) in &pages {
        let url = demo.url(path);
        let (dom, console) = browser.dump(&url);
        assert!(console.is_empty(), "{path}: console messages {console:?}");
        assert!(
            dom.contains("data-js=\"ok\""),
            "{path}: the script ran (not blocked)"
        );
        assert!(
            !dom.contains("id=\"js-errors\""),
            "{path}: script errors shown on the page"
        );
        let cs = charts(&dom);
        assert!(
            cs.len() >= *min_charts,
            "{path}: {} charts, want {min_charts}",
            cs.len()
        );
        for (id, ok) in &cs {
            assert!(ok, "{path}: chart {id} has data points");
        }
        // The maintenance list of a section links its worst weld: visit it in the browser too.
        if name.starts_with("section-") && !name.contains("both") {
            let weld = hrefs(&dom)
                .into_iter()
                .find(|h| h.contains("/welds/") && !h.contains('?'))
                .expect("a weld link");
            let (wdom, wconsole) = browser.dump(&demo.url(&weld));
            assert!(wconsole.is_empty(), "{weld}: console {wconsole:?}");
            let wc = charts(&wdom);
            assert!(
                wc.len() >= 3 && wc.iter().all(|c| c.1),
                "{weld}: charts {wc:?}"
            );
            links.extend(hrefs(&wdom));
            if *name == "section-highspeed-link" {
                browser.screenshot(
                    &demo.url(&weld),
                    &shots.join("weld-worst-highspeed.png"),
                    2000,
                );
            }
        }
        // The track model (Figs. 3–6), opened from the section page's link.
        if *name == "section-intercity-east" {
            let tm = common::href_with(&dom, "id=\"track-model-link\"").expect("track-model link");
            let (tdom, tconsole) = browser.dump(&demo.url(&tm));
            assert!(tconsole.is_empty(), "{tm}: console {tconsole:?}");
            let tc = charts(&tdom);
            assert!(
                tc.len() == 2 && tc.iter().all(|c| c.1),
                "{tm}: charts {tc:?}"
            );
            assert!(tdom.contains("id=\"ramp-table\"") && tdom.contains("id=\"spectrum-peaks\""));
            links.extend(hrefs(&tdom));
            browser.screenshot(&demo.url(&tm), &shots.join("track-model.png"), 2400);
        }
        links.extend(hrefs(&dom));
        browser.screenshot(&url, &shots.join(format!("{name}.png")), *height);
    }
    maintenance_in_the_browser(&demo, &browser, &shots);
    browser.screenshot(
        &demo.url("/dashboard/sign-in"),
        &shots.join("sign-in.png"),
        800,
    );

    // No broken links on any page the browser showed.
    assert!(links.len() > 50, "{} links", links.len());
    for l in &links {
        assert!(l.starts_with('/'), "link {l} stays on this service");
        let r = demo.get(l);
        assert_eq!(r.status, 200, "GET {l}");
    }
    eprintln!("screenshots in {}", shots.display());
}

/// The weld ids of the API's list of `section` for `query`.
fn api_list(demo: &Demo, section: &str, query: &str) -> Vec<String> {
    let r = demo.get(&format!("/api/v1/sections/{section}/welds?{query}"));
    assert_eq!(r.status, 200, "{query}: {}", r.text());
    let v: serde_json::Value = serde_json::from_slice(&r.body).expect("json");
    v["items"]
        .as_array()
        .expect("items")
        .iter()
        .filter_map(|w| w["weld_id"].as_str().map(str::to_string))
        .collect()
}

/// Sort, filter and follow a weld's trend as a reader does, in the browser: the section page
/// opens with the list; click the QI header; tick two levels and submit (a GET form: the URL
/// it submits); open a weld whose trend crosses a level and see the projection.
fn maintenance_in_the_browser(demo: &Demo, browser: &Browser, shots: &Path) {
    let section = "intercity-east";
    let (dom, console) = browser.dump(&demo.url(&format!("/dashboard/sections/{section}")));
    assert!(console.is_empty(), "console: {console:?}");
    let list_at = dom
        .find("id=\"maintenance\"")
        .expect("the maintenance list");
    let first_chart = dom.find("class=\"chart\"").expect("charts");
    assert!(
        list_at < first_chart,
        "the page opens with the list, charts below"
    );
    assert_eq!(
        common::table_welds(&dom),
        api_list(demo, section, ""),
        "worst first"
    );

    // Click the QI header: descending by QI, as the API sorts it.
    let by_qi = common::href_with(&dom, "data-sort=\"qi\"").expect("QI header link");
    let (sorted, console) = browser.dump(&demo.url(&by_qi));
    assert!(console.is_empty(), "console: {console:?}");
    assert!(sorted.contains("aria-sort=\"descending\""), "{by_qi}");
    assert_eq!(
        common::table_welds(&sorted),
        api_list(demo, section, "sort=-qi")
    );

    // Tick "intervention" and "immediate" in the filter form and submit it.
    for level in ["intervention", "immediate"] {
        assert!(
            sorted.contains(&format!("name=\"level\" value=\"{level}\"")),
            "a {level} checkbox"
        );
    }
    let submitted = format!(
        "/dashboard/sections/{section}?sort=-qi&level=intervention&level=immediate&qi_gt=\
         &force_gt_kn=&contact_loss=&warnings=&reaching_level=&within_days="
    );
    let (filtered, console) = browser.dump(&demo.url(&submitted));
    assert!(console.is_empty(), "console: {console:?}");
    let want = api_list(demo, section, "sort=-qi&level=intervention,immediate");
    assert_eq!(common::table_welds(&filtered), want);
    let csv = common::href_with(&filtered, "id=\"export-csv\"").expect("export link");
    assert!(
        csv.contains("level=intervention%2Cimmediate")
            && csv.contains("sort=-qi")
            && !csv.contains("within_days"),
        "the export has exactly the filters: {csv}"
    );
    browser.screenshot(
        &demo.url(&submitted),
        &shots.join("section-filtered.png"),
        1400,
    );

    // A weld whose trend crosses a level (any section): its page shows the projection.
    let sections = [
        "regional-north",
        "intercity-east",
        "intercity-west",
        "upgraded-south",
        "highspeed-link",
    ];
    let crossing = sections.iter().find_map(|s| {
        api_list(demo, s, "reaching_level=immediate&within_days=36525")
            .into_iter()
            .next()
            .map(|w| (s.to_string(), w))
    });
    let found = crossing.is_some();
    let (s, w) = match crossing {
        Some(c) => c,
        None => {
            // No weld of this demo worsens: at least a re-measured weld's trend is shown.
            let r = demo.get("/api/v1/export/welds.json?speed_kmh=140");
            let v: serde_json::Value = serde_json::from_slice(&r.body).expect("json");
            let t = v
                .as_array()
                .and_then(|a| a.iter().find(|r| r["measurement_count"] == 2))
                .cloned()
                .expect("a re-measured weld");
            (
                t["section_id"].as_str().expect("s").to_string(),
                t["weld_id"].as_str().expect("w").to_string(),
            )
        }
    };
    // Follow the weld's link from its section's list.
    let weld_path = format!("/dashboard/sections/{s}/welds/{w}");
    let (list, _) = browser.dump(&demo.url(&format!("/dashboard/sections/{s}?sort=weld_id")));
    assert!(
        hrefs(&list).contains(&weld_path),
        "the list links {weld_path}"
    );
    let (bad, _) = browser.dump(&demo.url(&format!("/dashboard/sections/{s}?weld_id=x")));
    assert!(
        bad.contains("Bad request"),
        "an unknown list parameter is a 400 page"
    );
    let (wdom, console) = browser.dump(&demo.url(&weld_path));
    assert!(console.is_empty(), "{weld_path}: console {console:?}");
    assert!(
        wdom.contains("id=\"trend\""),
        "{weld_path}: the trend section"
    );
    let trend_chart = charts(&wdom)
        .into_iter()
        .find(|(id, _)| id == "trend")
        .expect("the trend chart");
    assert!(trend_chart.1, "the trend chart has points");
    let detail = demo.get(&format!("/api/v1/sections/{s}/welds/{w}"));
    let detail: serde_json::Value = serde_json::from_slice(&detail.body).expect("json");
    if found {
        let date = detail["trend"]["projected_level_dates"]["immediate"]
            .as_str()
            .expect("a projected date");
        assert!(
            wdom.contains(&format!("data-level=\"immediate\">{date}<")),
            "{weld_path}: the projected date {date}"
        );
        assert!(
            wdom.contains("projection (trend)"),
            "{weld_path}: the projection drawn"
        );
    }
    browser.screenshot(&demo.url(&weld_path), &shots.join("weld-trend.png"), 2400);
}

// ---------------------------------------------------------------------------------------------
// In-process: an empty database, a section without results, a measurement not computed yet

async fn call(
    app: &axum::Router,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: Option<serde_json::Value>,
) -> (u16, String) {
    use tower::ServiceExt;
    let mut req = axum::http::Request::builder().method(method).uri(path);
    if let Some(t) = token {
        req = req.header("authorization", format!("Bearer {t}"));
    }
    let body = match body {
        Some(v) => {
            req = req.header("content-type", "application/json");
            axum::body::Body::from(serde_json::to_vec(&v).expect("json"))
        }
        None => axum::body::Body::empty(),
    };
    let resp = app
        .clone()
        .oneshot(req.body(body).expect("request"))
        .await
        .expect("answer");
    let status = resp.status().as_u16();
    let bytes = axum::body::to_bytes(resp.into_body(), 64 << 20)
        .await
        .expect("body");
    (status, String::from_utf8_lossy(&bytes).into_owned())
}

#[tokio::test]
async fn pages_before_any_result_and_with_public_read() {
    let dir = tempfile::tempdir().expect("tmp");
    let state = weldforce::api::test_state_with(&dir.path().join("e.db"), |c| c.public_read = true)
        .await
        .expect("state");
    let admin = weldforce::api::create_token(&state, weldforce::store::tokens::Scope::Admin)
        .await
        .expect("token");
    let app = weldforce::web::router(state);

    // Empty database, public reads: the overview says so, no token needed, no sign-out button.
    let (s, html) = call(&app, "GET", "/dashboard", None, None).await;
    assert_eq!(s, 200, "{html}");
    assert!(html.contains("No sections yet") && !html.contains("Sign out"));
    let (s, csv) = call(&app, "GET", "/api/v1/export/welds.csv", None, None).await;
    assert_eq!((s, csv.lines().count()), (200, 1), "header only");

    // A section without measurements: charts say "no data", no 500.
    let sec = serde_json::json!({"section_id": "s1", "name": "Empty <line>", "line_speed_kmh": 160, "rail": "60E1"});
    let (s, b) = call(&app, "POST", "/api/v1/sections", Some(&admin), Some(sec)).await;
    assert_eq!(s, 201, "{b}");
    let (s, html) = call(&app, "GET", "/dashboard/sections/s1", None, None).await;
    assert_eq!(s, 200, "{html}");
    assert!(html.contains("Empty &lt;line&gt;"), "names are escaped");
    assert!(html.contains("no data"));

    // One measurement, no workers running: the weld page computes its history on demand.
    let p = weldforce::synth::profiles(3, 1).remove(0);
    let batch = serde_json::json!({"measurements": [{
        "measurement_id": "m-1", "weld_id": "w/1 ä", "measured_at": "2025-01-02T03:04:05Z",
        "position_km": 1.5, "rail_side": "left", "sample_interval_mm": 5.0, "heights_mm": p.z_mm}]});
    let (s, b) = call(
        &app,
        "POST",
        "/api/v1/sections/s1/measurements",
        Some(&admin),
        Some(batch),
    )
    .await;
    assert_eq!(s, 202, "{b}");
    let (s, html) = call(
        &app,
        "GET",
        "/dashboard/sections/s1/welds/w%2F1%20%C3%A4",
        None,
        None,
    )
    .await;
    assert_eq!(s, 200, "{html}");
    assert!(html.contains("still being computed") && html.contains("Not computed yet"));
    let c = charts(&html);
    assert_eq!(c.len(), 3, "{c:?}");
    assert!(
        c.iter().all(|(_, ok)| *ok),
        "geometry and history drawn: {c:?}"
    );
    let (s, html) = call(&app, "GET", "/dashboard/sections/s1", None, None).await;
    assert_eq!(s, 200);
    assert!(
        html.contains("queued"),
        "the maintenance list shows the queued weld"
    );
    // The export lists it with empty force fields.
    let (s, json) = call(&app, "GET", "/api/v1/export/welds.json", None, None).await;
    assert_eq!(s, 200);
    let v: serde_json::Value = serde_json::from_str(&json).expect("json");
    assert_eq!(v.as_array().map(|a| a.len()), Some(1));
    assert!(v[0]["speed_kmh"].is_null() && v[0]["computed_at"].is_null());
    assert_eq!(v[0]["weld_id"], "w/1 ä");
    // The root redirects to the dashboard.
    let (s, _) = call(&app, "GET", "/", None, None).await;
    assert_eq!(s, 303);
    // A stale cookie (revoked or unknown token) leads to the sign-in form and is cleared, so
    // that public reads work again instead of looping.
    use tower::ServiceExt;
    let req = axum::http::Request::builder()
        .uri("/dashboard")
        .header("cookie", "weldforce_token=wf_00ff_00ff")
        .body(axum::body::Body::empty())
        .expect("request");
    let r = app.clone().oneshot(req).await.expect("answer");
    assert_eq!(r.status().as_u16(), 303);
    let set = r
        .headers()
        .get("set-cookie")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("");
    assert!(
        set.starts_with("weldforce_token=;") && set.contains("Max-Age=0"),
        "{set}"
    );
}
