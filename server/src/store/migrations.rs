//! The store's SQL migrations (`migrations/sqlite`, `migrations/postgres`),
//! embedded in the binary at compile time.
//!
//! Built here from `include_str!` rather than by sqlx's `migrate!` macro:
//! the macro needs sqlx's `macros` feature, which builds a second copy of
//! both database drivers for the compiler (about a fifth of a clean test
//! build on 2 cores). Version, description and checksum are what the macro
//! gives (the checksum is sqlx's own of the file's text), so a database
//! migrated by either one is recognised by the other. A test checks that
//! the list matches the folders, file for file.

use std::sync::LazyLock;

use sqlx::SqlSafeStr;
use sqlx::migrate::{Migration, MigrationType, Migrator};

use super::Dialect;

/// One migration file: its name (`VERSION_DESCRIPTION.sql`) and its SQL.
type Embedded = (&'static str, &'static str);

macro_rules! migration_files {
    ($dir:literal: $($file:literal,)*) => {
        &[$(($file, include_str!(concat!("../../../migrations/", $dir, "/", $file))),)*]
    };
}

/// `migrations/sqlite`, oldest first.
const SQLITE: &[Embedded] = migration_files!("sqlite":
    "0001_catalog.sql",
    "0002_tokens.sql",
    "0003_maps.sql",
    "0004_map_uploads.sql",
    "0005_map_upload_horizons.sql",
);

/// `migrations/postgres`, oldest first.
const POSTGRES: &[Embedded] = migration_files!("postgres":
    "0001_catalog.sql",
    "0002_tokens.sql",
    "0003_maps.sql",
    "0004_map_uploads.sql",
    "0005_map_upload_horizons.sql",
);

/// The migrations, read from the file names as sqlx reads them: the
/// version before the first `_`, the rest without `.sql`, `_` as spaces.
fn migrator(files: &'static [Embedded]) -> Migrator {
    Migrator::with_migrations(
        files
            .iter()
            .map(|&(file, sql)| {
                let (version, rest) = file
                    .split_once('_')
                    .expect("migration files are named VERSION_DESCRIPTION.sql");
                Migration::new(
                    version.parse().expect("a migration's version is a number"),
                    rest.trim_end_matches(".sql").replace('_', " ").into(),
                    MigrationType::Simple,
                    sql.into_sql_str(),
                    sql.starts_with("-- no-transaction"),
                )
            })
            .collect(),
    )
}

static SQLITE_MIGRATOR: LazyLock<Migrator> = LazyLock::new(|| migrator(SQLITE));
static POSTGRES_MIGRATOR: LazyLock<Migrator> = LazyLock::new(|| migrator(POSTGRES));

/// The migrations of `dialect`'s database.
pub fn migrations(dialect: Dialect) -> &'static Migrator {
    match dialect {
        Dialect::Sqlite => &SQLITE_MIGRATOR,
        Dialect::Postgres => &POSTGRES_MIGRATOR,
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// What sqlx reads from a folder at run time (as its macro does at
    /// compile time): version, description, checksum, per file.
    async fn from_folder(dir: &str) -> Vec<(i64, String, Vec<u8>)> {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../migrations")
            .join(dir);
        let m = Migrator::new(path.as_path())
            .await
            .unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
        m.iter()
            .map(|m| (m.version, m.description.to_string(), m.checksum.to_vec()))
            .collect()
    }

    #[tokio::test]
    async fn the_embedded_migrations_are_the_folders_file_for_file() {
        for (dir, dialect) in [("sqlite", Dialect::Sqlite), ("postgres", Dialect::Postgres)] {
            let embedded: Vec<_> = migrations(dialect)
                .iter()
                .map(|m| (m.version, m.description.to_string(), m.checksum.to_vec()))
                .collect();
            let folder = from_folder(dir).await;
            assert!(!folder.is_empty(), "no migrations found in {dir}");
            assert_eq!(
                embedded, folder,
                "migrations/{dir} and the embedded list differ"
            );
        }
    }
}
