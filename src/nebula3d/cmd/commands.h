// The nebula3d program: each subcommand lives in its own file and only parses
// options and calls the library (STYLE principle 11).
#pragma once
#include <CLI/CLI.hpp>

namespace neb::cmd {

void add_phantom(CLI::App& app);
void add_project(CLI::App& app);
void add_reconstruct(CLI::App& app);
void add_render(CLI::App& app);

}  // namespace neb::cmd
