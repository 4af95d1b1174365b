// Atomic file replacement for the app's documents (sessions, metaball sessions, reports): the
// text goes to a temporary file in the same folder, which is flushed to disk (fsync) and renamed
// over the target, and the folder is synced after the rename, so a crash or a power cut leaves
// either the old file or the new one, never a part.
//
// Threading: any thread; concurrent writers of the same path are the caller's problem.
#pragma once

#include <filesystem>
#include <string_view>

namespace sb::app {

// Throws std::invalid_argument when path is a folder, std::runtime_error naming the file when it
// cannot be written or renamed.
void write_file_atomically(const std::filesystem::path& path, std::string_view text);

// fsync of a folder (its entries: renames and removals in it), best effort.
void sync_folder(const std::filesystem::path& dir);

}  // namespace sb::app
