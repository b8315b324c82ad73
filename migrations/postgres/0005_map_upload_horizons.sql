-- How far each wearable's uploads have been forgotten (issue 7): the
-- records of map_uploads older than the server's upload memory are
-- deleted, and the highest sequence deleted per wearable is kept here. An
-- upload at or below it was fused already (a wearable's sequence numbers
-- only grow: they start from its clock), or is older than the memory, and
-- is skipped.

CREATE TABLE map_upload_horizons (
    building_id BIGINT  NOT NULL REFERENCES buildings (id) ON DELETE CASCADE,
    level       BIGINT  NOT NULL,
    device_id   TEXT    NOT NULL,
    sequence    BIGINT  NOT NULL,
    PRIMARY KEY (building_id, level, device_id)
);

CREATE INDEX map_uploads_by_age ON map_uploads (fused_ms);
