#pragma once
// Exporting stored sessions: long and wide CSV (SPEC §8, re-importable) and Motion-BIDS.
#include <handlab/api/io/recording_csv.h>
#include <handlab/storage/study.h>

#include <functional>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace handlab::api {

// Which sessions: one by id, all of one participant, or (neither given) every session.
struct ExportSelection {
  std::optional<storage::Id> session_id;
  std::optional<std::string> participant_code;
};

// The newest attempt with status "done" of each (movement, repetition) of a session, in the order
// the first of them was recorded.
std::vector<storage::Trial> accepted_trials(storage::Database& db, storage::Id session);

// Where a streamed export writes, piece by piece; false stops it (the reader went away).
using Sink = std::function<bool(std::string_view)>;

// Per session, the newest attempt with status "done" of each (movement, repetition), in the
// order recorded. Samples are written with the shortest representation that reads back to the
// same double, so export → import gives identical samples. Long CSV carries px,py,pz when every
// exported trial has positions. Checks the selection first and throws InputError for an unknown
// session or participant, or when two selected sessions hold the same (participant, movement,
// trial), which one CSV cannot tell apart (export them one session at a time, or as BIDS); then
// returns what writes the CSV. That reads the samples one trial at a time as it writes, so it
// holds one trial in memory whatever the export's size; it uses `db` (on the caller's thread).
std::function<void(const Sink&)> csv_export(storage::Database& db, const ExportSelection& selection,
                                            io::CsvLayout layout);
// csv_export written to `out` at once.
void export_csv(storage::Database& db, const ExportSelection& selection, io::CsvLayout layout,
                std::ostream& out);

// Motion-BIDS (SPEC §8): dataset_description.json, participants.tsv, and per trial
// sub-<p>/ses-<session>/motion/sub-<p>_ses-<session>_task-<movement>_run-<rep>_tracksys-EMT_
// {motion.tsv, channels.tsv, motion.json}. `write` receives each file's path relative to the
// tree's root and its content (one trial's at most); false stops the export. Checks the
// selection first and throws InputError when two participant codes or movement ids would get
// the same BIDS label (labels keep letters and digits only); then returns what writes the files,
// using `db` as csv_export does.
using FileWriter = std::function<bool(const std::string& path, const std::string& content)>;
std::function<void(const FileWriter&)> bids_export(storage::Database& db,
                                                   const ExportSelection& selection);
// bids_export written at once.
void export_bids(storage::Database& db, const ExportSelection& selection, const FileWriter& write);

}  // namespace handlab::api
