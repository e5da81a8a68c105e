// The options of one reconstruction (issue #24), every default in one place,
// and their table: each option's flags, help and field. `nebula3d reconstruct`
// binds its flags from the table (cmd/cmd_reconstruct.cpp), Python's
// nebula3d.reconstruct sets its keywords through it (set_option), and a TOML
// config names the same keys. schedule/reconstruction.h turns them into a run.
//
// Test: pipeline_test Options.* (every field reachable, bad values one line),
// cli_test, python/test_nebula3d.py.
#pragma once
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

namespace neb {

// `out` only names the default checkpoint (OUT.checkpoint); with neither out
// nor checkpoint, no checkpoint is written.
struct ReconstructionOptions {
  std::string image, out, views_file, save_views, log_json, checkpoint, config;
  std::string symmetry = "axial", axis_angle = "0", distribution = "random", tau = "auto", channels = "auto";
  std::string centre, mask, crop = "auto", init = "auto", levels = "auto", backend = "auto", size = "auto";
  int views = 128, max_size = 512, solve_size = -1, iterations = -1, inner = 2, checkpoint_every = 5, cg_steps = 4;
  int coarse_iterations = -1, final_inner = -1, ensemble = 0;
  double jitter = -1, tolerance = 0, tau_scale = 0.02, saturation = 0, inclination = 0, streak_guard = -1;
  std::uint64_t seed = 1;
  bool compress = false, keep_stars = false, linear = false, no_background = false, resume = false, quiet = false;
  // Not flags: an ensemble member's depth prior and the weight of its
  // Earth-view correction (schedule/ensemble.h; 0: the job's own).
  double depth_tilt = 0;
  int constraint_power = 0;
};

// One option: its flags as CLI11 spells them ("image" is the positional
// argument, "-o,--output" a short and a long name), the help line, and the
// field it sets. show_default: the help shows the default (a field whose
// default means "chosen by the run", such as -1, does not).
struct OptionSpec {
  using Member = std::variant<std::string ReconstructionOptions::*, int ReconstructionOptions::*,
                              double ReconstructionOptions::*, std::uint64_t ReconstructionOptions::*,
                              bool ReconstructionOptions::*>;
  std::string flags, help;
  Member field;
  bool show_default = true;
  // The keyword (Python, TOML): the long flag without its dashes, '-' as '_'
  // ("--axis-angle" → "axis_angle"; "--centre,--center" → "centre").
  std::string keyword() const;
  // The long flag ("--axis-angle"), or the positional name.
  std::string long_flag() const;
};
const std::vector<OptionSpec>& reconstruction_option_specs();

// The spec of a keyword ("axis_angle") or a long flag ("--axis-angle");
// nullptr when there is none.
const OptionSpec* find_option(const std::string& name);

// Sets the option `name` (keyword or long flag) from text as the command line
// gives it: numbers in full, booleans as true/false/1/0/yes/no/on/off.
// Throws InputError naming the flag on an unknown name or a bad value.
void set_option(ReconstructionOptions& o, const std::string& name, const std::string& text);

}  // namespace neb
