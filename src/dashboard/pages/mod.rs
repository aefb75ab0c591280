//! The dashboard pages: network overview, section, its track model, weld. Each handler first
//! fetches its data into a plain struct, then a `render` function turns that into the page
//! (maud).
//! Shared here: query parameters, the running-direction choice, the cached statistics
//! ([`crate::app::statistics`], shared with the API), the navigation.

mod overview;
mod section;
mod track_model;
mod weld;

pub(crate) use overview::overview;
pub(crate) use section::section;
pub(crate) use track_model::track_model;
pub(crate) use weld::weld;

use super::layout::{NavItem, BASE};
use super::PageError;
use crate::app::{self, statistics::StatisticsAnswer, AppState};
use crate::stats::{ByDirection, PopulationStatistics};
use crate::store::population::PopulationFilter;
use axum::extract::Query;
use std::sync::Arc;

/// The query string as (key, value) pairs; a malformed one is a 400 (see [`bad_query`]).
type Pairs = Result<Query<Vec<(String, String)>>, axum::extract::rejection::QueryRejection>;

/// The last non-empty value of `key`.
fn param<'a>(q: &'a Pairs, key: &str) -> Option<&'a str> {
    q.as_ref()
        .ok()
        .and_then(|q| q.0.iter().rev().find(|(k, _)| k == key))
        .map(|(_, v)| v.as_str())
        .filter(|v| !v.is_empty())
}

fn bad_query(q: &Pairs) -> Result<(), PageError> {
    match q {
        Ok(_) => Ok(()),
        Err(e) => Err(PageError::BadRequest(format!("query string: {e}"))),
    }
}

/// Which running directions a chart shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DirChoice {
    Forward,
    Reverse,
    Both,
}

impl DirChoice {
    fn parse(s: Option<&str>) -> Result<Self, PageError> {
        match s {
            None | Some("forward") => Ok(Self::Forward),
            Some("reverse") => Ok(Self::Reverse),
            Some("both") => Ok(Self::Both),
            Some(o) => Err(PageError::BadRequest(format!(
                "direction '{o}' is not one of forward, reverse, both"
            ))),
        }
    }
    fn as_str(self) -> &'static str {
        match self {
            Self::Forward => "forward",
            Self::Reverse => "reverse",
            Self::Both => "both",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Self::Forward => "trains passing forward",
            Self::Reverse => "trains passing in reverse",
            Self::Both => "max over both directions",
        }
    }
    fn pick<T>(self, b: &ByDirection<T>) -> &T {
        match self {
            Self::Forward => &b.forward,
            Self::Reverse => &b.reverse,
            Self::Both => &b.both,
        }
    }
}

/// The cached statistics of one section, or of the whole network (`None`): the same answer
/// the API serves, with the samples the charts draw.
async fn statistics_of(
    state: &AppState,
    section_id: Option<&str>,
) -> Result<Arc<StatisticsAnswer>, PageError> {
    let filter = PopulationFilter {
        section_ids: section_id.map(|s| vec![s.to_string()]).unwrap_or_default(),
        ..PopulationFilter::default()
    };
    let (answer, _) = app::statistics::statistics(state, filter).await?;
    Ok(answer)
}

/// The note shown while `n` results were computed by an older model than their section's
/// current one (they are being recomputed); nothing when none is.
fn stale_notice(n: i64) -> maud::Markup {
    maud::html! {
        @if let Some(note) = app::staleness::stale_note(n) {
            p class="notice stale" { (note) " Their numbers are shown until the new ones are written." }
        }
    }
}

/// The header's links: the network, then `extra` (href, text).
fn nav(extra: &[(String, String)]) -> Vec<NavItem> {
    let mut v = vec![NavItem {
        href: BASE.into(),
        text: "Network".into(),
    }];
    for (h, t) in extra {
        v.push(NavItem {
            href: h.clone(),
            text: t.clone(),
        });
    }
    v
}

/// The pooled γ (all points) of one direction choice with its 95 % interval.
fn pooled_gamma_text(s: &PopulationStatistics, d: DirChoice) -> String {
    match d.pick(&s.pooled_gamma).all_points.as_ref() {
        Some(g) => match g.ci95 {
            Some((lo, hi)) => format!("{:.3} ({:.3}–{:.3})", g.gamma, lo, hi),
            None => format!("{:.3}", g.gamma),
        },
        None => "–".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_parse_and_reject() {
        assert_eq!(DirChoice::parse(None).ok(), Some(DirChoice::Forward));
        assert_eq!(DirChoice::parse(Some("both")).ok(), Some(DirChoice::Both));
        assert!(matches!(
            DirChoice::parse(Some("up")),
            Err(PageError::BadRequest(_))
        ));
        assert_eq!(nav(&[("/x".into(), "X".into())]).len(), 2);
    }
}
