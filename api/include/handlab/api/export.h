#pragma once
// Exporting stored sessions: long and wide CSV (SPEC §8, re-importable) and Motion-BIDS.
#include <handlab/api/io/recording_csv.h>
#include <handlab/storage/study.h>

#include <functional>
#include <optional>
#include <ostream>
#include <string>

namespace handlab::api {

// Which sessions: one by id, all of one participant, or (neither given) every session.
struct ExportSelection {
  std::optional<storage::Id> session_id;
  std::optional<std::string> participant_code;
};

// The newest attempt with status "done" of each (movement, repetition) of a session, in the order
// the first of them was recorded.
std::vector<storage::Trial> accepted_trials(storage::Database& db, storage::Id session);

// Per session, the newest attempt with status "done" of each (movement, repetition), in the
// order recorded. Samples are written with the shortest representation that reads back to the
// same double, so export → import gives identical samples. Long CSV carries px,py,pz when every
// exported trial has positions. Throws InputError for an unknown session or participant, or
// when two selected sessions hold the same (participant, movement, trial), which one CSV cannot
// tell apart (export them one session at a time, or as BIDS).
void export_csv(storage::Database& db, const ExportSelection& selection, io::CsvLayout layout,
                std::ostream& out);

// Motion-BIDS (SPEC §8): dataset_description.json, participants.tsv, and per trial
// sub-<p>/ses-<session>/motion/sub-<p>_ses-<session>_task-<movement>_run-<rep>_tracksys-EMT_
// {motion.tsv, channels.tsv, motion.json}. `write` receives each file's path relative to the
// tree's root and its content. Throws InputError when two participant codes or movement ids
// would get the same BIDS label (labels keep letters and digits only).
using FileWriter = std::function<void(const std::string& path, const std::string& content)>;
void export_bids(storage::Database& db, const ExportSelection& selection, const FileWriter& write);

}  // namespace handlab::api
