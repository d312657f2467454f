#pragma once
// Files with no name in the file system, for uploads and for what libxdf reads.

namespace handlab::api::io {

// A new file in the temporary directory, open for reading and writing, whose name is gone (it
// is made with O_TMPFILE, or its name removed at once where that is not supported): nothing of it
// outlives the process, however that ends. Throws std::runtime_error saying where it failed.
int anonymous_file();

}  // namespace handlab::api::io
