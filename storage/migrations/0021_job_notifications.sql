-- A change of a job's status, progress or message is told, as it commits, to every server that
-- listens on the database (issue 18: PostgreSQL's LISTEN/NOTIFY, the payload the job's id), so that
-- GET /jobs/{id}/events streams it at once whichever worker runs the job. A heartbeat alone is
-- not told. SQLite has no such thing: nothing to do there.
-- handlab: on PostgreSQL instead
CREATE FUNCTION handlab_job_changed() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
  PERFORM pg_notify('handlab_jobs', NEW.id::text);
  RETURN NULL;
END
$$;
CREATE TRIGGER jobs_changed AFTER UPDATE ON jobs FOR EACH ROW
  WHEN (OLD.status IS DISTINCT FROM NEW.status OR OLD.progress IS DISTINCT FROM NEW.progress OR
        OLD.message IS DISTINCT FROM NEW.message)
  EXECUTE FUNCTION handlab_job_changed();
