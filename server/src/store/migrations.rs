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

/// One migration file: version, description (the file name's words) and
/// its SQL.
type Embedded = (i64, &'static str, &'static str);

macro_rules! migration_files {
    ($dir:literal: $($version:literal $file:literal $description:literal,)*) => {
        &[$(($version, $description, include_str!(concat!("../../../migrations/", $dir, "/", $file))),)*]
    };
}

/// `migrations/sqlite`, oldest first.
const SQLITE: &[Embedded] = migration_files!("sqlite":
    1 "0001_catalog.sql" "catalog",
    2 "0002_tokens.sql" "tokens",
    3 "0003_maps.sql" "maps",
    4 "0004_map_uploads.sql" "map uploads",
    5 "0005_map_upload_horizons.sql" "map upload horizons",
);

/// `migrations/postgres`, oldest first.
const POSTGRES: &[Embedded] = migration_files!("postgres":
    1 "0001_catalog.sql" "catalog",
    2 "0002_tokens.sql" "tokens",
    3 "0003_maps.sql" "maps",
    4 "0004_map_uploads.sql" "map uploads",
    5 "0005_map_upload_horizons.sql" "map upload horizons",
);

fn migrator(files: &'static [Embedded]) -> Migrator {
    Migrator::with_migrations(
        files
            .iter()
            .map(|&(version, description, sql)| {
                Migration::new(
                    version,
                    description.into(),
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
