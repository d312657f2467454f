-- A picture per movement of a protocol version, shown on the cue screen beside the 3D hand:
-- PNG or JPEG only (no SVG, which could run script), at most 2 MiB. A new version of the
-- protocol takes over the pictures of the movements it keeps.
CREATE TABLE movement_pictures (
  protocol_id INTEGER NOT NULL REFERENCES protocols (id),
  movement    TEXT NOT NULL,
  media_type  TEXT NOT NULL CHECK (media_type IN ('image/png', 'image/jpeg')),
  data        BLOB NOT NULL CHECK (length(data) BETWEEN 1 AND 2097152),
  created_at  TEXT NOT NULL,
  PRIMARY KEY (protocol_id, movement)
) STRICT;
