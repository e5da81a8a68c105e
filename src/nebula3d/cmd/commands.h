// The nebula3d program: each subcommand lives in its own file and only parses
// options and calls the library (STYLE principle 11).
#pragma once
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "nebula3d/schedule/reconstruction.h"

namespace neb::cmd {

void add_phantom(CLI::App& app);
void add_project(CLI::App& app);
void add_reconstruct(CLI::App& app);
void add_render(CLI::App& app);
void add_animate(CLI::App& app);
void add_compare(CLI::App& app);
void add_view(CLI::App& app);
void add_export_html(CLI::App& app);
void add_info(CLI::App& app);
void add_convert(CLI::App& app);

// The program's options table: every subcommand on `app`.
void make_app(CLI::App& app);
// Runs one command line (without the program's name), as the program would,
// but errors are thrown (CLI::ParseError, InputError) rather than reported:
// the Python module's reconstruct runs the CLI's own option table.
void run_command(const std::vector<std::string>& args);

// argv with the values of any `--config FILE` (TOML) inserted right after the
// subcommand, before the user's flags, so that flags override the file.
std::vector<std::string> expand_config(int argc, char** argv);

// --backend on a subcommand: auto (a CUDA device when there is one), cpu or
// cuda; resolve it with choose_backend (distributed/backend.h).
void add_backend_option(CLI::App* sub, std::string& backend, const std::string& what = "");

// Parses --size WxH (positive integers); throws InputError naming the flag.
void parse_image_size(const std::string& text, int& width, int& height);

}  // namespace neb::cmd
