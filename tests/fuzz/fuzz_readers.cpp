// libFuzzer harnesses, one per reader (issue #25): the target is chosen at
// compile time by NEB_FUZZ_TARGET (tests/fuzz/CMakeLists.txt builds one
// binary per name). A reader may refuse its input only with InputError (the
// one-line message of CONTRACT §6); any other exception, crash, leak or
// sanitizer report is a finding. Seeds: tests/fuzz/corpus/<target>/.
// Run: scripts/fuzz [SECONDS].
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <string>
#include <string_view>

#include "nebula3d/core/error.h"
#include "nebula3d/geometry/view.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/rawvolume.h"
#include "nebula3d/io/vdb.h"
#include "nebula3d/io/volume_io.h"

#ifdef NEB_FUZZ_CONFIG
#include "nebula3d/cmd/commands.h"
#endif
#ifdef NEB_FUZZ_SERVER
#include "nebula3d/viewer/server_routes.h"
#endif

namespace {

constexpr std::string_view kTarget = NEB_FUZZ_TARGET;

// Each process writes its inputs under its own name in TMPDIR (a tmpfs in
// scripts/fuzz), the extension choosing the reader as it does for users.
[[maybe_unused]] std::string scratch(const char* ext) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir && *dir ? dir : "/tmp") + "/neb_fuzz_" + std::to_string(getpid()) + ext;
}

[[maybe_unused]] void put(const std::string& path, const std::uint8_t* data, std::size_t size) {
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size) std::fwrite(data, 1, size, f);
  std::fclose(f);
}

#ifdef NEB_FUZZ_SERVER
// httplib's request parser and the viewer's routes, fed from memory.
class MemoryStream : public httplib::Stream {
 public:
  MemoryStream(const std::uint8_t* d, std::size_t n) : data_(reinterpret_cast<const char*>(d)), left_(n) {}
  bool is_readable() const override { return true; }
  bool is_writable() const override { return true; }
  ssize_t read(char* ptr, std::size_t size) override {
    const std::size_t n = std::min(size, left_);
    std::memcpy(ptr, data_, n);
    data_ += n;
    left_ -= n;
    return ssize_t(n);
  }
  ssize_t write(const char*, std::size_t size) override { return ssize_t(size); }
  void get_remote_ip_and_port(std::string& ip, int& port) const override { ip = "127.0.0.1", port = 1; }
  void get_local_ip_and_port(std::string& ip, int& port) const override { ip = "127.0.0.1", port = 2; }
  socket_t socket() const override { return 0; }

 private:
  const char* data_;
  std::size_t left_;
};

class FuzzServer : public httplib::Server {
 public:
  FuzzServer() {
    auto served = std::make_shared<neb::ServedVolume>();
    neb::Volume v;
    v.geometry = {{4, 4, 4}, 1.0};
    v.data.assign(64, 0.5f);
    served->payload = neb::viewer_payload(v, "fuzz.nrrd");
    served->meta = served->payload.meta.dump();
    neb::install_viewer_routes(*this, [served] { return served; }, "<html></html>");
    neb::limit_viewer_server(*this);
  }
  void feed(const std::uint8_t* data, std::size_t size) {
    MemoryStream s(data, size);
    bool closed = false;
    process_request(s, true, closed, nullptr);
  }
};
#endif

void run(const std::uint8_t* data, std::size_t size) {
  if constexpr (kTarget == "server") {
#ifdef NEB_FUZZ_SERVER
    static FuzzServer server;
    server.feed(data, size);
#endif
    return;
  } else if constexpr (kTarget == "rawvolume") {
    // The first byte splits the input: that many bytes (×4) of dictionary,
    // the rest samples.
    const std::size_t split = size ? std::min<std::size_t>(size - 1, std::size_t(data[0]) * 4) : 0;
    const std::string path = scratch(".rawvolume");
    put(neb::rawvolume_dictionary_path(path), data + (size ? 1 : 0), split);
    put(path, data + (size ? 1 + split : 0), size ? size - 1 - split : 0);
    neb::read_volume(path);
  } else if constexpr (kTarget == "views") {
    const std::string path = scratch(".json");
    put(path, data, size);
    neb::read_views_file(path);
  } else if constexpr (kTarget == "config") {
#ifdef NEB_FUZZ_CONFIG
    const std::string path = scratch(".toml");
    put(path, data, size);
    const char* argv[] = {"nebula3d", "reconstruct", "--config", path.c_str()};
    neb::cmd::expand_config(4, const_cast<char**>(argv));
#endif
  } else {
    constexpr bool image = kTarget == "png" || kTarget == "jpeg" || kTarget == "tiff" || kTarget == "fits";
    const char* ext = kTarget == "png" ? ".png" : kTarget == "jpeg" ? ".jpg" : kTarget == "tiff" ? ".tif"
                    : kTarget == "fits" || kTarget == "fits_cube" ? ".fits" : kTarget == "nrrd" ? ".nrrd"
                    : kTarget == "vti" ? ".vti" : ".vdb";
    const std::string path = scratch(ext);
    put(path, data, size);
    if (image) {
      neb::read_image(path);
      if (kTarget == "fits") neb::read_fits_wcs_cards(path);
    } else if (kTarget == "vdb") {
      // In this process, so that the sanitizers see OpenVDB's own faults
      // (read_vdb reads in a child, vdb.h).
      neb::read_vdb_in_process(path);
    } else {
      neb::read_volume(path);
    }
  }
}

}  // namespace

#ifdef NEB_FUZZ_VDB
// OpenVDB 10 takes the lengths of its header strings from the file, and on
// some truncated files from memory it never wrote, so it may ask for
// terabytes. A Release build's operator new then throws std::bad_alloc,
// which read_vdb turns into one line; ASan's reports the request and stops.
// This harness's operator new refuses over 16 MiB (a request ASan would zero
// and poison, 0.2 s an input at 256 MiB), as the Release one would refuse
// what memory cannot hold.
// Only inside an input: libFuzzer's own fork mode (-fork) allocates more.
static thread_local bool in_input = false;
void* operator new(std::size_t n) {
  if (in_input && n > (std::size_t(16) << 20)) throw std::bad_alloc();
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
#ifdef NEB_FUZZ_VDB
  in_input = true;
#endif
  try {
    run(data, size);
  } catch (const neb::InputError&) {
    // the refusal users see
  }
#ifdef NEB_FUZZ_VDB
  in_input = false;
#endif
  return 0;
}
