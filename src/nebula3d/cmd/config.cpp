#include <cstdio>

#include <fmt/core.h>
#include <toml++/toml.h>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"

namespace neb::cmd {

std::vector<std::string> expand_config(int argc, char** argv) {
  std::vector<std::string> args(argv, argv + argc);
  std::string path;
  for (int i = 1; i + 1 < argc; ++i)
    if (args[i] == "--config") path = args[i + 1];
  if (path.empty() || argc < 2) return args;
  toml::table t;
  try {
    t = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    fail("config '" + path + "': " + std::string(e.description()));
  }
  std::vector<std::string> extra;
  for (const auto& [key, value] : t) {
    const std::string k(key.str());
    require(k != "config", "config '" + path + "' must not name another config");
    if (value.is_boolean()) {
      if (value.as_boolean()->get()) extra.push_back("--" + k);
    } else if (value.is_string()) {
      extra.push_back("--" + k);
      extra.push_back(value.as_string()->get());
    } else if (value.is_integer()) {
      extra.push_back("--" + k);
      extra.push_back(std::to_string(value.as_integer()->get()));
    } else if (value.is_floating_point()) {
      extra.push_back("--" + k);
      extra.push_back(fmt::format("{}", value.as_floating_point()->get()));
    } else {
      fail("config '" + path + "': value of '" + k + "' must be a string, number or boolean");
    }
  }
  args.insert(args.begin() + 2, extra.begin(), extra.end());
  return args;
}

void add_backend_option(CLI::App* sub, std::string& backend, const std::string& what) {
  sub->add_option("--backend", backend, (what.empty() ? "" : what + " on ") + "auto (a CUDA device when there is one), cpu or cuda")
      ->capture_default_str();
}

void parse_image_size(const std::string& text, int& width, int& height) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  require(std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) == 3 && (x == 'x' || x == 'X') && w > 0 && h > 0,
          "--size must be WxH with positive W and H, not '" + text + "'");
  width = w;
  height = h;
}

}  // namespace neb::cmd
