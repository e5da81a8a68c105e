// Progress of long runs on stderr: a bar with ETA on a terminal, plain lines
// otherwise (logs, CI), nothing when quiet.
#pragma once
#include <chrono>
#include <functional>
#include <string>

namespace neb {

class Progress {
 public:
  Progress(std::string what, int total, bool quiet);
  // Reports step `done` of total with a short status text (e.g. the objective).
  void update(int done, const std::string& status);
  void message(const std::string& text);  // a line of its own
  void finish();

 private:
  std::string what_;
  int total_;
  bool quiet_, tty_, open_line_ = false;
  int first_ = -1;
  std::chrono::steady_clock::time_point start_;
};

std::string format_duration(double seconds);

// Also tells `observer` (when set) of every update, quiet or not: the Python
// module's progress callback. One observer per thread (the thread that runs
// the job calls update); empty: none.
using ProgressObserver = std::function<void(const std::string& what, int done, int total)>;
void set_progress_observer(ProgressObserver observer);

}  // namespace neb
