-- Buildings, their levels and points of interest (issue 5).
-- Integers are 64-bit everywhere (ids, level numbers, flags, times in unix
-- ms) so that both databases read back the same types.

CREATE TABLE buildings (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    name        TEXT    NOT NULL,
    -- lower-cased name: unique, and what name searches match
    name_key    TEXT    NOT NULL UNIQUE,
    address     TEXT,
    lat         REAL    NOT NULL,
    lon         REAL    NOT NULL,
    north_deg   REAL    NOT NULL,
    public      INTEGER NOT NULL DEFAULT 1,
    revision    INTEGER NOT NULL DEFAULT 1,
    created_ms  INTEGER NOT NULL,
    updated_ms  INTEGER NOT NULL
);
-- GPS lookups read a latitude band from this index, then filter longitude.
CREATE INDEX buildings_by_position ON buildings (lat, lon);

CREATE TABLE levels (
    building_id INTEGER NOT NULL REFERENCES buildings (id) ON DELETE CASCADE,
    level       INTEGER NOT NULL,
    name        TEXT,
    width_m     REAL    NOT NULL,
    depth_m     REAL    NOT NULL,
    ceiling_m   REAL    NOT NULL,
    -- the floor plan's walls, JSON as in the building format
    walls       TEXT    NOT NULL,
    PRIMARY KEY (building_id, level)
);

CREATE TABLE pois (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    building_id INTEGER NOT NULL REFERENCES buildings (id) ON DELETE CASCADE,
    name        TEXT    NOT NULL,
    name_key    TEXT    NOT NULL,
    kind        TEXT    NOT NULL,
    level       INTEGER NOT NULL,
    x_m         REAL    NOT NULL,
    y_m         REAL    NOT NULL,
    -- JSON array of strings
    aliases     TEXT    NOT NULL,
    -- lower-cased name and aliases, one per line: what POI searches match
    search_text TEXT    NOT NULL,
    source      TEXT,
    licence     TEXT,
    UNIQUE (building_id, name_key),
    FOREIGN KEY (building_id, level) REFERENCES levels (building_id, level) ON DELETE CASCADE
);
CREATE INDEX pois_by_level ON pois (building_id, level, kind);
