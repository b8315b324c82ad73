//! The server's store: one database, SQLite (the default, one file, WAL) or
//! PostgreSQL (several server processes on one database), the single source
//! of truth behind both the HTTP and the Zenoh faces.
//!
//! One implementation serves both databases through sqlx's runtime-chosen
//! `Any` driver: the SQL is the same text for both (written with `$1`
//! placeholders, rewritten to SQLite's `?1`), the tables are the same in
//! each dialect (`migrations/sqlite`, `migrations/postgres`), and what
//! differs (how a write transaction starts, connection settings) is a
//! [`Dialect`] switch. Every store test runs on both.
//!
//! - [`buildings`]: import, search by name and by GPS, get, patch, delete.
//! - [`pois`]: list and search, create, replace, delete.
//! - [`maps`]: shared traversability maps: fused uploads, tiles, grids.
//! - [`tokens`]: API tokens and their roles.
//! - `migrations`: the tables, embedded in the binary.

pub mod buildings;
pub mod maps;
mod migrations;
pub mod pois;
pub mod tokens;

use std::path::Path;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use sqlx::any::{AnyPoolOptions, install_default_drivers};
use sqlx::{AnyPool, AssertSqlSafe, Executor, SqlSafeStr};
use wayfinder_api::BuildingError;

/// Which database the store talks to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialect {
    /// SQLite (a file; one writer at a time).
    Sqlite,
    /// PostgreSQL.
    Postgres,
}

/// What can go wrong in the store. `NotFound`, `Conflict` and `Invalid`
/// are the caller's doing and say what; `Database` is ours.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// No such thing.
    #[error("{0}")]
    NotFound(String),
    /// It clashes with what is stored (a duplicate name, say).
    #[error("{0}")]
    Conflict(String),
    /// The input breaks a rule; nothing was stored.
    #[error("{0}")]
    Invalid(BuildingError),
    /// The database failed.
    #[error("database: {0}")]
    Database(#[from] sqlx::Error),
    /// A stored value could not be read back (a corrupt row).
    #[error("stored data: {0}")]
    Corrupt(String),
}

/// The store.
#[derive(Debug, Clone)]
pub struct Store {
    pool: AnyPool,
    dialect: Dialect,
}

impl Store {
    /// Opens the database at `url` and applies the migrations.
    /// `sqlite://PATH` creates the file (and its folder) if missing;
    /// `sqlite::memory:` is a private in-memory database (tests);
    /// `postgres://...` connects to a server.
    pub async fn open(url: &str) -> Result<Store, StoreError> {
        install_default_drivers();
        let (dialect, url) = if let Some(rest) = url.strip_prefix("sqlite:") {
            (Dialect::Sqlite, sqlite_url(rest)?)
        } else if url.starts_with("postgres://") || url.starts_with("postgresql://") {
            (Dialect::Postgres, url.to_string())
        } else {
            return Err(StoreError::Corrupt(format!(
                "unsupported database URL \"{url}\": use sqlite://PATH or postgres://..."
            )));
        };
        let memory = url.contains(":memory:");
        let options = AnyPoolOptions::new()
            // One in-memory SQLite database lives as long as its connection.
            .max_connections(match (dialect, memory) {
                (Dialect::Sqlite, true) => 1,
                (Dialect::Sqlite, false) => 8,
                (Dialect::Postgres, _) => 16,
            })
            .min_connections(usize::from(memory) as u32)
            .idle_timeout((!memory).then_some(Duration::from_secs(600)))
            .max_lifetime((!memory).then_some(Duration::from_secs(1800)))
            .acquire_timeout(Duration::from_secs(10));
        let options = if dialect == Dialect::Sqlite {
            options.after_connect(|conn, _| {
                Box::pin(async move {
                    // WAL: readers never wait for the writer; NORMAL sync is
                    // durable across process crashes in WAL mode.
                    conn.execute("PRAGMA journal_mode = WAL").await?;
                    conn.execute("PRAGMA synchronous = NORMAL").await?;
                    conn.execute("PRAGMA foreign_keys = ON").await?;
                    conn.execute("PRAGMA busy_timeout = 10000").await?;
                    Ok(())
                })
            })
        } else {
            options
        };
        let pool = options.connect(&url).await?;
        migrations::migrations(dialect)
            .run(&pool)
            .await
            .map_err(|e| StoreError::Database(e.into()))?;
        Ok(Store { pool, dialect })
    }

    /// The database in use.
    pub fn dialect(&self) -> Dialect {
        self.dialect
    }

    /// The connection pool (for metrics: size and idle connections).
    pub fn pool(&self) -> &AnyPool {
        &self.pool
    }

    /// Whether the database answers (for `/healthz`).
    pub async fn ping(&self) -> Result<(), StoreError> {
        sqlx::query("SELECT 1").execute(&self.pool).await?;
        Ok(())
    }

    /// Closes every connection (at shutdown).
    pub async fn close(&self) {
        self.pool.close().await;
    }

    /// A statement in this database's placeholder syntax: the text is
    /// written with `$1`, `$2`...; SQLite reads them as `?1`, `?2`...
    fn sql(&self, text: &'static str) -> impl SqlSafeStr {
        AssertSqlSafe(match self.dialect {
            Dialect::Postgres => text.to_string(),
            Dialect::Sqlite => text.replace('$', "?"),
        })
    }

    /// Starts a transaction that will write. SQLite takes the write lock at
    /// once (`BEGIN IMMEDIATE`), so that two writers queue on the busy
    /// timeout instead of one failing when it upgrades a read lock.
    async fn begin_write(&self) -> Result<sqlx::Transaction<'static, sqlx::Any>, StoreError> {
        Ok(match self.dialect {
            Dialect::Sqlite => self.pool.begin_with("BEGIN IMMEDIATE").await?,
            Dialect::Postgres => self.pool.begin().await?,
        })
    }
}

/// `sqlite:` URL rest (`//PATH`, `PATH` or `:memory:`) to a URL that creates
/// the file, making its folder first.
fn sqlite_url(rest: &str) -> Result<String, StoreError> {
    let rest = rest.strip_prefix("//").unwrap_or(rest);
    if rest.starts_with(":memory:") {
        return Ok("sqlite::memory:".to_string());
    }
    let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
    if let Some(dir) = Path::new(path).parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).map_err(|e| {
            StoreError::Corrupt(format!("cannot create the folder {}: {e}", dir.display()))
        })?;
    }
    let query = if query.is_empty() {
        "mode=rwc".to_string()
    } else {
        query.to_string()
    };
    Ok(format!("sqlite://{path}?{query}"))
}

/// Now, unix milliseconds.
pub(crate) fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as i64)
}

/// The key names are compared by: trimmed and lower-cased.
pub fn name_key(name: &str) -> String {
    name.trim().to_lowercase()
}

/// A `LIKE` pattern matching `text` anywhere, with `%`, `_` and the escape
/// character itself taken literally (a search for "50%" finds "50%", not
/// everything).
fn contains_pattern(text: &str) -> String {
    let mut p = String::with_capacity(text.len() + 2);
    p.push('%');
    for c in name_key(text).chars() {
        if matches!(c, '%' | '_' | '\\') {
            p.push('\\');
        }
        p.push(c);
    }
    p.push('%');
    p
}

pub mod test_stores {
    //! The stores every store test runs on (this crate's and the
    //! workspace's integration tests): an in-memory SQLite database and,
    //! when `WAYFINDER_TEST_POSTGRES` names one, a fresh schema on a
    //! PostgreSQL server. Says loudly when PostgreSQL is skipped.

    use super::*;

    /// SQLite in memory, and PostgreSQL if configured (in a schema of its
    /// own, dropped first, so tests do not see each other's rows).
    pub async fn all(test: &str) -> Vec<Store> {
        let mut stores = vec![Store::open("sqlite::memory:").await.expect("sqlite")];
        match std::env::var("WAYFINDER_TEST_POSTGRES") {
            Ok(url) => stores.push(postgres(&url, test).await),
            Err(_) => eprintln!(
                "WARNING: WAYFINDER_TEST_POSTGRES is not set: {test} runs on SQLite only, PostgreSQL is SKIPPED"
            ),
        }
        stores
    }

    /// A store on a schema named after the test, emptied first.
    pub async fn postgres(url: &str, test: &str) -> Store {
        let schema = format!(
            "t_{}",
            test.replace(|c: char| !c.is_ascii_alphanumeric(), "_")
        );
        install_default_drivers();
        let admin = AnyPoolOptions::new()
            .max_connections(1)
            .connect(url)
            .await
            .expect("PostgreSQL from WAYFINDER_TEST_POSTGRES");
        admin
            .execute(AssertSqlSafe(format!(
                "DROP SCHEMA IF EXISTS {schema} CASCADE"
            )))
            .await
            .expect("drop schema");
        admin
            .execute(AssertSqlSafe(format!("CREATE SCHEMA {schema}")))
            .await
            .expect("create schema");
        admin.close().await;
        let sep = if url.contains('?') { '&' } else { '?' };
        Store::open(&format!("{url}{sep}options=-csearch_path%3D{schema}"))
            .await
            .expect("store on PostgreSQL")
    }

    /// Which database a store of [`all`] is, for messages.
    pub fn label(store: &Store) -> &'static str {
        match store.dialect() {
            Dialect::Sqlite => "SQLite",
            Dialect::Postgres => "PostgreSQL",
        }
    }
}
