//! Who is calling: the `Authorization: Bearer TOKEN` header, checked
//! against the store (or the bootstrap `WAYFINDER_ADMIN_TOKEN`). No header
//! is an anonymous caller (public reads only); a header that is malformed
//! or names no valid token is a 401 at once, whatever the route.

use axum::extract::FromRequestParts;
use axum::http::header::AUTHORIZATION;
use axum::http::request::Parts;
use sha2::{Digest, Sha256};

use super::AppState;
use super::error::ApiError;
use crate::store::tokens::{Principal, Role};

/// The caller: `None` when anonymous.
#[derive(Debug, Clone)]
pub struct Caller(pub Option<Principal>);

impl FromRequestParts<AppState> for Caller {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let Some(value) = parts.headers.get(AUTHORIZATION) else {
            return Ok(Caller(None));
        };
        let token = value
            .to_str()
            .ok()
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim)
            .filter(|t| !t.is_empty())
            .ok_or_else(|| {
                ApiError::unauthorized("the Authorization header must be \"Bearer TOKEN\"")
            })?;
        if let Some(admin) = &state.admin_token
            && same_secret(admin, token)
        {
            return Ok(Caller(Some(Principal::bootstrap_admin())));
        }
        match state.store.authenticate(token).await? {
            Some(p) => Ok(Caller(Some(p))),
            None => Err(ApiError::unauthorized(
                "the token is not valid (unknown or revoked)",
            )),
        }
    }
}

impl Caller {
    /// The principal, or 401 for an anonymous caller.
    pub fn required(&self) -> Result<&Principal, ApiError> {
        self.0.as_ref().ok_or_else(|| {
            ApiError::unauthorized("this needs a token: Authorization: Bearer TOKEN")
        })
    }

    /// 401 when anonymous, 403 unless it may manage the building `name`.
    pub fn must_manage(&self, name: &str) -> Result<&Principal, ApiError> {
        let p = self.required()?;
        if p.may_manage(name) {
            Ok(p)
        } else {
            Err(ApiError::forbidden(format!(
                "this {} token may not change the building \"{}\"",
                p.role.as_str(),
                name.trim()
            )))
        }
    }

    /// 401 when anonymous, 403 unless an admin.
    pub fn must_be_admin(&self) -> Result<&Principal, ApiError> {
        let p = self.required()?;
        if p.role == Role::Admin {
            Ok(p)
        } else {
            Err(ApiError::forbidden(format!(
                "only an admin token may do this, not a {} token",
                p.role.as_str()
            )))
        }
    }

    /// Whether it may read a building that is not public.
    pub fn may_read_private(&self, name: &str) -> bool {
        match &self.0 {
            None => false,
            Some(p) => p.role != Role::Manager || p.may_manage(name),
        }
    }
}

/// Compares two secrets in time independent of where they differ (by
/// their digests, so lengths leak nothing either).
fn same_secret(a: &str, b: &str) -> bool {
    let (da, db) = (Sha256::digest(a.as_bytes()), Sha256::digest(b.as_bytes()));
    da.iter()
        .zip(db.iter())
        .fold(0u8, |acc, (x, y)| acc | (x ^ y))
        == 0
}

/// A caller that must hold a valid token: anonymous requests are a 401
/// before anything else of the request (its body) is read.
#[derive(Debug, Clone)]
pub struct Signed(pub Caller);

impl FromRequestParts<AppState> for Signed {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &AppState) -> Result<Self, ApiError> {
        let caller = Caller::from_request_parts(parts, state).await?;
        caller.required()?;
        Ok(Signed(caller))
    }
}

impl std::ops::Deref for Signed {
    type Target = Caller;
    fn deref(&self) -> &Caller {
        &self.0
    }
}
