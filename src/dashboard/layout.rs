//! The dashboard's page layout and small building blocks as maud templates: the page frame,
//! the stylesheet and script (files under `assets/`, built into the binary), summary cards,
//! figures, QI cells and flags, number formatting and links. Pages are complete without
//! JavaScript.

use crate::model::ContactModel;
use crate::stats::Level;
use maud::{html, Markup, PreEscaped};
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
pub const CSS: &str = include_str!("assets/style.css");

/// The convenience script (served from [`JS_PATH`]): selects submit their form on change,
/// and script errors are shown on the page (the browser test looks for them).
pub const JS: &str = include_str!("assets/app.js");

/// A navigation entry of the header.
pub struct NavItem {
    /// Link target.
    pub href: String,
    /// Link text.
    pub text: String,
}

/// Wraps a page body in the common layout. `signed_in` adds the sign-out button.
pub fn page(title: &str, nav: &[NavItem], signed_in: bool, body: Markup) -> Markup {
    html! {
        // Lower case as before; maud::DOCTYPE would write `<!DOCTYPE html>`.
        (PreEscaped("<!doctype html>"))
        html lang="en" {
            head {
                meta charset="utf-8";
                meta name="viewport" content="width=device-width, initial-scale=1";
                title { (title) " · weldforce" }
                link rel="stylesheet" href=(CSS_PATH);
                script src=(JS_PATH) defer {}
            }
            body {
                header {
                    a class="brand" href=(BASE) { "weldforce" }
                    nav {
                        @for n in nav {
                            a href=(n.href) { (n.text) }
                        }
                    }
                    @if signed_in {
                        form method="post" action={ (BASE) "/sign-out" } {
                            button type="submit" { "Sign out" }
                        }
                    }
                }
                main { (body) }
                footer {
                    "Dynamic wheel–rail contact forces at rail welds after Steenbergen (2008). \
                     Inclinations in mrad of the 5-point-smoothed 5 mm signal; forces are the \
                     dynamic component in kN."
                }
            }
        }
    }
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
pub fn figure(chart: Markup, caption: &str) -> Markup {
    html! {
        figure {
            (chart)
            figcaption { (caption) }
        }
    }
}

/// Summary cards: (label, value) pairs.
pub fn cards(items: &[(&str, String)]) -> Markup {
    html! {
        div class="cards" {
            @for (k, v) in items {
                div class="card" {
                    div class="k" { (k) }
                    div class="v" { (v) }
                }
            }
        }
    }
}

/// Summary cards whose values are markup (links, badges): (label, value) pairs.
pub fn cards_markup(items: &[(&str, Markup)]) -> Markup {
    html! {
        div class="cards" {
            @for (k, v) in items {
                div class="card" {
                    div class="k" { (k) }
                    div class="v" { (v) }
                }
            }
        }
    }
}

/// What a level means in practice: guidance for planning, not a standard.
pub fn level_meaning(level: Level) -> &'static str {
    match level {
        Level::Ok => "below the alert level: nothing to do",
        Level::Alert => "monitor: measure again at the next campaign",
        Level::Intervention => "plan grinding within the maintenance cycle",
        Level::Immediate => "act now: grind or restrict speed",
    }
}

/// A weld's intervention level as a badge: its name in words on a colour (never colour
/// alone), its meaning as the tooltip; "–" while not computed.
pub fn level_badge(level: Option<Level>) -> Markup {
    html! {
        @match level {
            Some(l) => span class={ "level level-" (l.as_str()) }
                title={ "level " (l.as_str()) ": " (level_meaning(l)) } { (l.as_str()) },
            None => span class="muted" title="no level until the results are computed" { "–" },
        }
    }
}

/// The model-validity note of a linear result with DAF above 2: the linear contact spring
/// (Eq. 36) is outside its range there. A note on the model, not a fault of the weld, so it
/// is styled as information.
pub fn nonlinear_note() -> Markup {
    html! {
        span class="note validity"
            title="model note: DAF above 2, outside the range where the linear contact spring \
                   (Eq. 36) is valid; the nonlinear Hertz contact is the valid model here" {
            "non-linear (model note)"
        }
    }
}

/// A QI value, marked when above 1 (the weld fails the standard).
pub fn qi_cell(qi: Option<f64>) -> Markup {
    html! {
        @match qi {
            Some(q) if q.is_finite() && q > 1.0 => td class="bad" { (format!("{q:.2}")) },
            Some(q) if q.is_finite() && q > 0.8 => td class="warn" { (format!("{q:.2}")) },
            Some(q) if q.is_finite() => td { (format!("{q:.2}")) },
            _ => td class="muted" { "–" },
        }
    }
}

/// The contact law in words, as the pages name it.
pub fn contact_model_text(m: ContactModel) -> &'static str {
    match m {
        ContactModel::Hertz => "nonlinear Hertz contact",
        ContactModel::Linear => "linear contact (Eq. 36)",
    }
}

/// The contact law that made a force, as a table cell: a badge for Hertz (the numbers a reader
/// must not compare with the linear ones unawares), plain text for linear.
pub fn contact_cell(m: Option<ContactModel>) -> Markup {
    html! {
        @match m {
            Some(ContactModel::Hertz) => td class="l" {
                span class="flag hertz" title="computed with the nonlinear Hertz contact, which \
                    lets the wheel leave the rail: the linear spring (Eq. 36) is not valid here" {
                    "Hertz"
                }
            },
            Some(ContactModel::Linear) => td class="l muted" { "linear" },
            None => td class="l muted" { "–" },
        }
    }
}

/// Flags of one result as badges. `model` is the contact law that made it: a Hertz result's
/// contact loss is a real lift-off of `loss_ms`, a linear one's a force below −Q that the
/// linear spring cannot make physical; DAF > 2 only flags a linear result (the Hertz law has
/// no linear range to leave).
pub fn flags(
    contact_loss: bool,
    outside_linear_range: bool,
    model: ContactModel,
    loss_ms: Option<f64>,
) -> Markup {
    let during = match loss_ms {
        Some(t) if t.is_finite() && t > 0.0 => format!(" for {t:.2} ms"),
        _ => String::new(),
    };
    let (loss_title, non_linear) = match model {
        ContactModel::Hertz => (
            format!("the wheel leaves the rail{during}: no contact force, F = −Q"),
            false,
        ),
        ContactModel::Linear => (
            format!("min force below −Q{during}: the linear wheel would lift off"),
            outside_linear_range,
        ),
    };
    html! {
        @if contact_loss {
            span class="flag bad" title=(loss_title) { "contact loss" }
            " "
        }
        @if non_linear {
            (nonlinear_note())
        }
    }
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
        let p = page("T<1>", &nav, true, html! { p { "body" } }).into_string();
        assert!(p.starts_with("<!doctype html>") && p.ends_with("</html>"));
        assert!(p.contains("T&lt;1&gt;") && p.contains("&lt;x&gt;") && p.contains("a=1&amp;b=2"));
        assert!(p.contains(CSS_PATH) && p.contains(JS_PATH) && p.contains("sign-out"));
        assert!(!page("t", &[], false, html! {})
            .into_string()
            .contains("sign-out"));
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
        assert!(qi_cell(Some(1.2)).into_string().contains("bad"));
        assert!(qi_cell(None).into_string().contains("–"));
        let linear = flags(true, true, ContactModel::Linear, Some(1.5)).into_string();
        assert!(linear.contains("contact loss") && linear.contains("for 1.50 ms"));
        assert!(
            linear.contains("non-linear"),
            "a linear result out of its range"
        );
        let hertz = flags(true, true, ContactModel::Hertz, Some(2.0)).into_string();
        assert!(hertz.contains("the wheel leaves the rail for 2.00 ms"));
        assert!(!hertz.contains("non-linear"), "no linear range for Hertz");
        assert!(
            linear.contains("note validity") && !linear.contains("flag warn"),
            "non-linear is a model note, not a warning: {linear}"
        );
        let b = level_badge(Some(Level::Intervention)).into_string();
        assert!(b.contains("level level-intervention") && b.contains(">intervention<"));
        assert!(level_badge(None).into_string().contains("–"));
        assert!(contact_cell(Some(ContactModel::Hertz))
            .into_string()
            .contains("flag hertz"));
        assert!(contact_cell(None).into_string().contains("–"));
    }

    #[test]
    fn cards_and_figures_escape_their_text() {
        let c = cards(&[("a<b", "\"v\"".to_string())]).into_string();
        assert!(c.contains("a&lt;b") && c.contains("&quot;v&quot;"));
        let f = figure(html! { svg {} }, "x & y").into_string();
        assert!(f.contains("<svg></svg>") && f.contains("x &amp; y"));
    }
}
