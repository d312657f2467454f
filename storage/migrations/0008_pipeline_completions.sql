-- A pipeline that runs on session completion runs again when the session is completed with
-- other accepted trials (a trial repeated after completion): its runs remember which.
ALTER TABLE pipeline_runs ADD COLUMN completion_key TEXT;  -- the accepted trial ids, in order
DROP INDEX pipeline_runs_once_per_session;
CREATE UNIQUE INDEX pipeline_runs_once_per_completion
  ON pipeline_runs (pipeline_id, completed_session, completion_key)
  WHERE trigger = 'session-completed';
