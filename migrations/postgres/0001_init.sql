-- weldforce service schema on PostgreSQL: the state of SQLite migrations 0001–0008 in one step.
--
-- Tables, columns and their meaning are those of ../0001_init.sql and the SQLite migrations
-- after it (read them for each column); only the types differ, so that every statement of
-- src/store runs unchanged on both backends:
--   REAL -> DOUBLE PRECISION, INTEGER -> BIGINT (the 0/1 flags stay integers: the same
--   MAX(), = 1 and CASE arithmetic as on SQLite), BLOB -> BYTEA;
--   every TEXT is COLLATE "C": byte order, as SQLite compares text (the keyset pagination of
--   exports, the merge of the statistics scan and every ORDER BY on ids depend on it);
--   measurements.rowid is an identity column standing in for SQLite's implicit rowid (the
--   insertion order: the weld key of the statistics and their summation order);
--   DESC indexes say NULLS LAST, SQLite's order for DESC (PostgreSQL's default is NULLS FIRST).
-- Later changes get their own numbered file here, beside the SQLite one of the same change.

CREATE TABLE sections (
    section_id        TEXT COLLATE "C" PRIMARY KEY NOT NULL,
    name              TEXT COLLATE "C" NOT NULL,
    line_speed_kmh    DOUBLE PRECISION NOT NULL,
    rail              TEXT COLLATE "C" NOT NULL,
    vehicle           TEXT COLLATE "C" NOT NULL,
    track             TEXT COLLATE "C" NOT NULL,
    created_at        TEXT COLLATE "C" NOT NULL,
    updated_at        TEXT COLLATE "C" NOT NULL,
    model_fingerprint TEXT COLLATE "C",
    contact_model     TEXT COLLATE "C" CHECK (contact_model IN ('linear', 'hertz', 'auto')),
    levels            TEXT COLLATE "C"
);

CREATE TABLE measurements (
    rowid                         BIGINT GENERATED ALWAYS AS IDENTITY UNIQUE,
    measurement_id                TEXT COLLATE "C" PRIMARY KEY NOT NULL,
    section_id                    TEXT COLLATE "C" NOT NULL REFERENCES sections(section_id),
    weld_id                       TEXT COLLATE "C" NOT NULL,
    measured_at                   TEXT COLLATE "C" NOT NULL,
    position_km                   DOUBLE PRECISION,
    rail_side                     TEXT COLLATE "C" CHECK (rail_side IN ('left', 'right')),
    sample_interval_mm            DOUBLE PRECISION NOT NULL,
    x0_mm                         DOUBLE PRECISION NOT NULL,
    samples                       BIGINT NOT NULL,
    heights_mm                    BYTEA NOT NULL,
    content_sha256                TEXT COLLATE "C" NOT NULL,
    max_abs_inclination_mrad      DOUBLE PRECISION NOT NULL,
    max_abs_inclination_25mm_mrad DOUBLE PRECISION NOT NULL,
    line_speed_kmh                DOUBLE PRECISION,
    line_speed_qi                 DOUBLE PRECISION,
    computed_at                   TEXT COLLATE "C",
    created_at                    TEXT COLLATE "C" NOT NULL,
    model_fingerprint             TEXT COLLATE "C",
    warnings                      TEXT COLLATE "C"
);
CREATE INDEX measurements_section_weld ON measurements (section_id, weld_id, measured_at);
CREATE INDEX measurements_measured_at ON measurements (measured_at);
CREATE INDEX measurements_latest ON measurements
    (section_id, weld_id, measured_at, measurement_id, max_abs_inclination_mrad, computed_at, rowid);
CREATE INDEX measurements_model ON measurements (section_id, model_fingerprint, measurement_id)
    WHERE computed_at IS NOT NULL;
CREATE INDEX measurements_unchecked ON measurements (measurement_id) WHERE warnings IS NULL;

CREATE TABLE results (
    measurement_id       TEXT COLLATE "C" NOT NULL REFERENCES measurements(measurement_id),
    speed_kmh            DOUBLE PRECISION NOT NULL,
    direction            TEXT COLLATE "C" NOT NULL CHECK (direction IN ('forward', 'reverse')),
    max_force_kn         DOUBLE PRECISION NOT NULL,
    min_force_kn         DOUBLE PRECISION NOT NULL,
    max_abs_force_kn     DOUBLE PRECISION NOT NULL,
    time_of_max_ms       DOUBLE PRECISION NOT NULL,
    position_of_max_mm   DOUBLE PRECISION NOT NULL,
    daf                  DOUBLE PRECISION NOT NULL,
    contact_loss         BIGINT NOT NULL,
    outside_linear_range BIGINT NOT NULL,
    qi                   DOUBLE PRECISION NOT NULL,
    computed_at          TEXT COLLATE "C" NOT NULL,
    contact_model        TEXT COLLATE "C" NOT NULL DEFAULT 'linear'
                         CHECK (contact_model IN ('linear', 'hertz')),
    contact_loss_ms      DOUBLE PRECISION NOT NULL DEFAULT 0,
    PRIMARY KEY (measurement_id, speed_kmh, direction)
);

CREATE TABLE jobs (
    job_id      TEXT COLLATE "C" PRIMARY KEY NOT NULL,
    kind        TEXT COLLATE "C" NOT NULL CHECK (kind IN ('ingest', 'recompute')),
    section_id  TEXT COLLATE "C" NOT NULL,
    status      TEXT COLLATE "C" NOT NULL
                CHECK (status IN ('queued', 'running', 'succeeded', 'failed')),
    total       BIGINT NOT NULL,
    done        BIGINT NOT NULL DEFAULT 0,
    failed      BIGINT NOT NULL DEFAULT 0,
    created_at  TEXT COLLATE "C" NOT NULL,
    updated_at  TEXT COLLATE "C" NOT NULL,
    finished_at TEXT COLLATE "C"
);
CREATE INDEX jobs_status ON jobs (status);

CREATE TABLE tasks (
    task_id        BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY,
    job_id         TEXT COLLATE "C" NOT NULL REFERENCES jobs(job_id),
    measurement_id TEXT COLLATE "C" NOT NULL REFERENCES measurements(measurement_id),
    status         TEXT COLLATE "C" NOT NULL
                   CHECK (status IN ('queued', 'running', 'done', 'failed')),
    attempts       BIGINT NOT NULL DEFAULT 0,
    lease_owner    TEXT COLLATE "C",
    lease_until    BIGINT,
    last_error     TEXT COLLATE "C",
    updated_at     TEXT COLLATE "C" NOT NULL
);
CREATE INDEX tasks_status ON tasks (status, task_id);
CREATE INDEX tasks_job ON tasks (job_id, status);
CREATE INDEX tasks_measurement ON tasks (measurement_id);

CREATE TABLE tokens (
    token_id     TEXT COLLATE "C" PRIMARY KEY NOT NULL,
    name         TEXT COLLATE "C" NOT NULL,
    scope        TEXT COLLATE "C" NOT NULL CHECK (scope IN ('ingest', 'read', 'admin')),
    token_sha256 BYTEA NOT NULL,
    created_at   TEXT COLLATE "C" NOT NULL,
    revoked_at   TEXT COLLATE "C"
);

CREATE TABLE measurement_forces (
    measurement_id           TEXT COLLATE "C" NOT NULL UNIQUE
                             REFERENCES measurements(measurement_id) ON DELETE CASCADE,
    section_id               TEXT COLLATE "C" NOT NULL,
    weld_id                  TEXT COLLATE "C" NOT NULL,
    measured_at              TEXT COLLATE "C" NOT NULL,
    max_abs_inclination_mrad DOUBLE PRECISION NOT NULL,
    forces                   BYTEA NOT NULL,
    nonlinear_line_speed     BIGINT NOT NULL DEFAULT 0,
    nonlinear_any_speed      BIGINT NOT NULL DEFAULT 0,
    PRIMARY KEY (section_id, weld_id, measured_at, measurement_id)
);

CREATE TABLE sessions (
    session_sha256 BYTEA PRIMARY KEY NOT NULL,
    token_id       TEXT COLLATE "C" NOT NULL REFERENCES tokens(token_id) ON DELETE CASCADE,
    scope          TEXT COLLATE "C" NOT NULL CHECK (scope IN ('ingest', 'read', 'admin')),
    created_at     TEXT COLLATE "C" NOT NULL,
    expires_at     BIGINT NOT NULL
);
CREATE INDEX sessions_token ON sessions (token_id, expires_at);
CREATE INDEX sessions_expiry ON sessions (expires_at);

CREATE TABLE welds (
    section_id                    TEXT COLLATE "C" NOT NULL,
    weld_id                       TEXT COLLATE "C" NOT NULL,
    measurement_id                TEXT COLLATE "C" NOT NULL,
    measured_at                   TEXT COLLATE "C" NOT NULL,
    position_km                   DOUBLE PRECISION,
    rail_side                     TEXT COLLATE "C",
    measurement_count             BIGINT NOT NULL,
    max_abs_inclination_mrad      DOUBLE PRECISION NOT NULL,
    max_abs_inclination_25mm_mrad DOUBLE PRECISION NOT NULL,
    computed_at                   TEXT COLLATE "C",
    line_speed_kmh                DOUBLE PRECISION NOT NULL,
    max_abs_force_kn              DOUBLE PRECISION,
    daf                           DOUBLE PRECISION,
    qi                            DOUBLE PRECISION,
    contact_loss                  BIGINT,
    model_fingerprint             TEXT COLLATE "C",
    stale                         BIGINT NOT NULL DEFAULT 0,
    warnings_count                BIGINT,
    contact_model                 TEXT COLLATE "C",
    contact_loss_ms               DOUBLE PRECISION,
    PRIMARY KEY (section_id, weld_id)
);
CREATE INDEX welds_force_desc ON welds (section_id, max_abs_force_kn DESC NULLS LAST, weld_id);
CREATE INDEX welds_qi_desc ON welds (section_id, qi DESC NULLS LAST, weld_id);
CREATE INDEX welds_daf_desc ON welds (section_id, daf DESC NULLS LAST, weld_id);
CREATE INDEX welds_loss_force_desc
    ON welds (section_id, contact_loss, max_abs_force_kn DESC NULLS LAST, weld_id);
CREATE INDEX welds_loss_qi_desc ON welds (section_id, contact_loss, qi DESC NULLS LAST, weld_id);
CREATE INDEX welds_stale ON welds (section_id) WHERE stale = 1;
CREATE INDEX welds_warned_force_desc ON welds (section_id, max_abs_force_kn DESC NULLS LAST, weld_id)
    WHERE warnings_count > 0;
CREATE INDEX welds_warned_qi_desc ON welds (section_id, qi DESC NULLS LAST, weld_id)
    WHERE warnings_count > 0;
CREATE INDEX welds_remeasured ON welds (section_id, weld_id) WHERE measurement_count >= 2;
