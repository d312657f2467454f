-- handlab: foreign keys off while this runs (it rebuilds a table others refer to)
-- A recorded trial waits as 'review' for the experimenter's verdict (accept: done; repeat or
-- reject: rejected), and each trial keeps the experimenter's note. SQLite cannot change a CHECK
-- constraint in place, so the table is rebuilt as sqlite.org/lang_altertable.html describes
-- ("making other kinds of table schema changes"); its ids, and so every reference, are kept.
CREATE TABLE trials_new (
  id               INTEGER PRIMARY KEY,
  session_id       INTEGER NOT NULL REFERENCES sessions (id),
  movement         TEXT NOT NULL,
  repetition       INTEGER NOT NULL CHECK (repetition >= 1),
  attempt          INTEGER NOT NULL CHECK (attempt >= 1),
  status           TEXT NOT NULL CHECK (status IN ('planned', 'recording', 'review', 'done',
                                                   'interrupted', 'rejected')),
  started_at       TEXT,
  ended_at         TEXT,
  nominal_rate_hz  REAL,
  measured_rate_hz REAL,
  frame_count      INTEGER NOT NULL DEFAULT 0,
  dropped_frames   INTEGER NOT NULL DEFAULT 0,
  resync_events    INTEGER NOT NULL DEFAULT 0,
  device_errors    INTEGER NOT NULL DEFAULT 0,
  clock_offset_s   REAL,
  clock_drift_ppm  REAL,
  station_counts   TEXT,
  acquisition      TEXT NOT NULL DEFAULT '',
  damaged_records  INTEGER NOT NULL DEFAULT 0,
  recorder         TEXT,
  heartbeat_ms     INTEGER,
  note             TEXT NOT NULL DEFAULT '' CHECK (length(note) <= 2000),
  UNIQUE (session_id, movement, repetition, attempt)
) STRICT;
INSERT INTO trials_new (id, session_id, movement, repetition, attempt, status, started_at,
                        ended_at, nominal_rate_hz, measured_rate_hz, frame_count, dropped_frames,
                        resync_events, device_errors, clock_offset_s, clock_drift_ppm,
                        station_counts, acquisition, damaged_records, recorder, heartbeat_ms)
  SELECT id, session_id, movement, repetition, attempt, status, started_at, ended_at,
         nominal_rate_hz, measured_rate_hz, frame_count, dropped_frames, resync_events,
         device_errors, clock_offset_s, clock_drift_ppm, station_counts, acquisition,
         damaged_records, recorder, heartbeat_ms
  FROM trials;
DROP TABLE trials;
ALTER TABLE trials_new RENAME TO trials;
-- handlab: on PostgreSQL instead
ALTER TABLE trials DROP CONSTRAINT trials_status_check;
ALTER TABLE trials ADD CONSTRAINT trials_status_check
  CHECK (status IN ('planned', 'recording', 'review', 'done', 'interrupted', 'rejected'));
ALTER TABLE trials ADD COLUMN note TEXT NOT NULL DEFAULT '' CHECK (length(note) <= 2000);
