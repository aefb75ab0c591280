//! One-time sign-in codes of the dashboard (`weldforce demo` prints a link with one): bounded,
//! expiring, used once, and kept only as hashes of the codes.

use crate::store::tokens;
use sha2::{Digest, Sha256};
use std::time::{Duration, Instant};

/// Most one-time sign-in codes pending at once; beyond it the least recently made go first.
pub const MAX_PENDING_SIGN_IN_CODES: usize = 256;

/// A pending one-time sign-in: the public id of the token it signs in with (not the secret:
/// the process keeps no token in memory), and when the code expires.
#[derive(Debug, Clone)]
struct PendingSignIn {
    token_id: String,
    expires: Instant,
}

/// Pending one-time sign-in codes by SHA-256 of the code (the codes themselves are not kept),
/// at most a fixed number: quick_cache evicts the coldest beyond it, and expired codes are
/// dropped whenever a new one is made.
pub struct SignInCodes {
    pending: quick_cache::sync::Cache<[u8; 32], PendingSignIn>,
}

impl std::fmt::Debug for SignInCodes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SignInCodes")
            .field("pending", &self.pending.len())
            .finish()
    }
}

impl SignInCodes {
    /// At most `capacity` pending codes.
    pub fn new(capacity: usize) -> Self {
        Self {
            pending: quick_cache::sync::Cache::new(capacity),
        }
    }

    /// A fresh code for `token`, valid for `ttl`.
    pub fn issue(&self, token: &str, ttl: Duration) -> String {
        let code = crate::store::random_hex(24);
        let now = Instant::now();
        self.pending.retain(|_, p| p.expires > now);
        self.pending.insert(
            code_key(&code),
            PendingSignIn {
                // A malformed token gives a code that signs nobody in (no token has an empty id).
                token_id: tokens::public_id(token).unwrap_or_default().to_string(),
                expires: now + ttl,
            },
        );
        code
    }

    /// Consumes a code: the token id it signs in with, if it is pending and unexpired.
    pub fn redeem(&self, code: &str) -> Option<String> {
        self.pending
            .remove(&code_key(code))
            .map(|(_, p)| p)
            .filter(|p| p.expires > Instant::now())
            .map(|p| p.token_id)
    }
}

fn code_key(code: &str) -> [u8; 32] {
    Sha256::digest(code.as_bytes()).into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_time_links_work_once_and_keep_no_secret() {
        let codes = SignInCodes::new(8);
        let code = codes.issue("wf_0a1b_ffee", Duration::from_secs(60));
        assert_eq!(codes.redeem(&code).as_deref(), Some("0a1b"));
        assert_eq!(codes.redeem(&code), None);
    }

    #[test]
    fn pending_codes_are_bounded() {
        let codes = SignInCodes::new(MAX_PENDING_SIGN_IN_CODES);
        for _ in 0..MAX_PENDING_SIGN_IN_CODES * 4 {
            codes.issue("wf_0a1b_ffee", Duration::from_secs(60));
        }
        let n = codes.pending.len();
        assert!(n <= MAX_PENDING_SIGN_IN_CODES, "{n}");
    }

    #[test]
    fn expired_codes_are_refused_and_dropped() {
        let codes = SignInCodes::new(8);
        let old = codes.issue("wf_0a1b_ffee", Duration::ZERO);
        codes.issue("wf_0a1b_ffee", Duration::from_secs(60));
        assert_eq!(codes.pending.len(), 1, "the expired code was dropped");
        assert_eq!(codes.redeem(&old), None);
        let gone = codes.issue("wf_0a1b_ffee", Duration::ZERO);
        assert_eq!(codes.redeem(&gone), None);
    }
}
