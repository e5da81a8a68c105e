#include "nebula3d/cmd/commands.h"
namespace neb::cmd {
void add_reconstruct(CLI::App&) {}
}
