// Atomic output (CONTRACT §5): write to a temporary name beside the target,
// then rename, so an interrupted run never leaves a truncated file under the
// requested name and an existing file survives a failed write.
#pragma once
#include <cstddef>
#include <functional>
#include <string>

namespace neb {

// Calls write(tmp_path) and renames tmp_path to path on success; removes the
// temporary on failure and rethrows.
void write_atomically(const std::string& path, const std::function<void(const std::string&)>& write);
void write_file_atomically(const std::string& path, const void* data, std::size_t bytes);
// Throws InputError unless the folder of `path` exists and is writable.
void check_writable(const std::string& path);

}  // namespace neb
