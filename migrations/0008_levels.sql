-- weldforce service schema, version 8: intervention levels per section (issue 12).
--
-- sections
--   levels  TEXT NULL  JSON of the section's intervention levels
--                      {"basis": "qi"|"daf", "alert": x, "intervention": y, "immediate": z}
--                      (thresholds inclusive, strictly increasing); NULL = the service's default
--                      (`serve --qi-levels` / `--daf-levels`, default QI 0.8 / 1.0 / 1.5).
--                      Levels are derived from the stored QI or DAF when read, so changing them
--                      recomputes nothing.

ALTER TABLE sections ADD COLUMN levels TEXT;

-- welds: the maintenance list sorts and filters by level on the DAF basis along this index, as
-- it does on the QI basis along welds_qi_desc.
CREATE INDEX welds_daf_desc ON welds (section_id, daf DESC, weld_id);

-- welds measured more than once: the trend filter (`reaching_level`) reads only these and their
-- measurements, not the whole section.
CREATE INDEX welds_remeasured ON welds (section_id, weld_id) WHERE measurement_count >= 2;
