//! API tokens: who may do what. A token is 32 random bytes (hex, prefixed
//! `wf_`), shown once when made; the store keeps only its SHA-256, so a
//! copied database grants nothing.
//!
//! Roles: `admin` (everything), `manager` (imports and POIs of the
//! buildings it names, by name, so a token can be made before its building
//! is first imported), `device` (reads, and map uploads).

use sha2::{Digest, Sha256};
use sqlx::Row;

use super::{Store, StoreError, name_key, now_ms};

/// What a token may do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Everything.
    Admin,
    /// Its buildings' imports, fields and POIs.
    Manager,
    /// A wearable: reads and map uploads.
    Device,
}

impl Role {
    /// The stored name.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::Admin => "admin",
            Role::Manager => "manager",
            Role::Device => "device",
        }
    }

    /// Parses a stored or typed name.
    pub fn parse(text: &str) -> Option<Role> {
        [Role::Admin, Role::Manager, Role::Device]
            .into_iter()
            .find(|r| r.as_str() == text)
    }
}

/// The holder of a valid token.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Principal {
    /// Token id (0 for the bootstrap admin token from the environment).
    pub token_id: i64,
    /// Its role.
    pub role: Role,
    /// For managers: the lower-cased names of their buildings.
    pub buildings: Vec<String>,
}

impl Principal {
    /// The bootstrap admin (`WAYFINDER_ADMIN_TOKEN`).
    pub fn bootstrap_admin() -> Principal {
        Principal {
            token_id: 0,
            role: Role::Admin,
            buildings: Vec::new(),
        }
    }

    /// Whether it may import or change the building named `name`.
    pub fn may_manage(&self, name: &str) -> bool {
        match self.role {
            Role::Admin => true,
            Role::Manager => self.buildings.contains(&name_key(name)),
            Role::Device => false,
        }
    }
}

/// The hex SHA-256 of a token, as stored.
pub fn token_hash(token: &str) -> String {
    hex::encode(Sha256::digest(token.as_bytes()))
}

impl Store {
    /// Makes a token; returns it (the only time it exists in clear) and its
    /// id. Managers need at least one building name.
    pub async fn create_token(
        &self,
        role: Role,
        buildings: &[String],
        label: Option<&str>,
    ) -> Result<(String, i64), StoreError> {
        if role == Role::Manager && buildings.iter().all(|b| b.trim().is_empty()) {
            return Err(super::buildings::invalid(
                "building",
                "a manager token needs the name of at least one building (--building NAME)",
            ));
        }
        let mut secret = [0u8; 32];
        getrandom::fill(&mut secret)
            .map_err(|e| StoreError::Corrupt(format!("no randomness for a token: {e}")))?;
        let token = format!("wf_{}", hex::encode(secret));
        let mut tx = self.begin_write().await?;
        let row = sqlx::query(self.sql(
            "INSERT INTO tokens (hash, role, label, created_ms, revoked) VALUES ($1, $2, $3, $4, 0) RETURNING id",
        ))
        .bind(token_hash(&token))
        .bind(role.as_str())
        .bind(label.map(str::to_string))
        .bind(now_ms())
        .fetch_one(&mut *tx)
        .await?;
        let id: i64 = row.try_get("id")?;
        if role == Role::Manager {
            let mut keys: Vec<String> = buildings.iter().map(|b| name_key(b)).collect();
            keys.sort();
            keys.dedup();
            for key in keys.into_iter().filter(|k| !k.is_empty()) {
                sqlx::query(
                    self.sql("INSERT INTO token_buildings (token_id, name_key) VALUES ($1, $2)"),
                )
                .bind(id)
                .bind(key)
                .execute(&mut *tx)
                .await?;
            }
        }
        tx.commit().await?;
        Ok((token, id))
    }

    /// The holder of `token`, if it is a valid, unrevoked token.
    pub async fn authenticate(&self, token: &str) -> Result<Option<Principal>, StoreError> {
        let row =
            sqlx::query(self.sql("SELECT id, role FROM tokens WHERE hash = $1 AND revoked = 0"))
                .bind(token_hash(token))
                .fetch_optional(&self.pool)
                .await?;
        let Some(row) = row else {
            return Ok(None);
        };
        let token_id: i64 = row.try_get("id")?;
        let role: String = row.try_get("role")?;
        let role = Role::parse(&role)
            .ok_or_else(|| StoreError::Corrupt(format!("unknown token role \"{role}\"")))?;
        let buildings = sqlx::query(
            self.sql("SELECT name_key FROM token_buildings WHERE token_id = $1 ORDER BY name_key"),
        )
        .bind(token_id)
        .fetch_all(&self.pool)
        .await?
        .iter()
        .map(|r| r.try_get("name_key"))
        .collect::<Result<Vec<String>, _>>()?;
        Ok(Some(Principal {
            token_id,
            role,
            buildings,
        }))
    }

    /// Revokes a token (it stops working at once).
    pub async fn revoke_token(&self, token_id: i64) -> Result<(), StoreError> {
        let done = sqlx::query(self.sql("UPDATE tokens SET revoked = 1 WHERE id = $1"))
            .bind(token_id)
            .execute(&self.pool)
            .await?;
        if done.rows_affected() == 0 {
            return Err(StoreError::NotFound(format!("no token has id {token_id}")));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::test_stores;

    #[tokio::test(flavor = "multi_thread")]
    async fn tokens_authenticate_by_hash_and_carry_their_buildings() {
        for store in test_stores::all("tokens").await {
            let (token, id) = store
                .create_token(
                    Role::Manager,
                    &["USC Office".into(), "usc office".into()],
                    None,
                )
                .await
                .expect("token");
            assert!(token.starts_with("wf_") && token.len() == 67);
            let p = store
                .authenticate(&token)
                .await
                .expect("db")
                .expect("valid");
            assert_eq!(p.role, Role::Manager);
            assert_eq!(p.buildings, ["usc office"]);
            assert!(p.may_manage("USC OFFICE") && !p.may_manage("Another"));
            assert!(store.authenticate("wf_nope").await.expect("db").is_none());
            // Only the hash is stored.
            let stored: String = sqlx::query("SELECT hash FROM tokens")
                .fetch_one(store.pool())
                .await
                .expect("row")
                .try_get("hash")
                .expect("hash");
            assert_eq!(stored, token_hash(&token));
            assert_ne!(stored, token);
            store.revoke_token(id).await.expect("revoke");
            assert!(store.authenticate(&token).await.expect("db").is_none());
            let none = store.create_token(Role::Manager, &[], None).await;
            assert!(matches!(none, Err(StoreError::Invalid(_))), "{none:?}");
        }
    }
}
