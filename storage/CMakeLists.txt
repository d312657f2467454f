# Migrations are numbered SQL files, append-only, embedded into the library at build time.
set(HANDLAB_MIGRATIONS migrations/0001_meta.sql migrations/0002_study.sql
    migrations/0003_acquisition.sql migrations/0004_jobs.sql migrations/0005_job_tables.sql
    migrations/0006_pipelines.sql migrations/0007_reduced_sensors.sql
    migrations/0008_pipeline_completions.sql migrations/0009_token_expiry.sql
    migrations/0010_damaged_records.sql migrations/0011_trial_recorder.sql
    migrations/0012_login_codes.sql
    migrations/0013_trial_review.sql migrations/0014_movement_pictures.sql
    migrations/0015_trial_events.sql migrations/0016_job_documents.sql
    migrations/0017_job_prerequisites.sql migrations/0018_job_leases.sql
    migrations/0019_tracker_holders.sql migrations/0020_raw_sample_storage.sql
    migrations/0021_job_notifications.sql)
set(migrations_cpp ${CMAKE_CURRENT_BINARY_DIR}/migrations.cpp)
add_custom_command(
  OUTPUT ${migrations_cpp}
  COMMAND ${CMAKE_COMMAND} -DOUT=${migrations_cpp} -DSRC=${CMAKE_CURRENT_SOURCE_DIR}
          "-DFILES=${HANDLAB_MIGRATIONS}" -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_migrations.cmake
  DEPENDS ${HANDLAB_MIGRATIONS} embed_migrations.cmake
  WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}
  VERBATIM)

add_library(handlab_storage src/database.cpp src/sqlite.cpp src/postgres.cpp src/study.cpp src/trackers.cpp src/pictures.cpp src/access.cpp src/analysis.cpp src/group_commit.cpp src/pool.cpp
            ${migrations_cpp})
target_include_directories(handlab_storage PUBLIC include PRIVATE src)
target_link_libraries(handlab_storage PRIVATE SQLite::SQLite3 PkgConfig::LIBPQ handlab_warnings)
