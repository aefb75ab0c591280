-- weldforce service schema, version 4: one row per weld, its current measurement and that
-- measurement's summary at the section's line speed ("the latest measurement of each weld",
-- defined once and maintained on write).
--
-- welds         one row per (section_id, weld_id) that has a measurement.
--   measurement_id   TEXT   the current measurement: the largest measured_at, ties broken by the
--                           largest measurement_id
--   measured_at, position_km, rail_side, max_abs_inclination_mrad,
--   max_abs_inclination_25mm_mrad, computed_at   copies of that measurement's columns
--   measurement_count INTEGER  how many measurements of the weld are stored
--   line_speed_kmh   REAL   the section's line speed the summary below refers to
--   max_abs_force_kn, daf, qi  REAL NULL   largest over both directions of the results at
--                           line_speed_kmh (NULL until computed at that speed)
--   contact_loss     INTEGER NULL  1 when either direction loses contact at line_speed_kmh
--
-- Rewritten by store::welds::refresh from measurements, sections and results, in the same
-- transaction as every write to them: the upload (measurements::insert_many), the results
-- (results::write) and a line-speed change (sections::update). The statement below is the
-- same derivation, for the databases that exist before this migration.

CREATE TABLE welds (
    section_id                    TEXT NOT NULL,
    weld_id                       TEXT NOT NULL,
    measurement_id                TEXT NOT NULL,
    measured_at                   TEXT NOT NULL,
    position_km                   REAL,
    rail_side                     TEXT,
    measurement_count             INTEGER NOT NULL,
    max_abs_inclination_mrad      REAL NOT NULL,
    max_abs_inclination_25mm_mrad REAL NOT NULL,
    computed_at                   TEXT,
    line_speed_kmh                REAL NOT NULL,
    max_abs_force_kn              REAL,
    daf                           REAL,
    qi                            REAL,
    contact_loss                  INTEGER,
    PRIMARY KEY (section_id, weld_id)
);

-- The worst-first sorts of the maintenance list, first page read in index order (NULLs last
-- is SQLite's order for DESC). Every index costs the upload and the workers' writer on every
-- row (with all ten sort indexes, 100 000 welds took 40 s from upload to the last result
-- instead of 23 s), so the rarer sorts (ascending, by date or position) sort the section.
CREATE INDEX welds_force_desc ON welds (section_id, max_abs_force_kn DESC, weld_id);
CREATE INDEX welds_qi_desc ON welds (section_id, qi DESC, weld_id);
-- The contact-loss filter with the worst-first sorts (loss and high forces go together, so
-- a row-by-row check would skip every weld with loss to find the first without).
CREATE INDEX welds_loss_force_desc ON welds (section_id, contact_loss, max_abs_force_kn DESC, weld_id);
CREATE INDEX welds_loss_qi_desc ON welds (section_id, contact_loss, qi DESC, weld_id);

WITH k(section_id, weld_id) AS (SELECT DISTINCT section_id, weld_id FROM measurements)
INSERT INTO welds (section_id, weld_id, measurement_id, measured_at, position_km, rail_side,
                   measurement_count, max_abs_inclination_mrad, max_abs_inclination_25mm_mrad,
                   computed_at, line_speed_kmh, max_abs_force_kn, daf, qi, contact_loss)
SELECT m.section_id, m.weld_id, m.measurement_id, m.measured_at, m.position_km, m.rail_side,
       (SELECT COUNT(*) FROM measurements c
         WHERE c.section_id = m.section_id AND c.weld_id = m.weld_id),
       m.max_abs_inclination_mrad, m.max_abs_inclination_25mm_mrad, m.computed_at,
       s.line_speed_kmh, MAX(r.max_abs_force_kn), MAX(r.daf), MAX(r.qi), MAX(r.contact_loss)
FROM k
JOIN measurements m ON m.measurement_id = (
    SELECT x.measurement_id FROM measurements x
     WHERE x.section_id = k.section_id AND x.weld_id = k.weld_id
     ORDER BY x.measured_at DESC, x.measurement_id DESC LIMIT 1)
JOIN sections s ON s.section_id = m.section_id
LEFT JOIN results r ON r.measurement_id = m.measurement_id AND r.speed_kmh = s.line_speed_kmh
WHERE true
GROUP BY m.measurement_id;
