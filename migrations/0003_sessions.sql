-- weldforce service schema, version 3: server-side dashboard sessions.
--
-- The dashboard cookie carries a random session id, never an API token: a stolen cookie is
-- worth one session (read access through the cookie only, at most 12 h, revocable), not a
-- bearer token. Only the SHA-256 of the id is kept, like tokens.
--
-- sessions      one per dashboard sign-in (form or one-time link).
--   session_sha256 BLOB PK   SHA-256 of the session id (the id itself is never stored)
--   token_id       TEXT FK -> tokens   the token it was created from; revoking that token
--                                      deletes its sessions (store::tokens::revoke)
--   scope          TEXT      the token's scope when the session was made; checked again on use
--   created_at     TEXT      UTC RFC 3339
--   expires_at     INTEGER   unix seconds; expired rows are refused and purged on the next sign-in

CREATE TABLE sessions (
    session_sha256 BLOB PRIMARY KEY NOT NULL,
    token_id       TEXT NOT NULL REFERENCES tokens(token_id) ON DELETE CASCADE,
    scope          TEXT NOT NULL CHECK (scope IN ('ingest', 'read', 'admin')),
    created_at     TEXT NOT NULL,
    expires_at     INTEGER NOT NULL
) WITHOUT ROWID;
-- Revocation and the per-token cap look sessions up by token; the purge by expiry.
CREATE INDEX sessions_token ON sessions (token_id, expires_at);
CREATE INDEX sessions_expiry ON sessions (expires_at);
