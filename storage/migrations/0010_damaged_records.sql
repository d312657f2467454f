-- Records the recorder refused (not finite, not a unit quaternion, a frame count that went back
-- or leapt): counted with the trial, never stored as samples.
ALTER TABLE trials ADD COLUMN damaged_records INTEGER NOT NULL DEFAULT 0;
