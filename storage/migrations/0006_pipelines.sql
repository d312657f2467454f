-- Stored pipelines (schemas/pipeline.schema.json), one row per version, and their runs: each run
-- is the jobs its steps were queued as. A pipeline that runs on "session-completed" runs once per
-- session whose plan becomes complete (the unique index).
CREATE TABLE pipelines (
  id         INTEGER PRIMARY KEY,
  name       TEXT NOT NULL,
  version    INTEGER NOT NULL,
  document   TEXT NOT NULL,                       -- JSON
  run_on     TEXT NOT NULL CHECK (run_on IN ('manual', 'session-completed')),
  created_by TEXT NOT NULL DEFAULT '',
  created_at TEXT NOT NULL,
  UNIQUE (name, version)
) STRICT;

CREATE TABLE pipeline_runs (
  id                INTEGER PRIMARY KEY,
  pipeline_id       INTEGER REFERENCES pipelines (id), -- NULL: a document given with the run
  name              TEXT NOT NULL,
  version           INTEGER NOT NULL,
  trigger           TEXT NOT NULL CHECK (trigger IN ('manual', 'session-completed')),
  completed_session INTEGER,                          -- the session whose completion ran it
  sessions          TEXT NOT NULL,                    -- JSON: [id, ...]
  jobs              TEXT NOT NULL,                    -- JSON: [{"step", "job_id"}, ...]
  created_by        TEXT NOT NULL DEFAULT '',
  created_at        TEXT NOT NULL
) STRICT;
CREATE UNIQUE INDEX pipeline_runs_once_per_session ON pipeline_runs (pipeline_id, completed_session)
  WHERE trigger = 'session-completed';
