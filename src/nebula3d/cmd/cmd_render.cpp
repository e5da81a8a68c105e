#include "nebula3d/cmd/commands.h"
namespace neb::cmd {
void add_render(CLI::App&) {}
}
