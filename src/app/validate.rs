//! Small input checks shared by the handlers, and the opaque pagination cursor.

use super::AppError;

/// Longest accepted id (section, measurement, weld).
pub const MAX_ID_LEN: usize = 128;

/// An id usable in a URL path: 1–128 of `A-Z a-z 0-9 . _ : -`, starting alphanumeric
/// (so never `.` or `..`, a control or a bidi character).
pub fn check_id(value: &str) -> Result<(), String> {
    if value.is_empty() || value.len() > MAX_ID_LEN {
        return Err(format!("must be 1–{MAX_ID_LEN} characters"));
    }
    reject_unsafe(value)?;
    let ok_first = value
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphanumeric());
    if !ok_first
        || !value
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"._:-".contains(&b))
    {
        return Err(format!(
            "'{}' may contain only letters, digits and . _ : - and must start with a letter or digit",
            clip(value)
        ));
    }
    Ok(())
}

/// A weld id: free text of 1–128 characters (a comma, quotes or spaces are fine, they
/// round-trip through CSV), but never `.` or `..` (path segments), a control character or
/// a bidirectional control (which would make it display as another id).
pub fn check_weld_id(value: &str) -> Result<(), String> {
    let n = value.chars().count();
    if n == 0 || n > MAX_ID_LEN {
        return Err(format!("must be 1–{MAX_ID_LEN} characters"));
    }
    reject_unsafe(value)
}

/// Rejects `.`, `..`, control characters and bidirectional controls, naming which.
fn reject_unsafe(value: &str) -> Result<(), String> {
    if value == "." || value == ".." {
        return Err(format!(
            "'{value}' is not accepted as an id (it is a relative path segment)"
        ));
    }
    if let Some(c) = value.chars().find(|c| c.is_control()) {
        return Err(format!(
            "must not contain control characters (U+{:04X})",
            u32::from(c)
        ));
    }
    if let Some(c) = value.chars().find(|&c| is_bidi_control(c)) {
        return Err(format!(
            "must not contain bidirectional control characters (U+{:04X})",
            u32::from(c)
        ));
    }
    Ok(())
}

/// The Unicode bidirectional formatting characters (embeddings, overrides, isolates and
/// marks: U+202A–U+202E, U+2066–U+2069, U+200E, U+200F, U+061C): text holding them can
/// render as different text ("Trojan Source"), so no id or label may carry them.
pub fn is_bidi_control(c: char) -> bool {
    matches!(c, '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}' | '\u{200E}' | '\u{200F}' | '\u{061C}')
}

/// At most 100 characters of `value` for an error message (see [`super::error::clip`]).
pub use super::error::clip;

/// A free-text label: 1–`max` characters, no control or bidirectional control characters.
pub fn check_label(value: &str, max: usize) -> Result<(), String> {
    let n = value.chars().count();
    if n == 0 || n > max {
        return Err(format!("must be 1–{max} characters"));
    }
    if value.chars().any(char::is_control) {
        return Err("must not contain control characters".into());
    }
    if value.chars().any(is_bidi_control) {
        return Err("must not contain bidirectional control characters".into());
    }
    Ok(())
}

/// A finite number within `[lo, hi]`.
pub fn check_range(value: f64, lo: f64, hi: f64) -> Result<(), String> {
    if !value.is_finite() {
        return Err(format!("{value} is not a finite number"));
    }
    if !(lo..=hi).contains(&value) {
        return Err(format!("{value} is outside {lo}–{hi}"));
    }
    Ok(())
}

/// Largest offset a cursor may carry: far beyond any stored list, small enough that
/// `offset + limit` can never overflow.
const MAX_CURSOR_OFFSET: i64 = 1 << 48;

/// Encodes an offset as an opaque cursor.
pub fn encode_cursor(offset: i64) -> String {
    format!("o{offset:x}")
}

/// Decodes a cursor from [`encode_cursor`]; a missing cursor is offset 0.
pub fn decode_cursor(cursor: Option<&str>) -> Result<i64, AppError> {
    match cursor {
        None | Some("") => Ok(0),
        Some(c) => c
            .strip_prefix('o')
            .and_then(|h| i64::from_str_radix(h, 16).ok())
            .filter(|o| (0..=MAX_CURSOR_OFFSET).contains(o))
            .ok_or_else(|| AppError::invalid_field("cursor", "not a cursor returned by this API")),
    }
}

/// A page size within 1..=max (default `default`).
pub fn check_limit(limit: Option<i64>, default: i64, max: i64) -> Result<i64, AppError> {
    match limit {
        None => Ok(default),
        Some(l) if (1..=max).contains(&l) => Ok(l),
        Some(l) => Err(AppError::invalid_field(
            "limit",
            format!("{l} is outside 1–{max}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_and_cursors() {
        assert!(check_id("A-12.b:c_d").is_ok());
        assert!(check_id("").is_err());
        assert!(check_id("-x").is_err());
        assert!(check_id("a/b").is_err());
        assert!(check_id(&"a".repeat(129)).is_err());
        assert_eq!(clip("abc"), "abc");
        assert!(clip(&"é".repeat(300)).ends_with("… (300 characters)"));
        for bad in [".", "..", "a\u{202E}b", "a\nb"] {
            assert!(check_id(bad).is_err(), "{bad:?}");
            assert!(check_weld_id(bad).is_err(), "{bad:?}");
        }
        assert!(check_weld_id("W 1,\"north\"").is_ok());
        assert!(
            check_weld_id("...").is_ok(),
            "only the path segments are refused"
        );
        assert!(check_weld_id(&"w".repeat(129)).is_err());
        for c in [
            '\u{202A}', '\u{202E}', '\u{2066}', '\u{2069}', '\u{200E}', '\u{200F}', '\u{061C}',
        ] {
            assert!(check_weld_id(&format!("w{c}"))
                .unwrap_err()
                .contains("bidirectional"));
            assert!(check_label(&format!("w{c}"), 10).is_err());
        }
        assert!(check_weld_id(".").unwrap_err().contains("'.'"));
        assert_eq!(decode_cursor(Some(&encode_cursor(300))).unwrap(), 300);
        assert!(decode_cursor(Some("zz")).is_err());
        assert_eq!(decode_cursor(None).unwrap(), 0);
        assert!(decode_cursor(Some("o-5")).is_err());
        assert!(decode_cursor(Some("o7fffffffffffffff")).is_err());
        assert!(decode_cursor(Some("offffffffffffffffffff")).is_err());
    }
}
