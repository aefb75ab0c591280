-- weldforce service schema, version 9: one-time sign-in codes of the dashboard in the database
-- (issue 14), so that a link printed by one instance signs in on any instance of a shared
-- PostgreSQL database; SQLite keeps them the same way, so both backends have one code path.
--
-- sign_in_codes  one pending one-time link (`weldforce demo` prints one). Used once: redeeming
--                deletes the row. At most store::sign_in_codes::MAX_PENDING rows; expired rows
--                are purged whenever a code is made.
--   code_sha256  BLOB PK   SHA-256 of the code (the code itself is never stored)
--   token_id     TEXT      public id of the token it signs in with (never the secret); checked
--                          again, unrevoked and of read scope, when the link is used
--   expires_at   INTEGER   unix seconds

CREATE TABLE sign_in_codes (
    code_sha256 BLOB PRIMARY KEY NOT NULL,
    token_id    TEXT NOT NULL,
    expires_at  INTEGER NOT NULL
) WITHOUT ROWID;
CREATE INDEX sign_in_codes_expiry ON sign_in_codes (expires_at);
