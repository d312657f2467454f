-- The study: participants, protocols, sessions, boresights, trials and their raw samples,
-- plus access tokens and the audit trail. Raw samples are append-only.

CREATE TABLE participants (
  id              INTEGER PRIMARY KEY,
  code            TEXT NOT NULL UNIQUE,          -- pseudonymous, e.g. P01; no names needed
  handedness      TEXT CHECK (handedness IN ('right', 'left', 'ambidextrous')),
  age_range       TEXT,
  sex             TEXT,
  hand_length_cm  REAL,
  hand_breadth_cm REAL,
  notes           TEXT NOT NULL DEFAULT '',
  created_at      TEXT NOT NULL,
  updated_at      TEXT NOT NULL
) STRICT;

CREATE TABLE protocols (
  id         INTEGER PRIMARY KEY,
  name       TEXT NOT NULL,
  version    INTEGER NOT NULL CHECK (version >= 1),
  document   TEXT NOT NULL,                      -- JSON, schemas/protocol.schema.json
  created_at TEXT NOT NULL,
  UNIQUE (name, version)
) STRICT;

CREATE TABLE sessions (
  id             INTEGER PRIMARY KEY,
  participant_id INTEGER NOT NULL REFERENCES participants (id),
  protocol_id    INTEGER NOT NULL REFERENCES protocols (id),
  operator       TEXT NOT NULL DEFAULT '',
  tracker        TEXT NOT NULL DEFAULT '',
  hand           TEXT NOT NULL DEFAULT 'right' CHECK (hand IN ('right', 'left')),
  -- C: rotation from the device frame to the source frame of SPEC §1, (w, x, y, z)
  c_w REAL NOT NULL DEFAULT 1, c_x REAL NOT NULL DEFAULT 0,
  c_y REAL NOT NULL DEFAULT 0, c_z REAL NOT NULL DEFAULT 0,
  notes          TEXT NOT NULL DEFAULT '',
  created_at     TEXT NOT NULL
) STRICT;
CREATE INDEX sessions_by_participant ON sessions (participant_id);

-- A boresight capture (SPEC §3): one row per stage and capture; the newest of each stage is in
-- force. quaternions: 16 × (w, x, y, z) float64 little-endian, identity for stations outside
-- the stage.
CREATE TABLE boresights (
  id          INTEGER PRIMARY KEY,
  session_id  INTEGER NOT NULL REFERENCES sessions (id),
  stage       INTEGER NOT NULL CHECK (stage IN (1, 2)),
  window_s    REAL NOT NULL,
  quaternions BLOB NOT NULL CHECK (length(quaternions) = 512),
  captured_at TEXT NOT NULL
) STRICT;
CREATE INDEX boresights_by_session ON boresights (session_id, stage, id);

CREATE TABLE trials (
  id               INTEGER PRIMARY KEY,
  session_id       INTEGER NOT NULL REFERENCES sessions (id),
  movement         TEXT NOT NULL,
  repetition       INTEGER NOT NULL CHECK (repetition >= 1),
  attempt          INTEGER NOT NULL CHECK (attempt >= 1),
  status           TEXT NOT NULL
                   CHECK (status IN ('planned', 'recording', 'done', 'interrupted', 'rejected')),
  started_at       TEXT,
  ended_at         TEXT,
  nominal_rate_hz  REAL,
  measured_rate_hz REAL,
  frame_count      INTEGER NOT NULL DEFAULT 0,
  dropped_frames   INTEGER NOT NULL DEFAULT 0,
  UNIQUE (session_id, movement, repetition, attempt)
) STRICT;

-- Raw samples, a chunk of consecutive frames per row, all little-endian:
-- frame_counter uint32 × n, device_time and host_time float64 × n (s), quaternions
-- float64 × n × 16 × 4 (w, x, y, z, exactly as recorded; NaN where a station did not report in
-- that frame), positions float64 × n × 16 × 3 (cm) or NULL.
CREATE TABLE sample_chunks (
  trial_id      INTEGER NOT NULL REFERENCES trials (id),
  first_frame   INTEGER NOT NULL,
  frame_count   INTEGER NOT NULL CHECK (frame_count > 0),
  frame_counter BLOB NOT NULL,
  device_time   BLOB NOT NULL,
  host_time     BLOB NOT NULL,
  quaternions   BLOB NOT NULL,
  positions     BLOB,
  PRIMARY KEY (trial_id, first_frame)
) STRICT, WITHOUT ROWID;

CREATE TABLE tokens (
  id         INTEGER PRIMARY KEY,
  name       TEXT NOT NULL,
  role       TEXT NOT NULL CHECK (role IN ('admin', 'experimenter', 'analyst', 'viewer')),
  hash       BLOB NOT NULL UNIQUE,               -- SHA-256 of the token; the token is never stored
  created_at TEXT NOT NULL,
  revoked_at TEXT
) STRICT;

-- Every mutation: who (token name or "cli"), when, what.
CREATE TABLE audit (
  id        INTEGER PRIMARY KEY,
  at        TEXT NOT NULL,
  actor     TEXT NOT NULL,
  action    TEXT NOT NULL,                        -- e.g. create, update, delete, import
  entity    TEXT NOT NULL,                        -- e.g. participant, session
  entity_id INTEGER,
  detail    TEXT NOT NULL DEFAULT ''
) STRICT;
