// `nebula3d view`: cpp-httplib (Debian libcpp-httplib-dev) on 127.0.0.1, four
// routes and nothing else (httplib answers 404 to any other path, so no path
// reaches the file system), a thread pool for concurrent requests, and a
// signal thread that stops the server on SIGINT or SIGTERM.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>
#include <thread>

#include <fcntl.h>
#include <pthread.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "nebula3d/core/error.h"
#include "nebula3d/viewer/viewer.h"

#ifdef NEB_HAVE_HTTPLIB
#include <httplib.h>
#endif

extern char** environ;

namespace neb {

bool viewer_server_available() {
#ifdef NEB_HAVE_HTTPLIB
  return true;
#else
  return false;
#endif
}

#ifdef NEB_HAVE_HTTPLIB
namespace {

struct Served {
  ViewerPayload payload;
  PhotoBytes photo;
  std::string meta;  // JSON text
};

std::shared_ptr<const Served> load_served(const std::string& path, const ServeOptions& o, int version) {
  const Volume v = read_volume(path);
  auto s = std::make_shared<Served>();
  s->payload = viewer_payload(v, std::filesystem::path(path).filename().string(), 16, o.max_size);
  s->photo = source_photo(v);
  nlohmann::json m = s->payload.meta;
  m["photo"] = !s->photo.bytes.empty();
  m["version"] = version;
  m["watch"] = o.watch;
  s->meta = m.dump();
  return s;
}

void open_browser(const std::string& url) {
  pid_t pid = 0;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
  char* argv[] = {const_cast<char*>("xdg-open"), const_cast<char*>(url.c_str()), nullptr};
  if (posix_spawnp(&pid, "xdg-open", &fa, nullptr, argv, environ) != 0)
    std::fprintf(stderr, "could not start xdg-open: open %s in a browser\n", url.c_str());
  posix_spawn_file_actions_destroy(&fa);
}

}  // namespace

void serve_viewer(const std::string& path, const ServeOptions& o) {
  require(o.port >= 0 && o.port <= 65535, "--port must be between 0 and 65535");
  std::mutex mutex;
  std::shared_ptr<const Served> served = load_served(path, o, 0);  // throws on a bad volume: no server
  auto current = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    return served;
  };
  const std::string page = viewer_page();

  // SIGINT and SIGTERM go to one thread, which stops the server; every other
  // thread (httplib's pool included) inherits the blocked mask.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  httplib::Server server;
  server.Get("/", [&](const httplib::Request&, httplib::Response& res) {
    res.set_content(page, "text/html; charset=utf-8");
  });
  server.Get("/meta.json", [&](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-store");
    res.set_content(current()->meta, "application/json");
  });
  server.Get("/volume.bin", [&](const httplib::Request&, httplib::Response& res) {
    const auto s = current();
    res.set_header("Cache-Control", "no-store");
    res.set_content(reinterpret_cast<const char*>(s->payload.data.data()), s->payload.data.size(),
                    "application/octet-stream");
  });
  server.Get("/photo", [&](const httplib::Request&, httplib::Response& res) {
    const auto s = current();
    if (s->photo.bytes.empty()) {
      res.status = 404;
      return;
    }
    res.set_content(s->photo.bytes, s->photo.mime.c_str());
  });
  server.set_error_handler([](const httplib::Request&, httplib::Response& res) {
    if (res.body.empty()) res.set_content(std::to_string(res.status) + "\n", "text/plain");
  });

  const int port = o.port == 0 ? server.bind_to_any_port("127.0.0.1") : (server.bind_to_port("127.0.0.1", o.port) ? o.port : -1);
  require(port > 0, "cannot listen on 127.0.0.1:" + std::to_string(o.port) + " (is the port in use?)");
  const std::string url = "http://127.0.0.1:" + std::to_string(port) + "/";
  std::printf("%s\n", url.c_str());
  std::fflush(stdout);
  std::fprintf(stderr, "serving %s; Ctrl-C stops\n", path.c_str());
  if (o.open_browser) open_browser(url);

  std::thread stopper([&] {
    int sig = 0;
    sigwait(&signals, &sig);
    server.stop();
  });
  std::atomic<bool> done{false};  // read by the watcher thread (a plain bool was a data race)
  std::thread watcher;
  if (o.watch) {
    watcher = std::thread([&] {
      std::error_code ec;
      auto stamp = std::filesystem::last_write_time(path, ec);
      int version = 0;
      while (!done) {
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
        const auto now = std::filesystem::last_write_time(path, ec);
        if (ec || now == stamp) continue;
        stamp = now;
        try {  // a half-written or bad file keeps the last good volume
          auto next = load_served(path, o, ++version);
          std::lock_guard<std::mutex> lock(mutex);
          served = std::move(next);
          std::fprintf(stderr, "reloaded %s (version %d)\n", path.c_str(), version);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "not reloaded: %s\n", e.what());
        }
      }
    });
  }
  server.listen_after_bind();
  done = true;
  if (watcher.joinable()) watcher.join();
  // The stopper returns after the signal; if the server ended otherwise, wake it.
  if (stopper.joinable()) {
    pthread_kill(stopper.native_handle(), SIGTERM);
    stopper.join();
  }
  std::fprintf(stderr, "stopped\n");
}
#else
void serve_viewer(const std::string&, const ServeOptions&) {
  fail("this build has no HTTP server (apt-get install libcpp-httplib-dev, then rebuild); "
       "use `nebula3d export-html` instead");
}
#endif

}  // namespace neb
