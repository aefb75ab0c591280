-- One-time sign-in codes of the dashboard: SQLite migration 0009 (read it for the columns).

CREATE TABLE sign_in_codes (
    code_sha256 BYTEA PRIMARY KEY NOT NULL,
    token_id    TEXT COLLATE "C" NOT NULL,
    expires_at  BIGINT NOT NULL
);
CREATE INDEX sign_in_codes_expiry ON sign_in_codes (expires_at);
