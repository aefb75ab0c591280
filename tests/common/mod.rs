//! Shared by the service tests: the OpenAPI document with a small JSON Schema validator
//! (the subset openapi.yaml uses), a minimal HTTP/1.1 client for real sockets, and the
//! in-process harness (`App`, `Resp`) the API tests drive the router with.
#![allow(dead_code)]

use axum::body::Body;
use axum::http::{HeaderMap, HeaderValue, Request};
use axum::Router;
use http_body_util::BodyExt;
use serde_json::Value;
use std::net::SocketAddr;
use std::time::{Duration, Instant};
use tempfile::TempDir;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tower::ServiceExt;
use weldforce::api::{self, AppState, ServiceConfig};
use weldforce::store::tokens::Scope;
use weldforce::store::Database;

/// The database a suite's test runs on: a fresh PostgreSQL database on the test server when
/// `WELDFORCE_TEST_BACKEND=postgres` (the suites that run on both backends call this), else
/// the SQLite file `file` in `dir`.
pub async fn test_database(dir: &std::path::Path, file: &str) -> Database {
    if weldforce::store::test_postgres::backend_is_postgres() {
        weldforce::store::test_postgres::fresh_database()
            .await
            .expect("the test PostgreSQL server")
    } else {
        Database::Sqlite(dir.join(file))
    }
}

pub mod serve;
pub mod synthetic;

/// The parsed openapi.yaml.
pub struct Spec {
    /// The document as JSON.
    pub doc: Value,
}

impl Spec {
    /// Loads openapi.yaml from the crate root.
    pub fn load() -> Spec {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/openapi.yaml"))
            .expect("openapi.yaml");
        let doc: Value = serde_norway::from_str(&text).expect("openapi.yaml parses");
        Spec { doc }
    }

    /// Path templates of the spec.
    pub fn paths(&self) -> Vec<String> {
        self.doc["paths"]
            .as_object()
            .map(|m| m.keys().cloned().collect())
            .unwrap_or_default()
    }

    /// Methods (lowercase) documented for a path template.
    pub fn methods(&self, template: &str) -> Vec<String> {
        self.doc["paths"][template]
            .as_object()
            .map(|m| {
                m.keys()
                    .filter(|k| ["get", "post", "put", "patch", "delete"].contains(&k.as_str()))
                    .cloned()
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The template matching a concrete path (literal segments win over parameters).
    pub fn template_for(&self, path: &str) -> Option<String> {
        let segs: Vec<&str> = path.trim_start_matches('/').split('/').collect();
        let mut best: Option<(usize, String)> = None;
        for t in self.paths() {
            let tsegs: Vec<&str> = t.trim_start_matches('/').split('/').collect();
            if tsegs.len() != segs.len() {
                continue;
            }
            let mut literal = 0;
            let ok = tsegs.iter().zip(&segs).all(|(a, b)| {
                if a.starts_with('{') && a.ends_with('}') {
                    !b.is_empty()
                } else if a == b {
                    literal += 1;
                    true
                } else {
                    false
                }
            });
            if ok && best.as_ref().is_none_or(|(l, _)| literal > *l) {
                best = Some((literal, t));
            }
        }
        best.map(|(_, t)| t)
    }

    fn resolve<'a>(&'a self, schema: &'a Value) -> &'a Value {
        let mut s = schema;
        while let Some(r) = s.get("$ref").and_then(Value::as_str) {
            let mut cur = &self.doc;
            for part in r.trim_start_matches("#/").split('/') {
                cur = &cur[part];
            }
            s = cur;
        }
        s
    }

    /// Validates an answer against the spec: the status must be documented for the
    /// operation, the content type listed, and a JSON body valid against its schema.
    pub fn check_response(
        &self,
        method: &str,
        path: &str,
        status: u16,
        content_type: Option<&str>,
        body: &[u8],
    ) -> Result<(), String> {
        let path = path.split('?').next().unwrap_or(path);
        let t = self
            .template_for(path)
            .ok_or_else(|| format!("{path} is not in openapi.yaml"))?;
        let op = &self.doc["paths"][&t][method.to_ascii_lowercase()];
        if op.is_null() {
            return Err(format!("{method} {t} is not in openapi.yaml"));
        }
        let resp = op["responses"]
            .get(status.to_string())
            .or_else(|| op["responses"].get("default"))
            .ok_or_else(|| format!("{method} {t}: status {status} is not documented"))?;
        let resp = self.resolve(resp);
        let Some(content) = resp.get("content").and_then(Value::as_object) else {
            return if body.is_empty() {
                Ok(())
            } else {
                Err(format!(
                    "{method} {t} {status}: body present but no content documented"
                ))
            };
        };
        let ct = content_type
            .unwrap_or("")
            .split(';')
            .next()
            .unwrap_or("")
            .trim()
            .to_string();
        let media = content
            .get(&ct)
            .ok_or_else(|| format!("{method} {t} {status}: content type '{ct}' not documented"))?;
        if ct.ends_with("json") {
            let v: Value = serde_json::from_slice(body)
                .map_err(|e| format!("{method} {t} {status}: body is not JSON: {e}"))?;
            self.validate(&media["schema"], &v, "$")
                .map_err(|e| format!("{method} {t} {status}: {e}"))?;
        }
        Ok(())
    }

    /// Validates a request body against a component schema by name (to check examples).
    pub fn check_schema(&self, name: &str, v: &Value) -> Result<(), String> {
        let s = &self.doc["components"]["schemas"][name];
        if s.is_null() {
            return Err(format!("no schema {name}"));
        }
        self.validate(s, v, "$")
    }

    /// Validates `v` against `schema` (type, enum, properties, required,
    /// additionalProperties, items, min/maxItems, minimum/maximum, exclusiveMinimum,
    /// min/maxLength, $ref, anyOf/oneOf/allOf). `pattern` and `format` are not checked.
    pub fn validate(&self, schema: &Value, v: &Value, at: &str) -> Result<(), String> {
        let s = self.resolve(schema);
        if s.as_bool() == Some(true) || s.as_object().is_some_and(|o| o.is_empty()) {
            return Ok(());
        }
        if let Some(types) = s.get("type") {
            let list: Vec<&str> = match types {
                Value::String(t) => vec![t.as_str()],
                Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
                _ => vec![],
            };
            let ok = list.iter().any(|t| match *t {
                "null" => v.is_null(),
                "boolean" => v.is_boolean(),
                "string" => v.is_string(),
                "number" => v.is_number(),
                "integer" => v.is_i64() || v.is_u64(),
                "array" => v.is_array(),
                "object" => v.is_object(),
                _ => false,
            });
            if !ok {
                return Err(format!("{at}: {v} is not of type {types}"));
            }
        }
        if let Some(e) = s.get("enum").and_then(Value::as_array) {
            if !e.contains(v) {
                return Err(format!("{at}: {v} is not one of {e:?}"));
            }
        }
        if let Some(n) = v.as_f64() {
            if let Some(m) = s.get("minimum").and_then(Value::as_f64) {
                if n < m {
                    return Err(format!("{at}: {n} < minimum {m}"));
                }
            }
            if let Some(m) = s.get("maximum").and_then(Value::as_f64) {
                if n > m {
                    return Err(format!("{at}: {n} > maximum {m}"));
                }
            }
            if let Some(m) = s.get("exclusiveMinimum").and_then(Value::as_f64) {
                if n <= m {
                    return Err(format!("{at}: {n} <= exclusiveMinimum {m}"));
                }
            }
        }
        if let Some(st) = v.as_str() {
            let len = st.chars().count() as u64;
            if s.get("minLength")
                .and_then(Value::as_u64)
                .is_some_and(|m| len < m)
            {
                return Err(format!("{at}: string shorter than minLength"));
            }
            if s.get("maxLength")
                .and_then(Value::as_u64)
                .is_some_and(|m| len > m)
            {
                return Err(format!("{at}: string longer than maxLength"));
            }
        }
        if let Some(a) = v.as_array() {
            let n = a.len() as u64;
            if s.get("minItems")
                .and_then(Value::as_u64)
                .is_some_and(|m| n < m)
            {
                return Err(format!("{at}: fewer than minItems"));
            }
            if s.get("maxItems")
                .and_then(Value::as_u64)
                .is_some_and(|m| n > m)
            {
                return Err(format!("{at}: more than maxItems"));
            }
            if let Some(items) = s.get("items") {
                for (i, x) in a.iter().enumerate() {
                    self.validate(items, x, &format!("{at}[{i}]"))?;
                }
            }
        }
        if let Some(o) = v.as_object() {
            let props = s.get("properties").and_then(Value::as_object);
            if let Some(req) = s.get("required").and_then(Value::as_array) {
                for r in req.iter().filter_map(Value::as_str) {
                    if !o.contains_key(r) {
                        return Err(format!("{at}: required property '{r}' is missing"));
                    }
                }
            }
            for (k, x) in o {
                match props.and_then(|p| p.get(k)) {
                    Some(ps) => self.validate(ps, x, &format!("{at}.{k}"))?,
                    None => match s.get("additionalProperties") {
                        Some(Value::Bool(false)) => {
                            return Err(format!("{at}: property '{k}' is not in the schema"))
                        }
                        Some(ap @ Value::Object(_)) => {
                            self.validate(ap, x, &format!("{at}.{k}"))?
                        }
                        _ => {}
                    },
                }
            }
        }
        if let Some(all) = s.get("allOf").and_then(Value::as_array) {
            for sub in all {
                self.validate(sub, v, at)?;
            }
        }
        for key in ["anyOf", "oneOf"] {
            if let Some(any) = s.get(key).and_then(Value::as_array) {
                let n = any
                    .iter()
                    .filter(|sub| self.validate(sub, v, at).is_ok())
                    .count();
                if n == 0 || (key == "oneOf" && n > 1) {
                    return Err(format!("{at}: {key} matched {n} schemas"));
                }
            }
        }
        Ok(())
    }
}

/// An HTTP answer read off a socket.
pub struct RawResponse {
    /// Status code.
    pub status: u16,
    /// Headers, names lowercase.
    pub headers: Vec<(String, String)>,
    /// Body (de-chunked).
    pub body: Vec<u8>,
}

impl RawResponse {
    /// A header value by lowercase name.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
    /// The body as JSON.
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or(Value::Null)
    }
}

/// One HTTP/1.1 request over a fresh TCP connection (`Connection: close`).
pub async fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> std::io::Result<RawResponse> {
    let mut s = tokio::net::TcpStream::connect(addr).await?;
    let mut req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        req.push_str(&format!("{k}: {v}\r\n"));
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).await?;
    s.write_all(body).await?;
    let mut buf = Vec::new();
    s.read_to_end(&mut buf).await?;
    parse_response(&buf)
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidData, "bad HTTP response"))
}

fn parse_response(buf: &[u8]) -> Option<RawResponse> {
    let end = buf.windows(4).position(|w| w == b"\r\n\r\n")?;
    let head = std::str::from_utf8(&buf[..end]).ok()?;
    let mut lines = head.split("\r\n");
    let status: u16 = lines.next()?.split(' ').nth(1)?.parse().ok()?;
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let raw = &buf[end + 4..];
    let chunked = headers
        .iter()
        .any(|(k, v)| k == "transfer-encoding" && v.contains("chunked"));
    let body = if chunked {
        let mut out = Vec::new();
        let mut rest = raw;
        loop {
            let nl = rest.windows(2).position(|w| w == b"\r\n")?;
            let size =
                usize::from_str_radix(std::str::from_utf8(&rest[..nl]).ok()?.trim(), 16).ok()?;
            rest = &rest[nl + 2..];
            if size == 0 {
                break;
            }
            out.extend_from_slice(rest.get(..size)?);
            rest = rest.get(size + 2..)?;
        }
        out
    } else {
        raw.to_vec()
    };
    Some(RawResponse {
        status,
        headers,
        body,
    })
}

/// A synthetic JSON batch of `n` measurements (201 samples at 5 mm) from `seed`, ids `prefix-i`.
pub fn json_batch(prefix: &str, n: usize, seed: u64) -> Value {
    let mut g = weldforce::synth::WeldGenerator::new(seed);
    let items: Vec<Value> = (0..n)
        .map(|i| {
            let p = g.next_profile();
            serde_json::json!({
                "measurement_id": format!("{prefix}-{i}"),
                "weld_id": format!("{prefix}-w{}", i),
                "measured_at": "2026-03-01T10:00:00Z",
                "position_km": 10.0 + i as f64 * 0.05,
                "rail_side": if i % 2 == 0 { "left" } else { "right" },
                "sample_interval_mm": p.dx_mm,
                "heights_mm": p.z_mm,
            })
        })
        .collect();
    serde_json::json!({ "measurements": items })
}

/// An answer from the in-process router.
pub struct Resp {
    /// Status code.
    pub status: u16,
    /// Response headers.
    pub headers: HeaderMap,
    /// Collected body.
    pub body: Vec<u8>,
}

impl Resp {
    /// The body as JSON (`Null` if it is not JSON).
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or(Value::Null)
    }
    /// A header value as text.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }
    /// The first 600 characters of the body, for failure messages.
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body)
            .chars()
            .take(600)
            .collect()
    }
}

/// A fresh migrated service in a temp dir, driven in-process through `oneshot`.
pub struct App {
    _dir: TempDir,
    /// The service state (database pool etc.).
    pub state: AppState,
    /// The router under test.
    pub app: Router,
    /// Its database (`--database` value).
    pub database: Database,
    /// openapi.yaml, to check answers against.
    pub spec: Spec,
    /// An admin token.
    pub admin: String,
    /// An ingest token.
    pub ingest: String,
    /// A read token.
    pub read: String,
}

impl App {
    /// A service with the default test configuration.
    pub async fn new() -> App {
        Self::with(|_| {}).await
    }

    /// A service with the test configuration adjusted by `adjust`.
    pub async fn with(adjust: impl FnOnce(&mut ServiceConfig)) -> App {
        let dir = tempfile::tempdir().unwrap();
        let database = test_database(dir.path(), "t.db").await;
        let state = api::test_state_with(database.clone(), adjust)
            .await
            .unwrap();
        let admin = api::create_token(&state, Scope::Admin).await.unwrap();
        let ingest = api::create_token(&state, Scope::Ingest).await.unwrap();
        let read = api::create_token(&state, Scope::Read).await.unwrap();
        App {
            app: weldforce::web::router(state.clone()),
            database,
            _dir: dir,
            state,
            spec: Spec::load(),
            admin,
            ingest,
            read,
        }
    }

    /// The database file of this service (SQLite suites only).
    pub fn db_path(&self) -> std::path::PathBuf {
        self._dir.path().join("t.db")
    }

    /// True when this service runs on PostgreSQL (`WELDFORCE_TEST_BACKEND=postgres`).
    pub fn on_postgres(&self) -> bool {
        self.database.is_postgres()
    }

    /// Sends a request as is; the answer is not checked.
    pub async fn send(
        &self,
        method: &str,
        path: &str,
        token: Option<&str>,
        content_type: Option<&str>,
        body: Vec<u8>,
        extra: &[(&str, HeaderValue)],
    ) -> Resp {
        let mut b = Request::builder().method(method).uri(path);
        if let Some(t) = token {
            b = b.header("authorization", format!("Bearer {t}"));
        }
        if let Some(ct) = content_type {
            b = b.header("content-type", ct);
        }
        for (k, v) in extra {
            b = b.header(*k, v.clone());
        }
        let resp = self
            .app
            .clone()
            .oneshot(b.body(Body::from(body)).unwrap())
            .await
            .unwrap();
        let status = resp.status().as_u16();
        let headers = resp.headers().clone();
        let body = resp
            .into_body()
            .collect()
            .await
            .unwrap()
            .to_bytes()
            .to_vec();
        Resp {
            status,
            headers,
            body,
        }
    }

    /// Like [`App::send`] with text header values; the answer is not checked.
    pub async fn req_unchecked(
        &self,
        method: &str,
        path: &str,
        token: Option<&str>,
        content_type: Option<&str>,
        body: Vec<u8>,
        extra: &[(&str, &str)],
    ) -> Resp {
        let extra: Vec<(&str, HeaderValue)> = extra
            .iter()
            .map(|(k, v)| (*k, HeaderValue::from_str(v).unwrap()))
            .collect();
        self.send(method, path, token, content_type, body, &extra)
            .await
    }

    /// Sends a request and checks the answer against openapi.yaml (and that it is no 500).
    pub async fn req(
        &self,
        method: &str,
        path: &str,
        token: Option<&str>,
        content_type: Option<&str>,
        body: Vec<u8>,
    ) -> Resp {
        let r = self
            .send(method, path, token, content_type, body, &[])
            .await;
        if let Err(e) =
            self.spec
                .check_response(method, path, r.status, r.header("content-type"), &r.body)
        {
            panic!(
                "{method} {path} -> {}: {e}\n{}",
                r.status,
                String::from_utf8_lossy(&r.body)
            );
        }
        assert!(r.status != 500, "{method} {path} gave 500");
        r
    }

    /// A checked GET.
    pub async fn get(&self, path: &str, token: Option<&str>) -> Resp {
        self.req("GET", path, token, None, vec![]).await
    }

    /// A checked request with a JSON body.
    pub async fn json(&self, method: &str, path: &str, token: Option<&str>, v: &Value) -> Resp {
        self.req(
            method,
            path,
            token,
            Some("application/json"),
            serde_json::to_vec(v).unwrap(),
        )
        .await
    }
}

/// Stops a child process: SIGTERM with up to `grace` to exit, then SIGKILL; always reaped.
pub fn stop_child(child: &mut std::process::Child, grace: std::time::Duration) {
    let graceful = std::process::Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    let deadline = std::time::Instant::now()
        + if graceful {
            grace
        } else {
            std::time::Duration::ZERO
        };
    while std::time::Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// Creates a token of `scope` in the database at `db` (a file path or a postgres:// URL)
/// with `weldforce token create`.
pub fn cli_token(db: impl AsRef<std::ffi::OsStr>, scope: &str) -> String {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_weldforce"))
        .args(["token", "create", "--scope", scope, "--database"])
        .arg(db.as_ref())
        .env_remove("WELDFORCE_DATABASE")
        .output()
        .expect("run token create");
    assert!(
        out.status.success(),
        "token create: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// A service on a real TCP socket (127.0.0.1, port 0) behind the production edge
/// ([`weldforce::api::server::serve_listener`]: timeouts, connection and upload caps).
pub struct LiveApp {
    /// The service (state, router, tokens) it serves.
    pub app: App,
    /// Where it listens.
    pub addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    /// The accept loop; it ends after [`LiveApp::shutdown`] once every connection has closed.
    pub server: tokio::task::JoinHandle<()>,
}

impl LiveApp {
    /// Starts a service with the test configuration adjusted by `adjust`.
    pub async fn start(adjust: impl FnOnce(&mut ServiceConfig)) -> LiveApp {
        let app = App::with(adjust).await;
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(api::server::serve_listener(
            listener,
            app.app.clone(),
            app.state.config.edge.clone(),
            async move {
                let _ = rx.await;
            },
        ));
        LiveApp {
            app,
            addr,
            stop: Some(tx),
            server,
        }
    }

    /// Signals a graceful shutdown (stop accepting, drain); await [`LiveApp::server`] to see it end.
    pub fn shutdown(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }
}

/// The maintenance list's query before migration 0004 (src/store/welds.rs then): the
/// reference the `welds` table is checked against (tests/welds_table.rs, benches/maintenance.rs).
/// With the columns of migration 0007, derived independently here: the contact law of the
/// result with the largest force (a lookup, ties to Hertz) and the longest loss time.
pub fn old_maintenance_list_sql(col: &str, desc: bool) -> String {
    format!(
        "WITH latest AS (
            SELECT measurement_id, weld_id, measured_at, position_km, rail_side,
                   max_abs_inclination_25mm_mrad, computed_at,
                   json_array_length(warnings) AS warnings_count,
                   COUNT(*) OVER (PARTITION BY weld_id) AS measurement_count,
                   ROW_NUMBER() OVER (PARTITION BY weld_id ORDER BY measured_at DESC, measurement_id DESC) AS rn
            FROM measurements WHERE section_id = ?1
        ), rows AS (
            SELECT l.weld_id, l.measurement_id, l.measured_at, l.position_km, l.rail_side,
                   l.measurement_count, l.max_abs_inclination_25mm_mrad, l.computed_at,
                   l.warnings_count, MAX(r.max_abs_force_kn) AS max_abs_force_kn, MAX(r.daf) AS daf, MAX(r.qi) AS qi,
                   MAX(r.contact_loss) AS contact_loss,
                   (SELECT x.contact_model FROM results x
                     WHERE x.measurement_id = l.measurement_id AND x.speed_kmh = ?2
                     ORDER BY x.max_abs_force_kn DESC, x.contact_model = 'hertz' DESC LIMIT 1)
                     AS contact_model,
                   MAX(r.contact_loss_ms) AS contact_loss_ms
            FROM latest l
            LEFT JOIN results r ON r.measurement_id = l.measurement_id AND r.speed_kmh = ?2
            WHERE l.rn = 1
            GROUP BY l.measurement_id
        )
        SELECT * FROM rows
        WHERE (?3 IS NULL OR qi > ?3) AND (?4 IS NULL OR max_abs_force_kn > ?4)
          AND (?5 IS NULL OR contact_loss = ?5)
        ORDER BY {col} {dir} NULLS LAST, weld_id ASC
        LIMIT ?6 OFFSET ?7",
        dir = if desc { "DESC" } else { "ASC" },
    )
}

/// A service on a real socket with its workers; every answer checked against openapi.yaml.
pub struct Live {
    /// The service.
    pub live: LiveApp,
    /// Its workers, while running.
    pub workers: Option<weldforce::jobs::WorkerHandle>,
}

impl Live {
    pub async fn start(adjust: impl FnOnce(&mut ServiceConfig)) -> Live {
        let live = LiveApp::start(adjust).await;
        let workers = Some(weldforce::jobs::start_workers(&live.app.state));
        Live { live, workers }
    }

    pub async fn stop_workers(&mut self) {
        if let Some(w) = self.workers.take() {
            w.shutdown(Duration::from_secs(30)).await;
        }
    }

    pub fn start_workers(&mut self) {
        self.workers = Some(weldforce::jobs::start_workers(&self.live.app.state));
    }

    pub fn admin(&self) -> String {
        self.live.app.admin.clone()
    }

    pub fn read(&self) -> String {
        self.live.app.read.clone()
    }

    /// One request over TCP; the answer is checked against openapi.yaml and is never a 500.
    pub async fn raw(
        &self,
        method: &str,
        path: &str,
        token: &str,
        body: Option<&Value>,
    ) -> RawResponse {
        let auth = format!("Bearer {token}");
        let mut headers = vec![("Authorization", auth.as_str())];
        if body.is_some() {
            headers.push(("Content-Type", "application/json"));
        }
        let bytes = body.map_or_else(Vec::new, |v| serde_json::to_vec(v).unwrap());
        let r = http(self.live.addr, method, path, &headers, &bytes)
            .await
            .unwrap();
        assert_ne!(r.status, 500, "{method} {path}");
        if path.starts_with("/api/") {
            if let Err(e) = self.live.app.spec.check_response(
                method,
                path,
                r.status,
                r.header("content-type"),
                &r.body,
            ) {
                panic!(
                    "{method} {path} -> {}: {e}\n{}",
                    r.status,
                    String::from_utf8_lossy(&r.body)
                );
            }
        }
        r
    }

    /// A request that must succeed; its JSON.
    pub async fn ok(&self, method: &str, path: &str, token: &str, body: Option<&Value>) -> Value {
        let r = self.raw(method, path, token, body).await;
        assert!(
            (200..300).contains(&r.status),
            "{method} {path} -> {}: {}",
            r.status,
            String::from_utf8_lossy(&r.body)
        );
        r.json()
    }

    pub async fn get(&self, path: &str) -> Value {
        self.ok("GET", path, &self.read(), None).await
    }

    pub async fn text(&self, path: &str) -> String {
        let r = self.raw("GET", path, &self.read(), None).await;
        assert_eq!(r.status, 200, "{path}");
        String::from_utf8(r.body).unwrap()
    }

    pub async fn wait_job(&self, job_id: &str) {
        let start = Instant::now();
        loop {
            let j = self.get(&format!("/api/v1/jobs/{job_id}")).await;
            if j["status"] == "succeeded" {
                return;
            }
            assert_ne!(j["status"], "failed", "{j}");
            assert!(
                start.elapsed() < Duration::from_secs(300),
                "job did not finish: {j}"
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

/// Heights of a 1 m record at 5 mm with a 40 mm wide dip of `depth_mm` in the middle: every
/// slope, the QI and (linearly) the forces scale with the depth.
pub fn dip(depth_mm: f64) -> Vec<f64> {
    (0..201)
        .map(|i| {
            let x = i as f64 * 5.0;
            if (480.0..520.0).contains(&x) {
                -depth_mm
            } else {
                0.0
            }
        })
        .collect()
}

/// The weld ids of a dashboard page's maintenance list, in table order (`<tr data-weld="…">`).
pub fn table_welds(html: &str) -> Vec<String> {
    html.split("<tr data-weld=\"")
        .skip(1)
        .filter_map(|p| p.split('"').next())
        .map(str::to_string)
        .collect()
}

/// The `href` of the first element carrying `marker` (an attribute such as `id="export-csv"`),
/// unescaped, without its fragment.
pub fn href_with(html: &str, marker: &str) -> Option<String> {
    let at = html.find(marker)?;
    let tag = &html[html[..at].rfind('<')?..at + html[at..].find('>')?];
    let h = tag.split("href=\"").nth(1)?.split('"').next()?;
    Some(h.replace("&amp;", "&").split('#').next()?.to_string())
}
