-- VisemeLab project schema, current version (core.store.migrations.SCHEMA_VERSION = 2).
-- A project is one SQLite file (*.vlab) in WAL mode; PRAGMA application_id and user_version are set
-- by core.store.files.create_file, not here. Arrays are raw little-endian BLOBs (never pickle):
-- float64 '<f8', float32 '<f4', int8 'i1'; their shapes are in the neighbouring columns.

CREATE TABLE meta (
    key   TEXT PRIMARY KEY,                  -- application, schema_version, created, created_with, ...
    value TEXT NOT NULL
) WITHOUT ROWID;

-- One utterance; rowid keeps the import order. Media paths are relative to the project folder, '/'.
CREATE TABLE recordings (
    id         TEXT PRIMARY KEY,
    video      TEXT,
    audio      TEXT,
    fps        REAL NOT NULL,
    n_frames   INTEGER NOT NULL,
    duration   REAL NOT NULL,
    transcript TEXT NOT NULL DEFAULT '',
    source     TEXT NOT NULL DEFAULT '',
    frame_w    INTEGER,
    frame_h    INTEGER
);

-- A marker track: one row per recording, its marker names, and one row per frame holding that
-- frame's points: xy (M*2 '<f8'), status (M 'i1', core.model.PointStatus), conf (M '<f4').
CREATE TABLE marker_tracks (
    recording TEXT PRIMARY KEY REFERENCES recordings(id) ON DELETE CASCADE,
    n_frames  INTEGER NOT NULL,
    n_markers INTEGER NOT NULL
);

CREATE TABLE marker_names (
    recording TEXT NOT NULL REFERENCES marker_tracks(recording) ON DELETE CASCADE,
    idx       INTEGER NOT NULL,
    name      TEXT NOT NULL,
    PRIMARY KEY (recording, idx)
) WITHOUT ROWID;

CREATE TABLE marker_frames (
    recording TEXT NOT NULL REFERENCES marker_tracks(recording) ON DELETE CASCADE,
    frame     INTEGER NOT NULL,
    time      REAL,                          -- NULL = NaN
    xy        BLOB NOT NULL,
    status    BLOB NOT NULL,
    conf      BLOB NOT NULL,
    PRIMARY KEY (recording, frame)
) WITHOUT ROWID;

-- Reasons a point (marker >= 0) or a whole frame (marker = -1) was flagged, in order (seq).
CREATE TABLE marker_flags (
    recording TEXT NOT NULL REFERENCES marker_tracks(recording) ON DELETE CASCADE,
    frame     INTEGER NOT NULL,
    marker    INTEGER NOT NULL,
    seq       INTEGER NOT NULL,
    reason    TEXT NOT NULL,
    PRIMARY KEY (recording, frame, marker, seq)
) WITHOUT ROWID;

-- The manual correction log; id gives the order. Coordinates NULL = NaN (point was missing).
CREATE TABLE corrections (
    id        INTEGER PRIMARY KEY,
    recording TEXT NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,
    frame     INTEGER NOT NULL,
    marker    INTEGER NOT NULL,
    old_x     REAL,
    old_y     REAL,
    new_x     REAL,
    new_y     REAL,
    time      TEXT NOT NULL,                 -- ISO 8601, UTC
    note      TEXT NOT NULL DEFAULT ''
);
CREATE INDEX corrections_by_recording ON corrections (recording, id);

-- Alignments: phones and words as rows, other tiers kept verbatim as JSON.
CREATE TABLE alignments (
    recording   TEXT PRIMARY KEY REFERENCES recordings(id) ON DELETE CASCADE,
    xmin        REAL NOT NULL,
    xmax        REAL NOT NULL,
    phone_tier  TEXT NOT NULL,
    word_tier   TEXT NOT NULL,
    other_tiers TEXT NOT NULL DEFAULT '[]'   -- JSON [{"name", "kind", "entries": [[...], ...]}]
);

CREATE TABLE alignment_intervals (
    recording TEXT NOT NULL REFERENCES alignments(recording) ON DELETE CASCADE,
    tier      TEXT NOT NULL CHECK (tier IN ('phones', 'words')),
    idx       INTEGER NOT NULL,
    t_start   REAL NOT NULL,
    t_end     REAL NOT NULL,
    label     TEXT NOT NULL,
    PRIMARY KEY (recording, tier, idx)
) WITHOUT ROWID;

-- Feature tracks: times (T '<f8') and data (T*C '<f8', row-major), channel names as JSON.
CREATE TABLE features (
    recording  TEXT PRIMARY KEY REFERENCES recordings(id) ON DELETE CASCADE,
    channels   TEXT NOT NULL,
    n_times    INTEGER NOT NULL,
    n_channels INTEGER NOT NULL,
    times      BLOB NOT NULL,
    data       BLOB NOT NULL
);

-- The dynamic-viseme database (one per project): its channels and build report, and the trivisemes
-- in database order (seq), each with its trajectory (n_channels * n_points '<f8').
CREATE TABLE viseme_db (
    id       INTEGER PRIMARY KEY CHECK (id = 1),
    channels TEXT NOT NULL,                  -- JSON list
    report   TEXT NOT NULL DEFAULT '{}',     -- JSON
    created  TEXT NOT NULL
);

CREATE TABLE trivisemes (
    seq       INTEGER PRIMARY KEY,
    utterance TEXT NOT NULL,
    idx       INTEGER NOT NULL,
    l_phone   TEXT NOT NULL,
    c_phone   TEXT NOT NULL,
    r_phone   TEXT NOT NULL,
    t0        REAL NOT NULL,
    t1        REAL NOT NULL,
    t2        REAL NOT NULL,
    t3        REAL NOT NULL,
    n_points  INTEGER NOT NULL,
    traj      BLOB NOT NULL
);

-- Trained models (the model's own JSON text) and evaluation results (JSON).
CREATE TABLE models (
    name    TEXT PRIMARY KEY,
    json    TEXT NOT NULL,
    meta    TEXT NOT NULL DEFAULT '{}',
    created TEXT NOT NULL
);

CREATE TABLE evaluations (
    name    TEXT PRIMARY KEY,
    result  TEXT NOT NULL,
    created TEXT NOT NULL
);
