-- A token may expire: after expires_at (UTC, the format of created_at) it is refused like a
-- revoked one. NULL: it never expires.
ALTER TABLE tokens ADD COLUMN expires_at TEXT;
