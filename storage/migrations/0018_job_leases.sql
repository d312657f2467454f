-- A running job notes its worker (host, boot, pid and start, as a trial notes its recorder) and
-- the worker's heartbeat, renewed every few seconds: a job whose worker is gone, on this host or
-- (its heartbeat stale) on another one, is queued again by any other worker (issue 18).
ALTER TABLE jobs ADD COLUMN worker TEXT;
ALTER TABLE jobs ADD COLUMN heartbeat_ms INTEGER;
