//! Stale results (migration 0005): measurements whose stored results were computed by
//! another model than the one their section's results should have now
//! (`sections.model_fingerprint`, written by the application on create, on a parameter change
//! and at start-up).
//!
//! A measurement is stale when `computed_at IS NOT NULL AND s.model_fingerprint IS NOT NULL
//! AND m.model_fingerprint IS DISTINCT FROM s.model_fingerprint`. The queries below find those rows as
//! three ranges of the index `measurements_model (section_id, model_fingerprint)` around each
//! section's fingerprint (NULL, below, above): when nothing is stale they cost a few index
//! seeks per section, not a pass over the measurements. (The single condition
//! `IS DISTINCT FROM s.model_fingerprint` reads every computed row of the section: 20 ms instead of
//! 1 ms for 100 000 measurements.)

use super::db::{on, Ex};
use super::population::PopulationFilter;
use super::StoreError;
use sqlx::QueryBuilder;

/// The SQL expression "the results of measurement `m` are stale" for a query that joins the
/// section as `s` (row by row, for answers about a few rows). A boolean (decode as `bool`).
pub const STALE_EXPR: &str = "(m.computed_at IS NOT NULL AND s.model_fingerprint IS NOT NULL \
     AND m.model_fingerprint IS DISTINCT FROM s.model_fingerprint)";

/// The sections a stale query covers (all when `sections` is `None`) that have a fingerprint,
/// grouped by it: `(fingerprint, section ids)`, for the PostgreSQL form of
/// [`push_stale_union`]. Sections without a fingerprint have no stale results.
macro_rules! fingerprint_groups {
    ($c:expr, $backend:ty, $sections:expr) => {{
        let mut qb = QueryBuilder::<$backend>::new(
            "SELECT model_fingerprint, section_id FROM sections WHERE model_fingerprint IS NOT NULL",
        );
        if let Some(ids) = $sections {
            qb.push(" AND ");
            super::db::push_in(&mut qb, "section_id", ids.iter().cloned());
        }
        qb.push(" ORDER BY model_fingerprint, section_id");
        let rows: Vec<(String, String)> = qb.build_query_as().fetch_all($c).await?;
        let mut groups: Vec<(String, Vec<String>)> = Vec::new();
        for (fp, section) in rows {
            match groups.last_mut() {
                Some((g, ids)) if *g == fp => ids.push(section),
                _ => groups.push((fp, vec![section])),
            }
        }
        groups
    }};
}

/// The three index ranges of stale measurements (fingerprint NULL, below, above the
/// section's), each branch selecting `columns` of `measurements m` (and, on SQLite, the
/// joined `sections s`), within `sections` (all when `None`), with `extra` (`AND ...` on `m`)
/// pushed into each.
///
/// SQLite: `CROSS JOIN` keeps the sections as the outer loop (SQLite's planner, without
/// statistics, otherwise scans the whole index and looks the section up per row: 70 ms instead
/// of 0.1 ms for 100 000 current measurements).
///
/// PostgreSQL: the fingerprints are read first ([`fingerprint_groups`]) and bound as values,
/// one set of ranges per distinct fingerprint (sections normally share a few). Compared with
/// a column of the joined section, PostgreSQL's planner cannot know that the ranges are
/// nearly empty and scanned `measurements` twice (225 ms at 100 000 rows, returning 0); with
/// the value bound, its statistics show the ranges empty and it reads `measurements_model`
/// (under 1 ms).
fn push_stale_union<'a, DB: sqlx::Database>(
    qb: &mut QueryBuilder<'a, DB>,
    pg_groups: Option<&[(String, Vec<String>)]>,
    sections: Option<&[String]>,
    columns: &str,
    mut extra: impl FnMut(&mut QueryBuilder<'a, DB>),
) where
    String: sqlx::Encode<'a, DB> + sqlx::Type<DB>,
{
    match pg_groups {
        Some(groups) => {
            if groups.is_empty() {
                qb.push(format_args!(
                    "SELECT {columns} FROM measurements m WHERE false"
                ));
                return;
            }
            let mut first = true;
            for (fp, ids) in groups {
                for range in ["<", ">", "NULL"] {
                    if !first {
                        qb.push(" UNION ALL ");
                    }
                    first = false;
                    qb.push(format_args!("SELECT {columns} FROM measurements m WHERE "));
                    super::db::push_in(qb, "m.section_id", ids.iter().cloned());
                    if range == "NULL" {
                        qb.push(" AND m.model_fingerprint IS NULL");
                    } else {
                        qb.push(format_args!(" AND m.model_fingerprint {range} "))
                            .push_bind(fp.clone());
                    }
                    qb.push(" AND m.computed_at IS NOT NULL");
                    extra(qb);
                }
            }
        }
        None => {
            let ranges = [
                "m.model_fingerprint < s.model_fingerprint",
                "m.model_fingerprint > s.model_fingerprint",
                "m.model_fingerprint IS NULL AND s.model_fingerprint IS NOT NULL",
            ];
            for (i, range) in ranges.iter().enumerate() {
                if i > 0 {
                    qb.push(" UNION ALL ");
                }
                qb.push(format_args!(
                    "SELECT {columns} FROM sections s \
                     CROSS JOIN measurements m INDEXED BY measurements_model \
                     ON m.section_id = s.section_id AND {range} WHERE m.computed_at IS NOT NULL"
                ));
                if let Some(ids) = sections {
                    qb.push(" AND ");
                    super::db::push_in(qb, "s.section_id", ids.iter().cloned());
                }
                extra(qb);
            }
        }
    }
}

/// How many measurements (every one, not only the latest of each weld) have stale results,
/// in one section or in the whole database.
pub async fn count_stale(
    ex: impl Into<Ex<'_>>,
    section_id: Option<&str>,
) -> Result<i64, StoreError> {
    let sections = section_id.map(|s| vec![s.to_string()]);
    let (n,): (i64,) = on!(ex, c => {
        let groups = if PG {
            Some(fingerprint_groups!(&mut *c, Backend, sections.as_deref()))
        } else {
            None
        };
        let mut qb = QueryBuilder::<Backend>::new("SELECT COUNT(*) FROM (");
        push_stale_union(
            &mut qb,
            groups.as_deref(),
            sections.as_deref(),
            "m.measurement_id",
            |_| {},
        );
        qb.push(") st");
        qb.build_query_as().fetch_one(&mut *c).await?
    });
    Ok(n)
}

/// How many measurements of the population `f` selects (the latest measurement of each weld,
/// within the date range) have stale results: the stale measurements of the filter, each
/// checked for a later one of its weld in the range (one index lookup per stale row).
pub async fn count_stale_latest(
    ex: impl Into<Ex<'_>>,
    f: &PopulationFilter,
) -> Result<usize, StoreError> {
    let sections = (!f.section_ids.is_empty()).then_some(f.section_ids.as_slice());
    let (n,): (i64,) = on!(ex, c => {
        let groups = if PG {
            Some(fingerprint_groups!(&mut *c, Backend, sections))
        } else {
            None
        };
        let mut qb = QueryBuilder::<Backend>::new("SELECT COUNT(*) FROM (");
        push_stale_union(&mut qb, groups.as_deref(), sections, "m.measurement_id", |qb| {
            let range = |qb: &mut QueryBuilder<'_, Backend>, alias: &str| {
                if let Some(from) = &f.measured_from {
                    qb.push(format_args!(" AND {alias}.measured_at >= "))
                        .push_bind(from.clone());
                }
                if let Some(to) = &f.measured_to {
                    qb.push(format_args!(" AND {alias}.measured_at <= "))
                        .push_bind(to.clone());
                }
            };
            range(qb, "m");
            // The population's "latest": no later measurement of the weld within the range
            // (largest measured_at, ties by largest measurement_id).
            qb.push(
                " AND NOT EXISTS (SELECT 1 FROM measurements m2 \
                 WHERE m2.section_id = m.section_id AND m2.weld_id = m.weld_id",
            );
            range(qb, "m2");
            qb.push(
                " AND (m2.measured_at > m.measured_at \
                 OR (m2.measured_at = m.measured_at AND m2.measurement_id > m.measurement_id)))",
            );
        });
        qb.push(") st");
        qb.build_query_as().fetch_one(&mut *c).await?
    });
    Ok(usize::try_from(n).unwrap_or(0))
}

/// The stale measurements that no queued or running task will compute again, as
/// (section_id, measurement_ids in storage order): what a start-up must queue. One pass over
/// the stale index ranges (see the module documentation), one task lookup per stale row.
pub async fn stale_unqueued(
    ex: impl Into<Ex<'_>>,
) -> Result<Vec<(String, Vec<String>)>, StoreError> {
    let rows: Vec<(String, String)> = on!(ex, c => {
        let groups = if PG {
            Some(fingerprint_groups!(&mut *c, Backend, None::<&[String]>))
        } else {
            None
        };
        let mut qb = QueryBuilder::<Backend>::new("SELECT section_id, measurement_id FROM (");
        push_stale_union(
            &mut qb,
            groups.as_deref(),
            None,
            "m.section_id, m.measurement_id, m.rowid AS mrow",
            |_| {},
        );
        // A queued or running task computes with the current model (workers read the section's
        // parameters and the service's settings when they compute): nothing more to queue.
        // `NOT IN` builds the set of those measurements once (from `tasks_status`); a
        // `NOT EXISTS` per stale row read each of its tasks instead, 5x slower for 95 000
        // stale rows.
        qb.push(
            ") st WHERE st.measurement_id NOT IN (SELECT t.measurement_id FROM tasks t \
             WHERE t.status IN ('queued', 'running')) ORDER BY section_id, mrow",
        );
        qb.build_query_as().fetch_all(&mut *c).await?
    });
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for (section, id) in rows {
        match out.last_mut() {
            Some((s, ids)) if *s == section => ids.push(id),
            _ => out.push((section, vec![id])),
        }
    }
    Ok(out)
}

/// Every section's id and the fingerprint its results should have (NULL until first set).
pub async fn section_fingerprints(
    ex: impl Into<Ex<'_>>,
) -> Result<Vec<(String, Option<String>)>, StoreError> {
    Ok(on!(ex, c => sqlx::query_as(
        "SELECT section_id, model_fingerprint FROM sections ORDER BY section_id"
    )
    .fetch_all(&mut *c)
    .await?))
}

/// Sets the fingerprint a section's results should have, on the caller's transaction, and
/// when it changes, the `stale` flags of the section's welds (one pass over the section's
/// rows of `welds`, no lookup: each row keeps its measurement's fingerprint). Returns whether
/// it changed.
pub async fn set_section_fingerprint(
    ex: impl Into<Ex<'_>>,
    section_id: &str,
    fingerprint: &str,
) -> Result<bool, StoreError> {
    let changed = on!(ex, c => {
        let changed = sqlx::query(
            "UPDATE sections SET model_fingerprint = $2 \
             WHERE section_id = $1 AND model_fingerprint IS DISTINCT FROM $2",
        )
        .bind(section_id)
        .bind(fingerprint)
        .execute(&mut *c)
        .await?
        .rows_affected()
            > 0;
        if changed {
            super::welds::lock_sections(&mut *c, [section_id]).await?;
            // The same rule as `store::welds::REFRESH`; only rows whose flag flips are written.
            sqlx::query(
                "UPDATE welds SET stale = CASE WHEN computed_at IS NOT NULL \
                   AND model_fingerprint IS DISTINCT FROM $2 THEN 1 ELSE 0 END \
                 WHERE section_id = $1 \
                   AND stale IS DISTINCT FROM (CASE WHEN computed_at IS NOT NULL \
                     AND model_fingerprint IS DISTINCT FROM $2 THEN 1 ELSE 0 END)",
            )
            .bind(section_id)
            .bind(fingerprint)
            .execute(&mut *c)
            .await?;
        }
        changed
    });
    Ok(changed)
}

/// How many welds of a section list a current measurement with stale results (the rows of
/// its maintenance list marked `stale`), from the partial index `welds_stale`.
pub async fn count_stale_welds(ex: impl Into<Ex<'_>>, section_id: &str) -> Result<i64, StoreError> {
    let (n,): (i64,) = on!(ex, c => sqlx::query_as(
        "SELECT COUNT(*) FROM welds WHERE section_id = $1 AND stale = 1"
    )
    .bind(section_id)
    .fetch_one(&mut *c)
    .await?);
    Ok(n)
}
