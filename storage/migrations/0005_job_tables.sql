-- Tables a job produces beside its result document (e.g. the validation table as CSV).
CREATE TABLE job_tables (
  job_id INTEGER NOT NULL REFERENCES jobs (id),
  name   TEXT NOT NULL,
  csv    TEXT NOT NULL,
  PRIMARY KEY (job_id, name)
) STRICT;
