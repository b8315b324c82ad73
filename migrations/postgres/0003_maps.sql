-- Shared traversability maps (issue 5): per building and level, log-odds
-- tiles of 256 x 256 cells at 5 cm (api::map_tiles), fused from the
-- wearables' uploads.

-- One row per mapped level: its version counts the merges; every tile a
-- merge changes takes the new version, so "tiles since V" is one query.
CREATE TABLE map_levels (
    building_id BIGINT  NOT NULL REFERENCES buildings (id) ON DELETE CASCADE,
    level       BIGINT  NOT NULL,
    version     BIGINT  NOT NULL DEFAULT 0,
    PRIMARY KEY (building_id, level)
);

CREATE TABLE map_tiles (
    building_id BIGINT  NOT NULL REFERENCES buildings (id) ON DELETE CASCADE,
    level       BIGINT  NOT NULL,
    tx          BIGINT  NOT NULL,
    ty          BIGINT  NOT NULL,
    version     BIGINT  NOT NULL,
    -- 65536 little-endian i16 log-odds, index = v * 256 + u
    cells       BYTEA   NOT NULL,
    updated_ms  BIGINT  NOT NULL,
    PRIMARY KEY (building_id, level, tx, ty)
);
CREATE INDEX map_tiles_by_version ON map_tiles (building_id, level, version);
