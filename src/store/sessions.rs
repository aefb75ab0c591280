//! Dashboard sessions: the value of the dashboard cookie is a random session id, never an
//! API token. A session is bound to the token it was made from and to that token's scope,
//! expires after a fixed lifetime, and is deleted on sign-out and when its token is revoked.
//! Only the SHA-256 of the id is stored, so a copy of the database holds no usable cookie.

use super::db::{on, Db, Ex};
use super::tokens::{Scope, TokenInfo};
use super::{begin_write, now_text, now_unix, random_hex, StoreError};
use sha2::{Digest, Sha256};
use std::time::Duration;

/// Random bytes of a session id (256 bits: guessing one is hopeless).
const SESSION_ID_BYTES: usize = 32;

/// Live sessions kept per token: signing in again beyond this drops the oldest, so a token
/// holder who loops on the sign-in form cannot grow the table without bound.
pub const MAX_SESSIONS_PER_TOKEN: i64 = 64;

/// A session id as the cookie carries it: 64 lowercase hex digits, nothing else.
fn well_formed(id: &str) -> bool {
    id.len() == SESSION_ID_BYTES * 2 && id.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'))
}

fn digest(id: &str) -> Vec<u8> {
    Sha256::digest(id.as_bytes()).to_vec()
}

#[derive(sqlx::FromRow)]
struct SessionRow {
    token_id: String,
    name: String,
    scope: String,
    created_at: String,
}

/// Creates a session for `token` valid for `ttl`, purging expired sessions and the oldest
/// ones of this token beyond [`MAX_SESSIONS_PER_TOKEN`]. Returns the session id (shown once,
/// to go into the cookie).
pub async fn create(db: &Db, token: &TokenInfo, ttl: Duration) -> Result<String, StoreError> {
    let id = random_hex(SESSION_ID_BYTES);
    let hash = digest(&id);
    let now = now_unix();
    let expires_at = now.saturating_add(i64::try_from(ttl.as_secs()).unwrap_or(i64::MAX));
    let mut tx = begin_write(db).await?;
    // Clean-up rides on sign-in: sessions are made rarely, and this keeps the table at the
    // live sessions without a background task.
    purge_expired_with(&mut tx, now).await?;
    on!(&mut tx, c => {
        sqlx::query(
            "INSERT INTO sessions (session_sha256, token_id, scope, created_at, expires_at) \
             VALUES ($1, $2, $3, $4, $5)",
        )
        .bind(&hash)
        .bind(&token.token_id)
        .bind(token.scope.as_str())
        .bind(now_text())
        .bind(expires_at)
        .execute(&mut *c)
        .await?;
        // Keep the new session and the newest others (every session has the same lifetime,
        // so the latest expiry is the newest; ties within a second may go either way).
        sqlx::query(
            "DELETE FROM sessions WHERE token_id = $1 AND session_sha256 <> $2 \
             AND session_sha256 NOT IN (SELECT session_sha256 FROM sessions \
               WHERE token_id = $1 AND session_sha256 <> $2 ORDER BY expires_at DESC LIMIT $3)",
        )
        .bind(&token.token_id)
        .bind(&hash)
        .bind(MAX_SESSIONS_PER_TOKEN - 1)
        .execute(&mut *c)
        .await?;
    });
    tx.commit().await?;
    Ok(id)
}

/// The token behind a presented session id, when the session exists, has not expired, and
/// its token is unrevoked and still of the session's scope. The scope is the session's.
pub async fn verify(ex: impl Into<Ex<'_>>, id: &str) -> Result<Option<TokenInfo>, StoreError> {
    if !well_formed(id) {
        return Ok(None);
    }
    let row: Option<SessionRow> = on!(ex, c => sqlx::query_as(
        "SELECT t.token_id, t.name, s.scope, t.created_at FROM sessions s \
         JOIN tokens t ON t.token_id = s.token_id \
         WHERE s.session_sha256 = $1 AND s.expires_at > $2 \
           AND t.revoked_at IS NULL AND t.scope = s.scope",
    )
    .bind(digest(id))
    .bind(now_unix())
    .fetch_optional(&mut *c)
    .await?);
    row.map(|r| {
        Ok(TokenInfo {
            scope: r.scope.parse::<Scope>().map_err(StoreError::Corrupt)?,
            token_id: r.token_id,
            name: r.name,
            created_at: r.created_at,
            revoked_at: None,
        })
    })
    .transpose()
}

/// Ends a session (sign-out); `false` when no session has that id.
pub async fn revoke(ex: impl Into<Ex<'_>>, id: &str) -> Result<bool, StoreError> {
    if !well_formed(id) {
        return Ok(false);
    }
    let r = on!(ex, c => sqlx::query("DELETE FROM sessions WHERE session_sha256 = $1")
        .bind(digest(id))
        .execute(&mut *c)
        .await?
        .rows_affected());
    Ok(r > 0)
}

/// Deletes every session of a token (on its revocation); returns how many there were.
pub async fn revoke_for_token(ex: impl Into<Ex<'_>>, token_id: &str) -> Result<u64, StoreError> {
    Ok(
        on!(ex, c => sqlx::query("DELETE FROM sessions WHERE token_id = $1")
        .bind(token_id)
        .execute(&mut *c)
        .await?
        .rows_affected()),
    )
}

/// Deletes expired sessions; returns how many.
pub async fn purge_expired(ex: impl Into<Ex<'_>>) -> Result<u64, StoreError> {
    purge_expired_with(ex, now_unix()).await
}

async fn purge_expired_with(ex: impl Into<Ex<'_>>, now: i64) -> Result<u64, StoreError> {
    Ok(
        on!(ex, c => sqlx::query("DELETE FROM sessions WHERE expires_at <= $1")
        .bind(now)
        .execute(&mut *c)
        .await?
        .rows_affected()),
    )
}

/// Sessions stored (live or not yet purged), for tests and metrics.
pub async fn count(ex: impl Into<Ex<'_>>) -> Result<i64, StoreError> {
    let (n,): (i64,) = on!(ex, c => sqlx::query_as("SELECT COUNT(*) FROM sessions")
        .fetch_one(&mut *c)
        .await?);
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_well_formed_ids_reach_the_database() {
        assert!(well_formed(&"ab".repeat(32)));
        assert!(!well_formed(&"AB".repeat(32)));
        assert!(!well_formed("wf_0011_ffee"));
        assert!(!well_formed(&"a".repeat(63)));
        assert!(!well_formed(""));
    }

    #[tokio::test]
    async fn sessions_follow_their_token() {
        let dir = tempfile::tempdir().unwrap();
        let pool = crate::store::open(&dir.path().join("s.db"), 2)
            .await
            .unwrap();
        let (_, info) = crate::store::tokens::create(&pool, Scope::Read, "t")
            .await
            .unwrap();
        let day = Duration::from_secs(86_400);
        let a = create(&pool, &info, day).await.unwrap();
        let b = create(&pool, &info, day).await.unwrap();
        assert_ne!(a, b);
        assert_eq!(
            verify(&pool, &a).await.unwrap().map(|t| t.scope),
            Some(Scope::Read)
        );
        // Sign-out ends one session only.
        assert!(revoke(&pool, &a).await.unwrap());
        assert!(verify(&pool, &a).await.unwrap().is_none());
        assert!(verify(&pool, &b).await.unwrap().is_some());
        // An expired session is refused, and purged on the next sign-in.
        let gone = create(&pool, &info, Duration::ZERO).await.unwrap();
        assert!(verify(&pool, &gone).await.unwrap().is_none());
        let _c = create(&pool, &info, day).await.unwrap();
        assert_eq!(count(&pool).await.unwrap(), 2);
        create(&pool, &info, Duration::ZERO).await.unwrap();
        assert_eq!(purge_expired(&pool).await.unwrap(), 1);
        // Revoking the token ends all of its sessions.
        assert!(crate::store::tokens::revoke(&pool, &info.token_id)
            .await
            .unwrap());
        assert!(verify(&pool, &b).await.unwrap().is_none());
        assert_eq!(count(&pool).await.unwrap(), 0);
    }

    #[tokio::test]
    async fn sessions_per_token_are_capped() {
        let dir = tempfile::tempdir().unwrap();
        let pool = crate::store::open(&dir.path().join("s.db"), 2)
            .await
            .unwrap();
        let (_, info) = crate::store::tokens::create(&pool, Scope::Admin, "t")
            .await
            .unwrap();
        for _ in 0..MAX_SESSIONS_PER_TOKEN + 5 {
            let id = create(&pool, &info, Duration::from_secs(3600))
                .await
                .unwrap();
            // The session just made always survives the trim.
            assert!(verify(&pool, &id).await.unwrap().is_some());
        }
        assert_eq!(count(&pool).await.unwrap(), MAX_SESSIONS_PER_TOKEN);
    }
}
