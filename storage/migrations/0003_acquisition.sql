-- Acquisition: the configured trackers, and per trial what the recorder measured and did.

-- A tracker a session can record from, by name (sessions.tracker). config: JSON,
-- schemas/tracker.schema.json; its "kind" is simulated | liberty | replay | network.
CREATE TABLE trackers (
  name       TEXT PRIMARY KEY,
  config     TEXT NOT NULL,
  updated_at TEXT NOT NULL
) STRICT;
INSERT INTO trackers (name, config, updated_at)
VALUES ('simulated', '{"kind":"simulated"}', strftime('%Y-%m-%dT%H:%M:%fZ', 'now'));

ALTER TABLE trials ADD COLUMN resync_events INTEGER NOT NULL DEFAULT 0;
ALTER TABLE trials ADD COLUMN device_errors INTEGER NOT NULL DEFAULT 0;
-- device time − host time at the trial's first frame, and the device clock's rate against the
-- host's, both from a least-squares line of device time on host time
ALTER TABLE trials ADD COLUMN clock_offset_s REAL;
ALTER TABLE trials ADD COLUMN clock_drift_ppm REAL;
-- JSON array of 16 counts: frames in which each station reported
ALTER TABLE trials ADD COLUMN station_counts TEXT;
-- what the recorder did, e.g. "liberty /dev/ttyUSB0 at 240 Hz, decimated to 100 Hz"
ALTER TABLE trials ADD COLUMN acquisition TEXT NOT NULL DEFAULT '';
