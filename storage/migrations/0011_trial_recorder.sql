-- Who records a trial, so that a process starting on the database marks "interrupted" only the
-- trials whose recorder is gone, not one another process (or server) is recording: recorder
-- names the process (host, boot, pid and its start time), heartbeat_ms (Unix ms) is renewed with
-- each chunk it commits.
ALTER TABLE trials ADD COLUMN recorder TEXT;
ALTER TABLE trials ADD COLUMN heartbeat_ms INTEGER;
