//! HTML scaffolding of the dashboard: the page layout, the stylesheet and the small script,
//! number formatting and table helpers. Pages are complete without JavaScript.

use super::svg::escape;
use std::fmt::Write as _;

/// Path prefix of every dashboard page.
pub const BASE: &str = "/dashboard";
/// Path of the stylesheet.
pub const CSS_PATH: &str = "/dashboard/assets/style.css";
/// Path of the convenience script.
pub const JS_PATH: &str = "/dashboard/assets/app.js";

/// Content-Security-Policy of every page: nothing from elsewhere, no inline script.
pub const CSP: &str =
    "default-src 'none'; style-src 'self'; script-src 'self'; img-src 'self' data:; \
                       form-action 'self'; frame-ancestors 'none'; base-uri 'none'";

/// The stylesheet (served from [`CSS_PATH`]).
pub const CSS: &str = r#"
:root { --fg:#1b1f24; --muted:#5b6570; --line:#d8dde3; --bg:#f6f7f9; --accent:#0072B2; --bad:#b00020; --warn:#a15c00; --ok:#1e7a46; }
* { box-sizing: border-box; }
body { margin:0; font: 14px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color:var(--fg); background:var(--bg); }
header { background:#102a43; color:#fff; padding:.6rem 1.2rem; display:flex; gap:1.2rem; align-items:center; flex-wrap:wrap; }
header a { color:#fff; text-decoration:none; }
header .brand { font-weight:700; font-size:1.1rem; letter-spacing:.02em; }
header nav { display:flex; gap:.9rem; flex-wrap:wrap; flex:1; }
header form { margin:0; }
header button { background:transparent; color:#fff; border:1px solid #8aa; border-radius:4px; padding:.2rem .6rem; cursor:pointer; }
main { max-width:1400px; margin:0 auto; padding:1rem 1.2rem 2rem; }
h1 { font-size:1.5rem; margin:.4rem 0 .2rem; }
h2 { font-size:1.15rem; margin:1.6rem 0 .5rem; border-bottom:1px solid var(--line); padding-bottom:.2rem; }
p.lead { color:var(--muted); margin-top:0; }
.cards { display:grid; grid-template-columns:repeat(auto-fill,minmax(190px,1fr)); gap:.8rem; margin:.8rem 0; }
.card { background:#fff; border:1px solid var(--line); border-radius:6px; padding:.6rem .8rem; }
.card .k { color:var(--muted); font-size:.8rem; }
.card .v { font-size:1.35rem; font-weight:600; }
.charts { display:grid; grid-template-columns:repeat(auto-fill,minmax(600px,1fr)); gap:1rem; }
figure { margin:0; background:#fff; border:1px solid var(--line); border-radius:6px; padding:.4rem; }
figure svg { width:100%; height:auto; display:block; }
figcaption { color:var(--muted); font-size:.8rem; padding:.2rem .4rem; }
table { border-collapse:collapse; background:#fff; border:1px solid var(--line); width:100%; margin:.4rem 0 1rem; }
th, td { padding:.3rem .55rem; border-bottom:1px solid var(--line); text-align:right; white-space:nowrap; }
th { background:#eef1f4; font-weight:600; position:sticky; top:0; }
td.l, th.l { text-align:left; }
tr:hover td { background:#f4f8fc; }
.scroll { overflow-x:auto; }
.bad { color:var(--bad); font-weight:600; }
.warn { color:var(--warn); font-weight:600; }
.ok { color:var(--ok); }
.muted { color:var(--muted); }
.flag { display:inline-block; padding:0 .35rem; border-radius:3px; font-size:.75rem; font-weight:600; }
.flag.bad { background:#fde7ea; }
.flag.warn { background:#fff1db; }
form.inline { display:flex; gap:.6rem; align-items:end; flex-wrap:wrap; background:#fff; border:1px solid var(--line); border-radius:6px; padding:.6rem .8rem; margin:.6rem 0; }
label { display:flex; flex-direction:column; font-size:.8rem; color:var(--muted); gap:.15rem; }
input, select { font:inherit; padding:.25rem .4rem; border:1px solid #b8c0c8; border-radius:4px; }
button.primary { font:inherit; background:var(--accent); color:#fff; border:0; border-radius:4px; padding:.35rem .9rem; cursor:pointer; }
.signin { max-width:460px; margin:3rem auto; background:#fff; border:1px solid var(--line); border-radius:8px; padding:1.2rem 1.4rem; }
.signin form { display:flex; flex-direction:column; gap:.7rem; }
.error { color:var(--bad); background:#fde7ea; border-radius:4px; padding:.4rem .6rem; }
.notice { background:#e8f1fb; border:1px solid #c4dbf3; border-radius:6px; padding:.5rem .8rem; }
footer { color:var(--muted); font-size:.8rem; text-align:center; padding:1rem; }
code { background:#eef1f4; padding:0 .25rem; border-radius:3px; }
"#;

/// The convenience script (served from [`JS_PATH`]): selects submit their form on change,
/// and script errors are shown on the page (the browser test looks for them).
pub const JS: &str = r#"
(function () {
  function report(msg) {
    var box = document.getElementById('js-errors');
    if (!box) { box = document.createElement('pre'); box.id = 'js-errors'; box.className = 'error'; document.body.appendChild(box); }
    box.textContent += msg + '\n';
  }
  window.addEventListener('error', function (e) { report('error: ' + e.message); });
  window.addEventListener('unhandledrejection', function (e) { report('rejection: ' + e.reason); });
  document.addEventListener('DOMContentLoaded', function () {
    var sel = document.querySelectorAll('select[data-autosubmit]');
    for (var i = 0; i < sel.length; i++) {
      sel[i].addEventListener('change', function (ev) { ev.target.form.submit(); });
    }
    document.documentElement.setAttribute('data-js', 'ok');
  });
})();
"#;

/// A navigation entry of the header.
pub struct NavItem {
    /// Link target.
    pub href: String,
    /// Link text.
    pub text: String,
}

/// Wraps a page body in the common layout. `signed_in` adds the sign-out button.
pub fn page(title: &str, nav: &[NavItem], signed_in: bool, body: &str) -> String {
    let mut out = String::with_capacity(body.len() + 2048);
    let _ = write!(
        out,
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{} · weldforce</title><link rel=\"stylesheet\" href=\"{CSS_PATH}\">\
         <script src=\"{JS_PATH}\" defer></script></head><body><header>\
         <a class=\"brand\" href=\"{BASE}\">weldforce</a><nav>",
        escape(title)
    );
    for n in nav {
        let _ = write!(
            out,
            "<a href=\"{}\">{}</a>",
            escape(&n.href),
            escape(&n.text)
        );
    }
    out.push_str("</nav>");
    if signed_in {
        let _ = write!(
            out,
            "<form method=\"post\" action=\"{BASE}/sign-out\"><button type=\"submit\">Sign out</button></form>"
        );
    }
    out.push_str("</header><main>");
    out.push_str(body);
    out.push_str(
        "</main><footer>Dynamic wheel–rail contact forces at rail welds after Steenbergen (2008). \
         Inclinations in mrad of the 5-point-smoothed 5 mm signal; forces are the dynamic component in kN.</footer></body></html>",
    );
    out
}

/// Formats a number with `digits` decimals; "–" when absent or not finite.
pub fn num(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}

/// Formats a share (0..1) as a percentage with one decimal.
pub fn pct(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{:.1} %", 100.0 * x),
        _ => "–".into(),
    }
}

/// Percent-encodes a path segment or query value (RFC 3986 unreserved kept).
pub fn url_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for b in s.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                out.push(b as char)
            }
            _ => {
                let _ = write!(out, "%{b:02X}");
            }
        }
    }
    out
}

/// Link to a section page.
pub fn section_href(section_id: &str) -> String {
    format!("{BASE}/sections/{}", url_encode(section_id))
}

/// Link to a weld page (latest measurement unless one is named).
pub fn weld_href(section_id: &str, weld_id: &str) -> String {
    format!(
        "{BASE}/sections/{}/welds/{}",
        url_encode(section_id),
        url_encode(weld_id)
    )
}

/// A figure with a caption around an SVG chart.
pub fn figure(svg: &str, caption: &str) -> String {
    format!(
        "<figure>{svg}<figcaption>{}</figcaption></figure>",
        escape(caption)
    )
}

/// Summary cards: (label, value) pairs.
pub fn cards(items: &[(&str, String)]) -> String {
    let mut out = String::from("<div class=\"cards\">");
    for (k, v) in items {
        let _ = write!(
            out,
            "<div class=\"card\"><div class=\"k\">{}</div><div class=\"v\">{}</div></div>",
            escape(k),
            escape(v)
        );
    }
    out.push_str("</div>");
    out
}

/// A QI value, marked when above 1 (the weld fails the standard).
pub fn qi_cell(qi: Option<f64>) -> String {
    match qi {
        Some(q) if q.is_finite() && q > 1.0 => format!("<td class=\"bad\">{q:.2}</td>"),
        Some(q) if q.is_finite() && q > 0.8 => format!("<td class=\"warn\">{q:.2}</td>"),
        Some(q) if q.is_finite() => format!("<td>{q:.2}</td>"),
        _ => "<td class=\"muted\">–</td>".into(),
    }
}

/// Flags of one result as badges.
pub fn flags(contact_loss: bool, outside_linear_range: bool) -> String {
    let mut out = String::new();
    if contact_loss {
        out.push_str("<span class=\"flag bad\" title=\"min force below −Q: the wheel lifts off\">contact loss</span> ");
    }
    if outside_linear_range {
        out.push_str("<span class=\"flag warn\" title=\"DAF above 2: outside the linear Hertz range\">non-linear</span>");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_escapes_and_links_assets() {
        let nav = [NavItem {
            href: "/dashboard?a=1&b=2".into(),
            text: "<x>".into(),
        }];
        let p = page("T<1>", &nav, true, "<p>body</p>");
        assert!(p.starts_with("<!doctype html>") && p.ends_with("</html>"));
        assert!(p.contains("T&lt;1&gt;") && p.contains("&lt;x&gt;") && p.contains("a=1&amp;b=2"));
        assert!(p.contains(CSS_PATH) && p.contains(JS_PATH) && p.contains("sign-out"));
        assert!(!page("t", &[], false, "").contains("sign-out"));
    }

    #[test]
    fn formatting_helpers() {
        assert_eq!(num(Some(1.23456), 2), "1.23");
        assert_eq!(num(Some(f64::NAN), 2), "–");
        assert_eq!(num(None, 1), "–");
        assert_eq!(pct(Some(0.1234)), "12.3 %");
        assert_eq!(url_encode("a b/ç"), "a%20b%2F%C3%A7");
        assert_eq!(
            weld_href("s 1", "w/2"),
            "/dashboard/sections/s%201/welds/w%2F2"
        );
        assert!(qi_cell(Some(1.2)).contains("bad"));
        assert!(qi_cell(None).contains("–"));
        assert!(flags(true, false).contains("contact loss"));
    }
}
