//! Dashboard sessions over real HTTP (issue 8, part E): the cookie carries a server-side
//! session id, never the token, and is no bearer token; sign-out and token revocation end
//! sessions; expired sessions are refused; the one-time sign-in code and every secret stay out
//! of the log (captured by a tracing subscriber writing into a buffer).

mod common;

use common::{http, App, RawResponse};
use std::io::Write;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;
use weldforce::store::sessions;

// ---------------------------------------------------------------------------------------------
// Log capture: one global subscriber for this test binary, writing every event into a buffer.

#[derive(Clone, Default)]
struct LogBuffer(Arc<Mutex<Vec<u8>>>);

impl Write for LogBuffer {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if let Ok(mut b) = self.0.lock() {
            b.extend_from_slice(buf);
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Everything logged so far by any test of this binary (TRACE level, every target).
fn captured_log() -> String {
    static LOG: OnceLock<LogBuffer> = OnceLock::new();
    let buf = LOG.get_or_init(|| {
        let buf = LogBuffer::default();
        let writer = buf.clone();
        let _ = tracing_subscriber::fmt()
            .with_max_level(tracing::Level::TRACE)
            .with_ansi(false)
            .with_writer(move || writer.clone())
            .try_init();
        buf
    });
    String::from_utf8_lossy(&buf.0.lock().map(|b| b.clone()).unwrap_or_default()).into_owned()
}

/// Held by the tests that make one-time links: the code registry is one per process, and the
/// bound test floods it, which may evict another test's pending code.
static LINKS: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

// ---------------------------------------------------------------------------------------------
// A service on a loopback port

struct Served {
    app: App,
    addr: SocketAddr,
    _server: tokio::task::JoinHandle<()>,
}

async fn serve() -> Served {
    captured_log();
    let app = App::new().await;
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let router = app.app.clone();
    let server = tokio::spawn(async move {
        let _ = axum::serve(listener, router).await;
    });
    Served {
        app,
        addr,
        _server: server,
    }
}

impl Served {
    async fn get(&self, path: &str, headers: &[(&str, &str)]) -> RawResponse {
        http(self.addr, "GET", path, headers, b"").await.unwrap()
    }

    /// GET with the dashboard cookie `weldforce_token=<value>`.
    async fn get_with_cookie(&self, path: &str, value: &str) -> RawResponse {
        let c = format!("weldforce_token={value}");
        self.get(path, &[("cookie", &c)]).await
    }

    /// Posts the sign-in form with `token` from this site's own origin.
    async fn sign_in_form(&self, token: &str) -> RawResponse {
        let body = format!("token={token}&next=%2Fdashboard");
        let origin = format!("http://{}", self.addr);
        http(
            self.addr,
            "POST",
            "/dashboard/sign-in",
            &[
                ("content-type", "application/x-www-form-urlencoded"),
                ("origin", &origin),
            ],
            body.as_bytes(),
        )
        .await
        .unwrap()
    }

    /// Signs in with the form and returns the session id of the cookie.
    async fn session(&self, token: &str) -> String {
        let r = self.sign_in_form(token).await;
        assert_eq!(r.status, 303, "{}", String::from_utf8_lossy(&r.body));
        cookie_value(&r).expect("a session cookie")
    }

    async fn token_id_of(&self, token: &str) -> String {
        token.split('_').nth(1).unwrap().to_string()
    }
}

/// The value of the `weldforce_token` cookie set by an answer.
fn cookie_value(r: &RawResponse) -> Option<String> {
    let set = r.header("set-cookie")?;
    let v = set.strip_prefix("weldforce_token=")?.split(';').next()?;
    Some(v.to_string())
}

fn is_sign_in_redirect(r: &RawResponse) -> bool {
    r.status == 303
        && r.header("location")
            .is_some_and(|l| l.starts_with("/dashboard/sign-in"))
}

// ---------------------------------------------------------------------------------------------

#[tokio::test]
async fn the_session_cookie_is_not_the_token_and_no_bearer_token() {
    let s = serve().await;
    let read = s.app.read.clone();
    let r = s.sign_in_form(&read).await;
    assert_eq!(r.status, 303);
    assert_eq!(r.header("location"), Some("/dashboard"));
    let set = r.header("set-cookie").unwrap().to_string();
    assert!(set.contains("HttpOnly") && set.contains("SameSite=Strict") && set.contains("Path=/"));
    assert!(!set.contains("Secure"), "plain http: no Secure flag");
    assert!(!set.contains(&read), "{set}");
    let sid = cookie_value(&r).unwrap();
    assert_ne!(sid, read);
    assert_eq!(sid.len(), 64);
    assert!(!sid.contains(read.split('_').nth(2).unwrap()));

    // The cookie reads pages and the API...
    let page = s.get_with_cookie("/dashboard", &sid).await;
    assert_eq!(page.status, 200);
    assert!(String::from_utf8_lossy(&page.body).contains("sign-out"));
    assert_eq!(
        s.get_with_cookie("/api/v1/sections", &sid).await.status,
        200
    );
    // ...but is no bearer token,
    let bearer = format!("Bearer {sid}");
    let r = s
        .get("/api/v1/sections", &[("authorization", &bearer)])
        .await;
    assert_eq!(r.status, 401);
    // and never authorises a write.
    let admin_sid = s.session(&s.app.admin.clone()).await;
    let c = format!("weldforce_token={admin_sid}");
    let body = br#"{"section_id":"X","name":"x","line_speed_kmh":80}"#;
    let r = http(
        s.addr,
        "POST",
        "/api/v1/sections",
        &[("cookie", &c), ("content-type", "application/json")],
        body,
    )
    .await
    .unwrap();
    assert_eq!(r.status, 401);

    // The database keeps only hashes: neither the session id nor the token appears in it.
    let rows: Vec<(Vec<u8>, String, String)> = s
        .app
        .state
        .db
        .fetch_all_as("SELECT session_sha256, token_id, scope FROM sessions")
        .await
        .unwrap();
    assert_eq!(rows.len(), 2);
    for (hash, token_id, scope) in &rows {
        assert_eq!(hash.len(), 32);
        assert!(!String::from_utf8_lossy(hash).contains(&sid));
        assert!(
            ["read", "admin"].contains(&scope.as_str()),
            "{token_id} {scope}"
        );
    }
}

#[tokio::test]
async fn a_raw_token_in_the_cookie_is_refused_and_cleared() {
    let s = serve().await;
    let read = s.app.read.clone();
    // The form of earlier versions: the token itself in the cookie.
    let r = s.get_with_cookie("/api/v1/sections", &read).await;
    assert_eq!(r.status, 401);
    let r = s.get_with_cookie("/dashboard", &read).await;
    assert!(is_sign_in_redirect(&r));
    assert!(r
        .header("set-cookie")
        .is_some_and(|c| c.contains("Max-Age=0")));
    // An ingest token cannot start a session at all.
    let ingest = s.app.ingest.clone();
    assert_eq!(s.sign_in_form(&ingest).await.status, 403);
    assert_eq!(sessions::count(&s.app.state.db).await.unwrap(), 0);
}

#[tokio::test]
async fn sign_out_ends_the_session_on_the_server() {
    let s = serve().await;
    let sid = s.session(&s.app.read.clone()).await;
    let other = s.session(&s.app.read.clone()).await;
    assert_eq!(s.get_with_cookie("/dashboard", &sid).await.status, 200);
    let c = format!("weldforce_token={sid}");
    // Cross-site sign-out is refused and ends nothing.
    let r = http(
        s.addr,
        "POST",
        "/dashboard/sign-out",
        &[("cookie", &c), ("origin", "http://evil.example")],
        b"",
    )
    .await
    .unwrap();
    assert_eq!(r.status, 403);
    assert_eq!(s.get_with_cookie("/dashboard", &sid).await.status, 200);
    let r = http(
        s.addr,
        "POST",
        "/dashboard/sign-out",
        &[("cookie", &c)],
        b"",
    )
    .await
    .unwrap();
    assert_eq!(r.status, 303);
    assert!(r
        .header("set-cookie")
        .is_some_and(|c| c.contains("Max-Age=0")));
    // A copy of the cookie no longer works anywhere.
    assert!(is_sign_in_redirect(
        &s.get_with_cookie("/dashboard", &sid).await
    ));
    assert_eq!(
        s.get_with_cookie("/api/v1/sections", &sid).await.status,
        401
    );
    // Another session of the same token is not affected.
    assert_eq!(s.get_with_cookie("/dashboard", &other).await.status, 200);
}

#[tokio::test]
async fn signing_in_again_replaces_the_browser_session() {
    let s = serve().await;
    let read = s.app.read.clone();
    let first = s.session(&read).await;
    let body = format!("token={read}&next=%2Fdashboard");
    let c = format!("weldforce_token={first}");
    let r = http(
        s.addr,
        "POST",
        "/dashboard/sign-in",
        &[
            ("content-type", "application/x-www-form-urlencoded"),
            ("cookie", &c),
        ],
        body.as_bytes(),
    )
    .await
    .unwrap();
    assert_eq!(r.status, 303);
    let second = cookie_value(&r).unwrap();
    assert_ne!(first, second);
    assert_eq!(
        s.get_with_cookie("/api/v1/sections", &first).await.status,
        401
    );
    assert_eq!(
        s.get_with_cookie("/api/v1/sections", &second).await.status,
        200
    );
    assert_eq!(sessions::count(&s.app.state.db).await.unwrap(), 1);
}

#[tokio::test]
async fn revoking_the_token_ends_its_sessions() {
    let _links = LINKS.lock().await;
    let s = serve().await;
    let read = s.app.read.clone();
    let a = s.session(&read).await;
    // A second session through the one-time link.
    let link = weldforce::dashboard::one_time_link(&s.app.state, &read, Duration::from_secs(60))
        .await
        .unwrap();
    let r = s.get(&link, &[]).await;
    assert_eq!(r.status, 303);
    let b = cookie_value(&r).unwrap();
    assert_ne!(a, b);
    // A session of another token.
    let admin = s.app.admin.clone();
    let other = s.session(&admin).await;
    for sid in [&a, &b, &other] {
        assert_eq!(s.get_with_cookie("/api/v1/sections", sid).await.status, 200);
    }
    let id = s.token_id_of(&read).await;
    let bearer = format!("Bearer {admin}");
    let r = http(
        s.addr,
        "DELETE",
        &format!("/api/v1/tokens/{id}"),
        &[("authorization", &bearer)],
        b"",
    )
    .await
    .unwrap();
    assert_eq!(r.status, 204);
    for sid in [&a, &b] {
        assert_eq!(s.get_with_cookie("/api/v1/sections", sid).await.status, 401);
        assert!(is_sign_in_redirect(
            &s.get_with_cookie("/dashboard", sid).await
        ));
    }
    assert_eq!(
        s.get_with_cookie("/api/v1/sections", &other).await.status,
        200
    );
    // The rows are gone, not merely refused.
    assert_eq!(sessions::count(&s.app.state.db).await.unwrap(), 1);
    // A link made before the revocation no longer signs in.
    let link = weldforce::dashboard::one_time_link(&s.app.state, &read, Duration::from_secs(60))
        .await
        .unwrap();
    let r = s.get(&link, &[]).await;
    assert_eq!(r.status, 401);
    assert!(r.header("set-cookie").is_none());
}

#[tokio::test]
async fn an_expired_session_is_refused_and_purged() {
    let s = serve().await;
    let read = s.app.read.clone();
    let sid = s.session(&read).await;
    assert_eq!(
        s.get_with_cookie("/api/v1/sections", &sid).await.status,
        200
    );
    s.app
        .state
        .db
        .execute_sql(&format!(
            "UPDATE sessions SET expires_at = {}",
            weldforce::store::now_unix() - 1
        ))
        .await
        .unwrap();
    assert_eq!(
        s.get_with_cookie("/api/v1/sections", &sid).await.status,
        401
    );
    let r = s.get_with_cookie("/dashboard", &sid).await;
    assert!(is_sign_in_redirect(&r));
    assert!(r
        .header("set-cookie")
        .is_some_and(|c| c.contains("Max-Age=0")));
    // The next sign-in cleans the expired row up.
    let fresh = s.session(&read).await;
    assert_eq!(sessions::count(&s.app.state.db).await.unwrap(), 1);
    assert_eq!(
        s.get_with_cookie("/api/v1/sections", &fresh).await.status,
        200
    );
}

#[tokio::test]
async fn sessions_and_codes_are_bounded() {
    let _links = LINKS.lock().await;
    let s = serve().await;
    let read = s.app.read.clone();
    let n = sessions::MAX_SESSIONS_PER_TOKEN as usize + 6;
    let mut last = String::new();
    for _ in 0..n {
        last = s.session(&read).await;
    }
    assert_eq!(
        sessions::count(&s.app.state.db).await.unwrap(),
        sessions::MAX_SESSIONS_PER_TOKEN
    );
    assert_eq!(s.get_with_cookie("/dashboard", &last).await.status, 200);
    // Far more one-time links than the bound: the newest still works.
    let mut link = String::new();
    for _ in 0..weldforce::dashboard::MAX_PENDING_SIGN_IN_CODES * 3 {
        link = weldforce::dashboard::one_time_link(&s.app.state, &read, Duration::from_secs(60))
            .await
            .unwrap();
    }
    assert_eq!(s.get(&link, &[]).await.status, 303);
}

#[tokio::test]
async fn the_sign_in_code_and_secrets_never_reach_the_log() {
    let _links = LINKS.lock().await;
    let s = serve().await;
    let read = s.app.read.clone();
    let admin = s.app.admin.clone();
    let link = weldforce::dashboard::one_time_link(&s.app.state, &read, Duration::from_secs(60))
        .await
        .unwrap();
    let code = link.rsplit('/').next().unwrap().to_string();
    // The link signs in once, then answers 404.
    let r = s.get(&link, &[]).await;
    assert_eq!(r.status, 303);
    assert_eq!(r.header("referrer-policy"), Some("no-referrer"));
    let sid = cookie_value(&r).unwrap();
    assert_eq!(s.get(&link, &[]).await.status, 404);
    // A wrong code is redacted just the same.
    let wrong = format!("/dashboard/sign-in/{}", "0f".repeat(24));
    assert_eq!(s.get(&wrong, &[]).await.status, 404);
    // Secrets in every place a careless client might put them.
    let bearer = format!("Bearer {admin}");
    s.get("/api/v1/tokens", &[("authorization", &bearer)]).await;
    s.get_with_cookie("/dashboard", &sid).await;
    s.get(&format!("/api/v1/sections?token={read}&next=x"), &[])
        .await;
    s.get(
        &format!("/api/v1/measurements/{read}"),
        &[("authorization", &bearer)],
    )
    .await;
    s.get(&format!("/dashboard/sections/{admin}"), &[]).await;
    s.get("/healthz", &[("x-request-id", &admin)]).await;
    s.sign_in_form(&read).await;
    s.sign_in_form(&format!("{read}x")).await;
    let form_sid = s.session(&read).await;

    // Request lines are flushed by the time the answers arrived; give the writer a moment.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let log = captured_log();
    assert!(
        log.contains("/dashboard/sign-in/[redacted]"),
        "the request log has the redacted path: {}",
        &log[..log.len().min(2000)]
    );
    assert!(log.contains("/api/v1/measurements/[redacted]"));
    let secrets = [
        ("sign-in code", code.as_str()),
        ("read token", read.as_str()),
        ("admin token", admin.as_str()),
        ("session id", sid.as_str()),
        ("session id of the form", form_sid.as_str()),
        ("read token secret", read.rsplit('_').next().unwrap()),
        ("admin token secret", admin.rsplit('_').next().unwrap()),
    ];
    for (what, secret) in secrets {
        assert!(!log.contains(secret), "the {what} is in the log");
    }
    assert!(
        !log.contains(&"0f".repeat(24)),
        "a wrong code is in the log"
    );
}

// ---------------------------------------------------------------------------------------------
// openapi.yaml (part E owns it): its own answer and the 503s of the caps

#[tokio::test]
async fn openapi_describes_its_own_answer_and_the_503s() {
    let s = serve().await;
    let r = s.get("/openapi.yaml", &[]).await;
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("application/yaml"));
    // A schema-aware validator parses the YAML, then checks it against the declared schema.
    let served: serde_json::Value =
        serde_norway::from_slice(&r.body).expect("the served document is YAML");
    let spec = &s.app.spec;
    let media = &spec.doc["paths"]["/openapi.yaml"]["get"]["responses"]["200"]["content"]
        ["application/yaml"];
    assert!(media.is_object(), "application/yaml is documented");
    spec.validate(&media["schema"], &served, "$")
        .expect("the served document matches its schema");
    assert_eq!(served["openapi"].as_str().map(|v| &v[..4]), Some("3.1."));

    // Every operation but liveness may meet the connection cap: 503 with Retry-After.
    let resolve = |v: &serde_json::Value| -> serde_json::Value {
        let mut cur = v.clone();
        while let Some(r) = cur.get("$ref").and_then(|r| r.as_str()).map(str::to_string) {
            let mut d = &spec.doc;
            for part in r.trim_start_matches("#/").split('/') {
                d = &d[part];
            }
            cur = d.clone();
        }
        cur
    };
    let mut checked = 0;
    for (path, ops) in spec.doc["paths"].as_object().unwrap() {
        for (method, op) in ops.as_object().unwrap() {
            if !["get", "post", "patch", "delete", "put"].contains(&method.as_str())
                || path == "/healthz"
            {
                continue;
            }
            let r503 = resolve(&op["responses"]["503"]);
            assert!(r503.is_object(), "{method} {path}: 503 documented");
            assert!(
                resolve(&r503["headers"]["Retry-After"]).is_object(),
                "{method} {path}: 503 has Retry-After"
            );
            assert!(
                r503["content"]["application/problem+json"].is_object(),
                "{method} {path}: 503 is problem+json"
            );
            checked += 1;
        }
    }
    assert!(checked > 20, "{checked} operations");
    // The history's cap on points × samples is a documented 422.
    let h = resolve(
        &spec.doc["paths"]["/api/v1/measurements/{measurement_id}/history"]["get"]["responses"]
            ["422"],
    );
    assert!(h["description"]
        .as_str()
        .is_some_and(|d| d.contains("points × samples")));
}
