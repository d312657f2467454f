-- Operator event markers during a trial (a key on the console, POST /api/v1/trials/{id}/events),
-- exported as BIDS events; and the tracking system that recorded each trial, as the device or
-- source named itself (BIDS TrackingSystemName).
ALTER TABLE trials ADD COLUMN tracking_system TEXT NOT NULL DEFAULT '';
CREATE TABLE trial_events (
  id           INTEGER PRIMARY KEY,
  trial_id     INTEGER NOT NULL REFERENCES trials (id),
  label        TEXT NOT NULL CHECK (length(label) BETWEEN 1 AND 200),
  host_time_ms INTEGER NOT NULL,  -- when it was marked: ms since 1970 on the server's clock
  trial_time_s REAL NOT NULL,     -- seconds from the trial's first frame
  created_by   TEXT NOT NULL,
  created_at   TEXT NOT NULL
);
CREATE INDEX trial_events_by_trial ON trial_events (trial_id, trial_time_s);
