//! One-time sign-in codes of the dashboard (migration 0009): hashed, expiring, used once,
//! bounded in number, and in the database so that every instance honours every link.

use super::db::{on, Db, Ex};
use super::{begin_write, now_unix, random_hex, StoreError};
use sha2::{Digest, Sha256};
use std::time::Duration;

/// Most codes pending at once; beyond it the ones that expire first go.
pub const MAX_PENDING: i64 = 256;

fn digest(code: &str) -> Vec<u8> {
    Sha256::digest(code.as_bytes()).to_vec()
}

/// A fresh code that signs in once with the token `token_id` within `ttl`. Expired codes are
/// purged, and the oldest beyond [`MAX_PENDING`], in the same transaction.
pub async fn issue(db: &Db, token_id: &str, ttl: Duration) -> Result<String, StoreError> {
    let code = random_hex(24);
    let hash = digest(&code);
    let now = now_unix();
    let expires_at = now.saturating_add(i64::try_from(ttl.as_secs()).unwrap_or(i64::MAX));
    let mut tx = begin_write(db).await?;
    on!(&mut tx, c => {
        sqlx::query("DELETE FROM sign_in_codes WHERE expires_at <= $1")
            .bind(now)
            .execute(&mut *c)
            .await?;
        sqlx::query(
            "INSERT INTO sign_in_codes (code_sha256, token_id, expires_at) VALUES ($1, $2, $3)",
        )
        .bind(&hash)
        .bind(token_id)
        .bind(expires_at)
        .execute(&mut *c)
        .await?;
        // The new code and the newest others (ties within a second may go either way).
        sqlx::query(
            "DELETE FROM sign_in_codes WHERE code_sha256 <> $1 AND code_sha256 NOT IN \
             (SELECT code_sha256 FROM sign_in_codes WHERE code_sha256 <> $1 \
              ORDER BY expires_at DESC LIMIT $2)",
        )
        .bind(&hash)
        .bind(MAX_PENDING - 1)
        .execute(&mut *c)
        .await?;
    });
    tx.commit().await?;
    Ok(code)
}

/// Consumes a code: the token id it signs in with, if it was pending and has not expired.
/// A code is redeemed at most once, also by two instances at the same moment (one DELETE
/// finds the row).
pub async fn redeem(ex: impl Into<Ex<'_>>, code: &str) -> Result<Option<String>, StoreError> {
    let row: Option<(String, i64)> = on!(ex, c => sqlx::query_as(
        "DELETE FROM sign_in_codes WHERE code_sha256 = $1 RETURNING token_id, expires_at",
    )
    .bind(digest(code))
    .fetch_optional(&mut *c)
    .await?);
    Ok(row.filter(|(_, exp)| *exp > now_unix()).map(|(t, _)| t))
}

/// Codes pending (expired ones not yet purged included), for tests.
pub async fn count(ex: impl Into<Ex<'_>>) -> Result<i64, StoreError> {
    let (n,): (i64,) = on!(ex, c => sqlx::query_as("SELECT COUNT(*) FROM sign_in_codes")
        .fetch_one(&mut *c)
        .await?);
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn codes_work_once_expire_and_are_bounded() {
        let dir = tempfile::tempdir().unwrap();
        let db = crate::store::open(&dir.path().join("c.db"), 2)
            .await
            .unwrap();
        let code = issue(&db, "0a1b", Duration::from_secs(60)).await.unwrap();
        assert_eq!(redeem(&db, &code).await.unwrap().as_deref(), Some("0a1b"));
        assert_eq!(redeem(&db, &code).await.unwrap(), None, "used once");
        let old = issue(&db, "0a1b", Duration::ZERO).await.unwrap();
        assert_eq!(redeem(&db, &old).await.unwrap(), None, "expired");
        let _expired = issue(&db, "0a1b", Duration::ZERO).await.unwrap();
        issue(&db, "0a1b", Duration::from_secs(60)).await.unwrap();
        assert_eq!(count(&db).await.unwrap(), 1, "the expired code was purged");
        let mut newest = String::new();
        for _ in 0..MAX_PENDING + 8 {
            newest = issue(&db, "0a1b", Duration::from_secs(60)).await.unwrap();
        }
        assert_eq!(count(&db).await.unwrap(), MAX_PENDING);
        assert!(
            redeem(&db, &newest).await.unwrap().is_some(),
            "the newest survives"
        );
        assert_eq!(redeem(&db, "not a code").await.unwrap(), None);
    }
}
