-- Analysis jobs (queued → running → succeeded | failed | cancelled) and their figures.
CREATE TABLE jobs (
  id               INTEGER PRIMARY KEY,
  type             TEXT NOT NULL,
  params           TEXT NOT NULL,                 -- JSON, schemas/jobs/TYPE.schema.json
  inputs           TEXT NOT NULL,                 -- JSON: {"sessions": [id, ...]}
  request_key      TEXT NOT NULL,                 -- SHA-256 of type, params and inputs
  status           TEXT NOT NULL
                   CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
  progress         REAL NOT NULL DEFAULT 0,
  message          TEXT NOT NULL DEFAULT '',
  attempts         INTEGER NOT NULL DEFAULT 0,    -- times a worker started it
  time_limit_s     REAL,
  cancel_requested INTEGER NOT NULL DEFAULT 0,
  error            TEXT,
  result           TEXT,                          -- JSON result document, with provenance
  samples_sha256   TEXT,                          -- of the inputs the result was computed on
  created_by       TEXT NOT NULL DEFAULT '',
  created_at       TEXT NOT NULL,
  started_at       TEXT,
  ended_at         TEXT
) STRICT;
CREATE INDEX jobs_by_status ON jobs (status, id);
CREATE INDEX jobs_by_request ON jobs (request_key, samples_sha256);

CREATE TABLE job_figures (
  job_id INTEGER NOT NULL REFERENCES jobs (id),
  name   TEXT NOT NULL,
  svg    TEXT NOT NULL,
  data   TEXT NOT NULL,                           -- JSON: what the figure was drawn from
  PRIMARY KEY (job_id, name)
) STRICT;
