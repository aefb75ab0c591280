//! One-time sign-in codes of the dashboard (`weldforce demo` prints a link with one): bounded,
//! expiring, used once, kept only as hashes, in the database (`store::sign_in_codes`), so a
//! link made by one instance works on every instance of a shared database.

use super::AppState;
use crate::store::{sign_in_codes, tokens, StoreError};
use std::time::Duration;

/// A fresh code for `token`, valid for `ttl`. Only the token's public id is kept with it
/// (not the secret); a malformed token gives a code that signs nobody in (no token has an
/// empty id).
pub async fn issue(state: &AppState, token: &str, ttl: Duration) -> Result<String, StoreError> {
    let token_id = tokens::public_id(token).unwrap_or_default();
    sign_in_codes::issue(&state.db, token_id, ttl).await
}

/// Consumes a code: the token id it signs in with, if it is pending and unexpired.
pub async fn redeem(state: &AppState, code: &str) -> Result<Option<String>, StoreError> {
    sign_in_codes::redeem(&state.db, code).await
}
