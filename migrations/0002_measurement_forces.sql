-- weldforce service schema, version 2: the compact stored form of the results that the
-- network statistics read (one row per computed measurement instead of one per result).
--
-- measurement_forces  one row per measurement whose results are written; rewritten (upsert) by
--                     store::population::write_compact_forces in the same transaction as the
--                     measurement's results, so it always equals them.
--   measurement_id            TEXT UNIQUE FK -> measurements (ON DELETE CASCADE)
--   section_id, weld_id, measured_at   copies of the measurement's (immutable) keys
--   max_abs_inclination_mrad  REAL   as written with the results
--   forces                    BLOB   every result of the measurement, by speed then forward
--                                    before reverse, 17 bytes each:
--                                    speed_kmh f64 LE | direction u8 (0 forward, 1 reverse) |
--                                    max_abs_force_kn f64 LE
--   Primary key (section_id, weld_id, measured_at, measurement_id): the order in which the
--   population loader scans it, alongside the index measurements_latest below, merging both
--   scans to pick the latest measurement of every weld without a per-row lookup.
--
-- Measurements already computed before this migration get their rows from a one-time Rust step
-- at start-up (store::population::backfill_compact_forces: SQL cannot write f64 bytes).

CREATE TABLE measurement_forces (
    measurement_id           TEXT NOT NULL UNIQUE
                             REFERENCES measurements(measurement_id) ON DELETE CASCADE,
    section_id               TEXT NOT NULL,
    weld_id                  TEXT NOT NULL,
    measured_at              TEXT NOT NULL,
    max_abs_inclination_mrad REAL NOT NULL,
    forces                   BLOB NOT NULL,
    PRIMARY KEY (section_id, weld_id, measured_at, measurement_id)
) WITHOUT ROWID;

-- Covers the population scan (latest measurement per weld, date range, pending count) so that
-- it reads no measurement row (each carries its heights BLOB).
CREATE INDEX measurements_latest ON measurements
    (section_id, weld_id, measured_at, measurement_id, max_abs_inclination_mrad, computed_at);
