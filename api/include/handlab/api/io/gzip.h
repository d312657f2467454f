#pragma once
// gzip-compressed input files (e.g. recording.csv.gz).
#include <string>

namespace handlab::api::io {

// The decompressed contents of a .gz file. Throws InputError (source = path) when it cannot be
// opened or is not valid gzip.
std::string read_gzip_file(const std::string& path);

}  // namespace handlab::api::io
