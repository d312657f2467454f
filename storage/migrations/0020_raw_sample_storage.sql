-- Samples are float64s and counters that do not compress: PostgreSQL stores a chunk's columns
-- out of line without trying (pglz took half its CPU time with 64 trackers recording). SQLite
-- never compresses: nothing to do there.
-- handlab: on PostgreSQL instead
ALTER TABLE sample_chunks ALTER COLUMN frame_counter SET STORAGE EXTERNAL;
ALTER TABLE sample_chunks ALTER COLUMN device_time SET STORAGE EXTERNAL;
ALTER TABLE sample_chunks ALTER COLUMN host_time SET STORAGE EXTERNAL;
ALTER TABLE sample_chunks ALTER COLUMN quaternions SET STORAGE EXTERNAL;
ALTER TABLE sample_chunks ALTER COLUMN positions SET STORAGE EXTERNAL;
