-- First-run login codes: `handlab serve` on a database without tokens makes one, prints it once
-- in a URL fragment, and the browser exchanges it once for an admin token. Only its SHA-256 is
-- stored.
CREATE TABLE login_codes (
  id         INTEGER PRIMARY KEY,
  hash       BLOB NOT NULL UNIQUE,
  role       TEXT NOT NULL CHECK (role IN ('admin', 'experimenter', 'analyst', 'viewer')),
  created_at TEXT NOT NULL,
  used_at    TEXT
) STRICT;
