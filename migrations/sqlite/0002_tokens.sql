-- API tokens (issue 5). Only a token's SHA-256 is stored; the token itself
-- is printed once when created.

CREATE TABLE tokens (
    id          INTEGER PRIMARY KEY AUTOINCREMENT,
    -- hex SHA-256 of the token
    hash        TEXT    NOT NULL UNIQUE,
    -- admin, manager or device
    role        TEXT    NOT NULL,
    label       TEXT,
    created_ms  INTEGER NOT NULL,
    revoked     INTEGER NOT NULL DEFAULT 0
);

-- The buildings a manager token may change, by lower-cased name, so that a
-- token can be made before its building is first imported.
CREATE TABLE token_buildings (
    token_id    INTEGER NOT NULL REFERENCES tokens (id) ON DELETE CASCADE,
    name_key    TEXT    NOT NULL,
    PRIMARY KEY (token_id, name_key)
);
