-- Reduced-sensor mode: the sensor-reduction model (a job's) attached to a session, and the
-- whole-hand joint quaternions it predicted for a trial, beside the trial's own samples.
CREATE TABLE session_models (
  session_id  INTEGER PRIMARY KEY REFERENCES sessions (id),
  job_id      INTEGER NOT NULL REFERENCES jobs (id),
  attached_by TEXT NOT NULL DEFAULT '',
  attached_at TEXT NOT NULL
) STRICT;

CREATE TABLE trial_predictions (
  trial_id INTEGER PRIMARY KEY REFERENCES trials (id),
  job_id   INTEGER NOT NULL REFERENCES jobs (id),
  joints   BLOB NOT NULL                         -- frames × 15 × (w, x, y, z), float64, NaN: none
) STRICT;
