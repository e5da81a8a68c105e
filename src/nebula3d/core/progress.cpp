#include "nebula3d/core/progress.h"

#include <unistd.h>

#include <cstdio>

namespace neb {

std::string format_duration(double s) {
  char buf[32];
  const long t = long(s + 0.5);
  if (t >= 3600) std::snprintf(buf, sizeof buf, "%ld:%02ld:%02ld", t / 3600, (t / 60) % 60, t % 60);
  else std::snprintf(buf, sizeof buf, "%02ld:%02ld", t / 60, t % 60);
  return buf;
}

Progress::Progress(std::string what, int total, bool quiet)
    : what_(std::move(what)), total_(total), quiet_(quiet), tty_(isatty(2)), start_(std::chrono::steady_clock::now()) {}

namespace {
// Per thread: a run reports on the thread that drives it, so two runs on two
// threads (e.g. Python threads) each reach their own observer.
ProgressObserver& observer() {
  thread_local ProgressObserver o;
  return o;
}
}  // namespace

void set_progress_observer(ProgressObserver o) { observer() = std::move(o); }

void Progress::update(int done, const std::string& status) {
  if (observer()) observer()(what_, done, total_);
  if (quiet_) return;
  const auto now = std::chrono::steady_clock::now();
  if (first_ < 0) {
    first_ = done - 1;  // a resumed run starts later; the ETA counts this run's pace
    start_ = now;
  }
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const int run = std::max(1, done - first_);
  const double eta = elapsed / run * (total_ - done);
  if (tty_) {
    const int width = 30, fill = total_ > 0 ? width * done / total_ : width;
    std::string bar(fill, '#');
    bar += std::string(width - fill, '-');
    std::fprintf(stderr, "\r%s [%s] %d/%d  ETA %s  %s\033[K", what_.c_str(), bar.c_str(), done, total_,
                 format_duration(eta).c_str(), status.c_str());
    open_line_ = true;
  } else {
    std::fprintf(stderr, "%s %d/%d  ETA %s  %s\n", what_.c_str(), done, total_, format_duration(eta).c_str(),
                 status.c_str());
  }
  std::fflush(stderr);
}

void Progress::message(const std::string& text) {
  if (quiet_) return;
  if (open_line_) std::fprintf(stderr, "\n");
  open_line_ = false;
  std::fprintf(stderr, "%s\n", text.c_str());
}

void Progress::finish() {
  if (!quiet_ && open_line_) std::fprintf(stderr, "\n");
  open_line_ = false;
}

}  // namespace neb
