#include "nebula3d/io/atomic_file.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "nebula3d/core/error.h"

namespace neb {

void check_writable(const std::string& path) {
  namespace fs = std::filesystem;
  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  std::error_code ec;
  require(fs::is_directory(dir, ec), "output folder '" + dir.string() + "' does not exist");
  require(access(dir.c_str(), W_OK) == 0, "output folder '" + dir.string() + "' is not writable");
}

void write_atomically(const std::string& path, const std::function<void(const std::string&)>& write) {
  check_writable(path);
  const std::string tmp = path + ".tmp-" + std::to_string(getpid());
  try {
    write(tmp);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    fail("cannot write '" + path + "': " + ec.message());
  }
}

void write_file_atomically(const std::string& path, const void* data, std::size_t bytes) {
  write_atomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    require(bool(out), "cannot write '" + path + "'");
    out.write(static_cast<const char*>(data), std::streamsize(bytes));
    out.close();
    require(bool(out), "cannot write '" + path + "' (disk full?)");
  });
}

}  // namespace neb
