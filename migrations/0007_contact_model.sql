-- weldforce service schema, version 7: the contact law behind every result (issue 11).
--
-- The engine computes with the paper's linearised Hertz spring (Eq. 36) or with the nonlinear
-- Hertz law P = C_H·δ^{3/2}, which lets the wheel leave the rail. Under `auto` (the service
-- default) a result is linear unless the linear result leaves its validity (DAF > 2 or a dynamic
-- force below −Q), then it is recomputed with the Hertz law. Every stored number says which law
-- made it.
--
-- results
--   contact_model   TEXT  'linear' | 'hertz': the law that produced the row's numbers
--   contact_loss_ms REAL  time without contact (ms): with 'hertz' the time the contact force is
--                         zero (the dynamic force is exactly −Q then); with 'linear' the time the
--                         linear force is below −Q (where that law no longer holds)
-- sections
--   contact_model   TEXT NULL  'linear' | 'hertz' | 'auto': the section's contact choice; NULL =
--                              the service's default (`serve --contact`, default auto). Part of
--                              the section's model fingerprint (through the effective analysis
--                              configuration), so a change makes its results stale and requeues them.
-- welds (migration 0004: the weld's summary at the line speed)
--   contact_model   TEXT NULL  the law of the result that max_abs_force_kn comes from (the direction
--                              with the larger force); NULL until computed at the line speed
--   contact_loss_ms REAL NULL  the longer time without contact of the two directions
-- measurement_forces (migration 0002: the compact form the statistics read)
--   nonlinear_line_speed INTEGER 0/1  a result at the measurement's line speed (either direction)
--                                     was made with 'hertz'
--   nonlinear_any_speed  INTEGER 0/1  any of its results was made with 'hertz'
--   Written with the forces BLOB (whose format is unchanged), so the statistics count the welds
--   that needed the nonlinear model in the same scan as their forces.
--
-- Rows written before this migration were all made by the linear law (the defaults below). Their
-- `contact_loss_ms` of 0 is not the linear time below −Q, but MODEL_VERSION 3 makes every one of
-- them stale, and the start-up recomputes them.

ALTER TABLE results ADD COLUMN contact_model TEXT NOT NULL DEFAULT 'linear'
    CHECK (contact_model IN ('linear', 'hertz'));
ALTER TABLE results ADD COLUMN contact_loss_ms REAL NOT NULL DEFAULT 0;

ALTER TABLE sections ADD COLUMN contact_model TEXT
    CHECK (contact_model IN ('linear', 'hertz', 'auto'));

ALTER TABLE welds ADD COLUMN contact_model TEXT;
ALTER TABLE welds ADD COLUMN contact_loss_ms REAL;
UPDATE welds SET contact_model = 'linear', contact_loss_ms = 0 WHERE max_abs_force_kn IS NOT NULL;

ALTER TABLE measurement_forces ADD COLUMN nonlinear_line_speed INTEGER NOT NULL DEFAULT 0;
ALTER TABLE measurement_forces ADD COLUMN nonlinear_any_speed INTEGER NOT NULL DEFAULT 0;
