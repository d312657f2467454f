-- Documents a job makes beside its result, figures and tables: a report as HTML and as PDF.
CREATE TABLE job_documents (
  job_id     INTEGER NOT NULL REFERENCES jobs (id),
  name       TEXT NOT NULL,  -- a file name, e.g. report.html
  media_type TEXT NOT NULL,
  content    BLOB NOT NULL,
  PRIMARY KEY (job_id, name)
) STRICT;
