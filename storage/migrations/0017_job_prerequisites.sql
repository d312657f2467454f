-- A job that runs only once others have ended (a pipeline step's `after`): while one of its
-- prerequisites is queued or running, no worker claims it.
CREATE TABLE job_prerequisites (
  job_id   INTEGER NOT NULL REFERENCES jobs (id),
  after_id INTEGER NOT NULL REFERENCES jobs (id),
  PRIMARY KEY (job_id, after_id)
) STRICT;
