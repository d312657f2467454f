#pragma once
// gzip-compressed input files (e.g. recording.csv.gz).
#include <istream>
#include <memory>
#include <string>

namespace handlab::api::io {

// The decompressed contents of a .gz file. Throws InputError (source = path) when it cannot be
// opened or is not valid gzip.
std::string read_gzip_file(const std::string& path);

// An input file as a stream: FILE.gz decompressed (in memory), any other file read from disk.
// Throws InputError when it cannot be opened or is not valid gzip.
std::unique_ptr<std::istream> open_input(const std::string& path);

}  // namespace handlab::api::io
