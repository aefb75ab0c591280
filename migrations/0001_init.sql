-- weldforce service schema, version 1.
--
-- Column names equal the JSON field names of the API, so SQL and JSON read alike.
-- Units are in the names: _mm, _km, _kmh, _kn, _mrad, _ms; SI only inside the JSON
-- parameter objects of a section (their field names carry SI units too).
-- Timestamps are TEXT in UTC RFC 3339 at one-second resolution ("2026-03-01T10:00:00Z"),
-- so text order is time order and date-range filters are plain string comparisons.
--
-- sections      one track section and its model parameters.
--   section_id      TEXT PK   client's key, URL-safe
--   name            TEXT
--   line_speed_kmh  REAL      the section's line speed; always computed besides the configured speeds
--   rail            TEXT      rail preset ("54E1", "60E1")
--   vehicle         TEXT      JSON of VehicleParams (SI, full effective set)
--   track           TEXT      JSON of TrackParams (SI, full effective set)
--   created_at, updated_at TEXT
--
-- measurements  one trolley record of one weld; immutable once stored (idempotent by measurement_id).
--   measurement_id  TEXT PK   client's key
--   section_id      TEXT FK -> sections
--   weld_id         TEXT      the weld; a weld may be measured many times (latest = max measured_at)
--   measured_at     TEXT      UTC RFC 3339
--   position_km     REAL NULL line position
--   rail_side       TEXT NULL 'left' | 'right'
--   sample_interval_mm REAL, x0_mm REAL, samples INTEGER
--   heights_mm      BLOB      samples x little-endian f64 (mm)
--   content_sha256  TEXT      hash of all the above content except section: same id + other hash -> 409
--   max_abs_inclination_mrad, max_abs_inclination_25mm_mrad  REAL   geometry metrics (at ingest)
--   line_speed_kmh  REAL NULL line speed used by the last computation
--   line_speed_qi   REAL NULL QI at that line speed (set when results are written)
--   computed_at     TEXT NULL when the current results were written (NULL = not computed yet)
--   created_at      TEXT
--
-- results       one row per (measurement, speed, direction): every SpeedResult field.
--   measurement_id TEXT FK, speed_kmh REAL, direction TEXT 'forward' | 'reverse'   (primary key)
--   max_force_kn, min_force_kn, max_abs_force_kn, time_of_max_ms, position_of_max_mm, daf REAL
--   contact_loss, outside_linear_range INTEGER 0/1
--   qi REAL, computed_at TEXT
--   Rewritten by upsert; rows for speeds no longer in the set are deleted in the same transaction.
--
-- jobs          one per upload or re-computation request; counts follow its tasks.
--   job_id TEXT PK, kind TEXT ('ingest' | 'recompute'), section_id TEXT,
--   status TEXT ('queued' | 'running' | 'succeeded' | 'failed'), total, done, failed INTEGER,
--   created_at, updated_at, finished_at TEXT
--
-- tasks         the durable queue: one per (job, measurement). Workers claim tasks with a lease
--               (lease_owner, lease_until as unix seconds), extend it while computing and finish
--               with "WHERE lease_owner = me"; expired leases are re-queued or, after
--               max attempts, failed with their error.
--   task_id INTEGER PK, job_id TEXT FK, measurement_id TEXT FK,
--   status TEXT ('queued' | 'running' | 'done' | 'failed'), attempts INTEGER,
--   lease_owner TEXT NULL, lease_until INTEGER NULL, last_error TEXT NULL, updated_at TEXT
--
-- tokens        API bearer tokens "wf_<token_id>_<secret>": only the SHA-256 of the whole token is kept.
--   token_id TEXT PK, name TEXT, scope TEXT ('ingest' | 'read' | 'admin'), token_sha256 BLOB,
--   created_at TEXT, revoked_at TEXT NULL

CREATE TABLE sections (
    section_id     TEXT PRIMARY KEY NOT NULL,
    name           TEXT NOT NULL,
    line_speed_kmh REAL NOT NULL,
    rail           TEXT NOT NULL,
    vehicle        TEXT NOT NULL,
    track          TEXT NOT NULL,
    created_at     TEXT NOT NULL,
    updated_at     TEXT NOT NULL
);

CREATE TABLE measurements (
    measurement_id                TEXT PRIMARY KEY NOT NULL,
    section_id                    TEXT NOT NULL REFERENCES sections(section_id),
    weld_id                       TEXT NOT NULL,
    measured_at                   TEXT NOT NULL,
    position_km                   REAL,
    rail_side                     TEXT CHECK (rail_side IN ('left', 'right')),
    sample_interval_mm            REAL NOT NULL,
    x0_mm                         REAL NOT NULL,
    samples                       INTEGER NOT NULL,
    heights_mm                    BLOB NOT NULL,
    content_sha256                TEXT NOT NULL,
    max_abs_inclination_mrad      REAL NOT NULL,
    max_abs_inclination_25mm_mrad REAL NOT NULL,
    line_speed_kmh                REAL,
    line_speed_qi                 REAL,
    computed_at                   TEXT,
    created_at                    TEXT NOT NULL
);
CREATE INDEX measurements_section_weld ON measurements (section_id, weld_id, measured_at);
CREATE INDEX measurements_measured_at ON measurements (measured_at);

CREATE TABLE results (
    measurement_id       TEXT NOT NULL REFERENCES measurements(measurement_id),
    speed_kmh            REAL NOT NULL,
    direction            TEXT NOT NULL CHECK (direction IN ('forward', 'reverse')),
    max_force_kn         REAL NOT NULL,
    min_force_kn         REAL NOT NULL,
    max_abs_force_kn     REAL NOT NULL,
    time_of_max_ms       REAL NOT NULL,
    position_of_max_mm   REAL NOT NULL,
    daf                  REAL NOT NULL,
    contact_loss         INTEGER NOT NULL,
    outside_linear_range INTEGER NOT NULL,
    qi                   REAL NOT NULL,
    computed_at          TEXT NOT NULL,
    PRIMARY KEY (measurement_id, speed_kmh, direction)
) WITHOUT ROWID;

CREATE TABLE jobs (
    job_id      TEXT PRIMARY KEY NOT NULL,
    kind        TEXT NOT NULL CHECK (kind IN ('ingest', 'recompute')),
    section_id  TEXT NOT NULL,
    status      TEXT NOT NULL CHECK (status IN ('queued', 'running', 'succeeded', 'failed')),
    total       INTEGER NOT NULL,
    done        INTEGER NOT NULL DEFAULT 0,
    failed      INTEGER NOT NULL DEFAULT 0,
    created_at  TEXT NOT NULL,
    updated_at  TEXT NOT NULL,
    finished_at TEXT
);
CREATE INDEX jobs_status ON jobs (status);

CREATE TABLE tasks (
    task_id        INTEGER PRIMARY KEY,
    job_id         TEXT NOT NULL REFERENCES jobs(job_id),
    measurement_id TEXT NOT NULL REFERENCES measurements(measurement_id),
    status         TEXT NOT NULL CHECK (status IN ('queued', 'running', 'done', 'failed')),
    attempts       INTEGER NOT NULL DEFAULT 0,
    lease_owner    TEXT,
    lease_until    INTEGER,
    last_error     TEXT,
    updated_at     TEXT NOT NULL
);
-- Claiming scans queued tasks in id order; the reaper scans running tasks by lease.
CREATE INDEX tasks_status ON tasks (status, task_id);
CREATE INDEX tasks_job ON tasks (job_id, status);
CREATE INDEX tasks_measurement ON tasks (measurement_id);

CREATE TABLE tokens (
    token_id     TEXT PRIMARY KEY NOT NULL,
    name         TEXT NOT NULL,
    scope        TEXT NOT NULL CHECK (scope IN ('ingest', 'read', 'admin')),
    token_sha256 BLOB NOT NULL,
    created_at   TEXT NOT NULL,
    revoked_at   TEXT
);
