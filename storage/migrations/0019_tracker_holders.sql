-- Which server holds a tracker, for the others to name in their refusal (issue 18: several
-- servers on one PostgreSQL database). The hold itself is a lock of the holder's connection,
-- gone with it; a row outlives a server that died and is replaced by the next holder's.
CREATE TABLE tracker_holders (
  tracker TEXT PRIMARY KEY,  -- a tracker's name; a simulated tracker's, name#session
  holder TEXT NOT NULL,      -- the server: its address and process
  since TEXT NOT NULL
) STRICT, WITHOUT ROWID;
