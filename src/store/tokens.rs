//! API tokens: `wf_<token_id>_<secret>`, stored as the SHA-256 of the whole token and
//! compared in constant time. The id part lets a lookup find the row without the secret.

use super::db::{on, Db, Ex};
use super::{now_text, random_hex, StoreError};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::fmt;
use std::str::FromStr;
use subtle::ConstantTimeEq;

/// What a token may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scope {
    /// Upload measurements (trolleys), and follow their jobs.
    Ingest,
    /// Read sections, measurements, results, statistics (dashboards).
    Read,
    /// Manage sections and tokens; implies ingest and read.
    Admin,
}

impl Scope {
    /// The scope's name.
    pub fn as_str(self) -> &'static str {
        match self {
            Scope::Ingest => "ingest",
            Scope::Read => "read",
            Scope::Admin => "admin",
        }
    }

    /// True when a token of this scope may do what `needed` guards.
    pub fn allows(self, needed: Scope) -> bool {
        self == Scope::Admin || self == needed
    }
}

impl fmt::Display for Scope {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Scope {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "ingest" => Ok(Scope::Ingest),
            "read" => Ok(Scope::Read),
            "admin" => Ok(Scope::Admin),
            other => Err(format!(
                "unknown scope '{}' (known: ingest, read, admin)",
                other.chars().take(40).collect::<String>()
            )),
        }
    }
}

/// A token's stored description (never the secret).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TokenInfo {
    /// Public id (the middle part of the token).
    pub token_id: String,
    /// Free-form name ("trolley 7").
    pub name: String,
    /// What it may do.
    pub scope: Scope,
    /// When it was created.
    pub created_at: String,
    /// When it was revoked, if it was.
    pub revoked_at: Option<String>,
}

#[derive(sqlx::FromRow)]
struct TokenRow {
    token_id: String,
    name: String,
    scope: String,
    token_sha256: Vec<u8>,
    created_at: String,
    revoked_at: Option<String>,
}

impl TokenRow {
    fn info(self) -> Result<TokenInfo, StoreError> {
        Ok(TokenInfo {
            scope: self.scope.parse().map_err(StoreError::Corrupt)?,
            token_id: self.token_id,
            name: self.name,
            created_at: self.created_at,
            revoked_at: self.revoked_at,
        })
    }
}

fn digest(token: &str) -> Vec<u8> {
    Sha256::digest(token.as_bytes()).to_vec()
}

/// Splits `wf_<id>_<secret>` into its id, or `None` when the shape is wrong.
fn token_id_of(token: &str) -> Option<&str> {
    let rest = token.strip_prefix("wf_")?;
    let (id, secret) = rest.split_once('_')?;
    let hexish = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_hexdigit());
    (hexish(id) && hexish(secret) && id.len() <= 32).then_some(id)
}

/// Creates a token; returns the token (shown once, never stored) and its description.
pub async fn create(
    ex: impl Into<Ex<'_>>,
    scope: Scope,
    name: &str,
) -> Result<(String, TokenInfo), StoreError> {
    let token_id = random_hex(8);
    let token = format!("wf_{token_id}_{}", random_hex(32));
    let created_at = now_text();
    on!(ex, c => sqlx::query(
        "INSERT INTO tokens (token_id, name, scope, token_sha256, created_at) \
         VALUES ($1, $2, $3, $4, $5)",
    )
    .bind(&token_id)
    .bind(name)
    .bind(scope.as_str())
    .bind(digest(&token))
    .bind(&created_at)
    .execute(&mut *c)
    .await?
    .rows_affected());
    Ok((
        token,
        TokenInfo {
            token_id,
            name: name.to_string(),
            scope,
            created_at,
            revoked_at: None,
        },
    ))
}

/// The description of a presented token when it is known, unrevoked and its hash matches.
pub async fn verify(ex: impl Into<Ex<'_>>, token: &str) -> Result<Option<TokenInfo>, StoreError> {
    let Some(id) = token_id_of(token) else {
        return Ok(None);
    };
    let row: Option<TokenRow> = on!(ex, c => sqlx::query_as(
        "SELECT token_id, name, scope, token_sha256, created_at, revoked_at FROM tokens \
         WHERE token_id = $1",
    )
    .bind(id)
    .fetch_optional(&mut *c)
    .await?);
    let presented = digest(token);
    match row {
        Some(r) if bool::from(r.token_sha256.ct_eq(&presented)) && r.revoked_at.is_none() => {
            Ok(Some(r.info()?))
        }
        _ => Ok(None),
    }
}

/// Every token's description, newest first.
pub async fn list(ex: impl Into<Ex<'_>>) -> Result<Vec<TokenInfo>, StoreError> {
    let rows: Vec<TokenRow> = on!(ex, c => sqlx::query_as(
        "SELECT token_id, name, scope, token_sha256, created_at, revoked_at FROM tokens \
         ORDER BY created_at DESC, token_id",
    )
    .fetch_all(&mut *c)
    .await?);
    rows.into_iter().map(TokenRow::info).collect()
}

/// Revokes a token and ends its dashboard sessions in the same transaction; `false` when no
/// unrevoked token has that id.
pub async fn revoke(db: &Db, token_id: &str) -> Result<bool, StoreError> {
    let mut tx = super::begin_write(db).await?;
    let affected = on!(&mut tx, c => sqlx::query(
        "UPDATE tokens SET revoked_at = $1 WHERE token_id = $2 AND revoked_at IS NULL",
    )
    .bind(now_text())
    .bind(token_id)
    .execute(&mut *c)
    .await?
    .rows_affected());
    // Also when the token was revoked already: a session must never outlive its token.
    super::sessions::revoke_for_token(&mut tx, token_id).await?;
    tx.commit().await?;
    Ok(affected == 1)
}

/// The description of an unrevoked token by its public id (the one-time sign-in link keeps
/// only the id, not the secret).
pub async fn active_by_id(
    ex: impl Into<Ex<'_>>,
    token_id: &str,
) -> Result<Option<TokenInfo>, StoreError> {
    let row: Option<TokenRow> = on!(ex, c => sqlx::query_as(
        "SELECT token_id, name, scope, token_sha256, created_at, revoked_at FROM tokens \
         WHERE token_id = $1 AND revoked_at IS NULL",
    )
    .bind(token_id)
    .fetch_optional(&mut *c)
    .await?);
    row.map(TokenRow::info).transpose()
}

/// The public id of a well-shaped token string (`wf_<id>_<secret>`), without checking it.
pub fn public_id(token: &str) -> Option<&str> {
    token_id_of(token)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scopes_imply_as_documented() {
        assert!(Scope::Admin.allows(Scope::Read) && Scope::Admin.allows(Scope::Ingest));
        assert!(!Scope::Read.allows(Scope::Ingest) && !Scope::Ingest.allows(Scope::Read));
        assert!(!Scope::Read.allows(Scope::Admin));
        assert_eq!("read".parse::<Scope>().unwrap(), Scope::Read);
        assert!("root".parse::<Scope>().is_err());
    }

    #[test]
    fn token_shape_is_checked_before_lookup() {
        assert_eq!(token_id_of("wf_abcd12_ffee"), Some("abcd12"));
        assert_eq!(token_id_of("wf_abcd12"), None);
        assert_eq!(token_id_of("Bearer x"), None);
        assert_eq!(token_id_of("wf_zz_ff"), None);
    }
}
