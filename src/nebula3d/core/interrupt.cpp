#include "nebula3d/core/interrupt.h"

#include <csignal>
#include <string>

namespace neb {

namespace {
volatile std::sig_atomic_t received = 0;

extern "C" void on_signal(int sig) {
  if (received != 0) {
    // The second one: stop now, with the default action.
    std::signal(sig, SIG_DFL);
    std::raise(sig);
    return;
  }
  received = sig;
}
}  // namespace

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

int pending_interrupt() { return int(received); }

const char* signal_name(int sig) { return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "a signal"; }

void stop_if_interrupted(const std::string& what) {
  if (const int sig = pending_interrupt()) throw Interrupted(sig, std::string("stopped by ") + signal_name(sig) + "; " + what, false);
}

}  // namespace neb
