-- Uploads already fused, by wearable and upload counter (issue 6): every
-- server of a Zenoh mesh receives each update; the first to fuse it
-- records it here in the same transaction, the others find it and skip.

CREATE TABLE map_uploads (
    building_id INTEGER NOT NULL REFERENCES buildings (id) ON DELETE CASCADE,
    level       INTEGER NOT NULL,
    device_id   TEXT    NOT NULL,
    sequence    INTEGER NOT NULL,
    fused_ms    INTEGER NOT NULL,
    PRIMARY KEY (building_id, level, device_id, sequence)
);
