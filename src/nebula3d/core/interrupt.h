// Ctrl-C and SIGTERM during a long run (issue #25, item 3): the handler only
// records the signal (async-signal-safe); the solver looks at it between
// FISTA iterations, writes a checkpoint and throws Interrupted, and the
// program prints one line that names --resume and exits 128 + the signal
// (130 for SIGINT, 143 for SIGTERM). Test: tests/cli_test.cpp
// (Cli.SigtermCheckpointsAndResumeIsIdentical).
#pragma once
#include <stdexcept>
#include <string>

namespace neb {

// Routes SIGINT and SIGTERM to the flag below (a second signal while one is
// pending kills the process at once, as a user pressing Ctrl-C twice expects).
void install_interrupt_handlers();
// The signal received since the handlers were installed, or 0.
int pending_interrupt();

// `resumable`: a checkpoint was written, and the program's last line names
// --resume; otherwise (render, animate) nothing was written under the output
// name.
class Interrupted : public std::runtime_error {
 public:
  Interrupted(int signal, const std::string& message, bool resumable = true)
      : std::runtime_error(message), signal_(signal), resumable_(resumable) {}
  int signal() const { return signal_; }
  bool resumable() const { return resumable_; }

 private:
  int signal_;
  bool resumable_;
};

// Throws Interrupted(sig, "stopped by SIGINT|SIGTERM; " + what, false) when a
// signal is pending. For commands that stop between steps without a
// checkpoint (render, animate).
void stop_if_interrupted(const std::string& what);
const char* signal_name(int sig);

}  // namespace neb
