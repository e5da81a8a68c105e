#include "nebula3d/schedule/options.h"

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <type_traits>

#include "nebula3d/core/error.h"

namespace neb {

namespace {
using O = ReconstructionOptions;
}  // namespace

const std::vector<OptionSpec>& reconstruction_option_specs() {
  static const std::vector<OptionSpec> specs = {
      {"image", "input image (.png, .jpg, .tif, .fits)", &O::image, false},
      {"-o,--output", "output volume (.nrrd, .fits, .vti, .vdb, .rawvolume)", &O::out, false},
      {"--config", "TOML file with any of these options (flags override it)", &O::config, false},
      {"--views-file", "general tomography: views and images from a views file", &O::views_file, false},
      {"--symmetry", "axial or spherical", &O::symmetry},
      {"--axis-angle", "axial: degrees counter-clockwise from image up, or 'auto'", &O::axis_angle},
      {"--inclination",
       "axial: the axis' tilt out of the sky plane, degrees; positive brings its +end (the end at --axis-angle) "
       "toward the observer",
       &O::inclination},
      {"--views", "number of virtual cameras", &O::views},
      {"--size", "volume edge N (N³ voxels), or auto: the nebula's region in pixels, rounded up to 16", &O::size},
      {"--max-size", "the largest N that --size auto takes", &O::max_size},
      {"--solve-size",
       "photographs: FISTA runs at this edge and the N³ volume is its correction on the symmetric inversion at N, "
       "held to the Earth view (0: FISTA at N; default 64, or what a views file's run was saved with)",
       &O::solve_size, false},
      {"--iterations",
       "outer FISTA iterations at the solve size (default 6 for a photograph, 1 for a views file; 0: the symmetric "
       "inversion held to the Earth view; with --inner 0, the inversion alone)",
       &O::iterations, false},
      {"--levels", "coarse to fine: levels in all (1: the full size only), or auto", &O::levels},
      {"--coarse-iterations", "FISTA iterations at each coarser level (default 6, or a views file's saved ones)",
       &O::coarse_iterations, false},
      {"--init",
       "FISTA's start: abel (the symmetric inversion, swept about an inclined axis), zero, or auto (abel)",
       &O::init},
      {"--streak-guard",
       "FISTA's answer gives way to the held preview where its novel views have this many times the angular fine "
       "structure of its Earth view (default 4 for a photograph, or a views file's saved one; 0: never)",
       &O::streak_guard, false},
      {"--inner", "Earth-view constraint iterations (0: none)", &O::inner},
      {"--final-inner",
       "extra Earth-view constraint iterations after the last one (default 2 for a photograph, 8 for a views file)",
       &O::final_inner, false},
      {"--cg-steps", "CG steps per constraint iteration", &O::cg_steps},
      {"--tau", "number, r*K, a volume file, or auto", &O::tau},
      {"--tau-scale", "auto tau: tau at the edge as a fraction of max 2A'b", &O::tau_scale},
      {"--jitter", "axial: axis tilt in degrees (default 4); spherical: centre shift in voxels (default 0)",
       &O::jitter, false},
      {"--distribution", "random or uniform", &O::distribution},
      {"--seed", "random seed", &O::seed},
      {"--save-views", "write the virtual cameras as a views file", &O::save_views, false},
      {"--centre,--center", "symmetry centre X,Y in input pixels (default: estimated)", &O::centre, false},
      {"--crop", "auto (frame the nebula), none (the whole image) or X0,Y0,X1,Y1", &O::crop},
      {"--channels", "rgb (default for colour input) or luma", &O::channels},
      {"--compress", "smaller files: NRRD as gzip (lossless), OpenVDB with half floats", &O::compress},
      {"--keep-stars", "leave point sources (stars) in the image", &O::keep_stars},
      {"--saturation", "mask pixels at or above this level in any channel (linear values as read; 0: none)",
       &O::saturation, false},
      {"--mask",
       "mask the pixels of discs X,Y,R (input pixels, several joined by ';'), as --saturation masks: a star the "
       "detector leaves, a satellite trail's knot, a defect",
       &O::mask, false},
      {"--linear", "take 8/16-bit values as linear instead of decoding sRGB", &O::linear},
      {"--no-background", "keep the sky background", &O::no_background},
      {"--ensemble",
       "K runs that vary what the photograph leaves open (camera seed, jitter, axis angle, tau, where "
       "along each ray the asymmetric rest lies): OUT is their "
       "mean, OUT_std.EXT the luminance's standard deviation (0: one run)",
       &O::ensemble, false},
      {"--tolerance", "stop when the relative change of x falls below", &O::tolerance},
      {"--log-json", "write the per-iteration log as JSON", &O::log_json, false},
      {"--checkpoint", "checkpoint file (written atomically)", &O::checkpoint, false},
      {"--checkpoint-every", "iterations between checkpoints", &O::checkpoint_every},
      {"--resume",
       "continue from --checkpoint (default OUT.checkpoint, written when a signal stops the run) if it exists",
       &O::resume},
      {"--backend", "auto (a CUDA device when there is one), cpu or cuda", &O::backend},
      {"-q,--quiet", "no progress output", &O::quiet},
  };
  return specs;
}

std::string OptionSpec::long_flag() const {
  for (std::size_t at = 0; at < flags.size();) {
    const std::size_t end = std::min(flags.find(',', at), flags.size());
    const std::string name = flags.substr(at, end - at);
    if (name.rfind("--", 0) == 0 || name[0] != '-') return name;
    at = end + 1;
  }
  return flags;
}

std::string OptionSpec::keyword() const {
  std::string k = long_flag();
  k.erase(0, k.find_first_not_of('-'));
  std::replace(k.begin(), k.end(), '-', '_');
  return k;
}

const OptionSpec* find_option(const std::string& name) {
  for (const OptionSpec& s : reconstruction_option_specs()) {
    if (s.keyword() == name) return &s;
    for (std::size_t at = 0; at <= s.flags.size();) {  // each spelling: "--centre,--center"
      const std::size_t end = std::min(s.flags.find(',', at), s.flags.size());
      if (s.flags.compare(at, end - at, name) == 0) return &s;
      at = end + 1;
    }
  }
  return nullptr;
}

void set_option(ReconstructionOptions& o, const std::string& name, const std::string& text) {
  const OptionSpec* spec = find_option(name);
  require(spec != nullptr, "reconstruct has no option '" + name + "'");
  const std::string flag = spec->long_flag();
  const auto bad = [&](const char* what) { fail(flag + " must be " + what + ", not '" + text + "'"); };
  std::visit(
      [&](auto member) {
        using T = std::remove_reference_t<decltype(o.*member)>;
        char* end = nullptr;
        errno = 0;
        if constexpr (std::is_same_v<T, std::string>) {
          o.*member = text;
        } else if constexpr (std::is_same_v<T, bool>) {
          if (text == "true" || text == "1" || text == "yes" || text == "on") o.*member = true;
          else if (text == "false" || text == "0" || text == "no" || text == "off") o.*member = false;
          else bad("true or false");
        } else if constexpr (std::is_same_v<T, double>) {
          const double v = std::strtod(text.c_str(), &end);
          if (text.empty() || *end != '\0' || !std::isfinite(v)) bad("a number");
          o.*member = v;
        } else if constexpr (std::is_same_v<T, int>) {
          const long v = std::strtol(text.c_str(), &end, 10);
          if (text.empty() || *end != '\0' || errno == ERANGE || v < INT_MIN || v > INT_MAX) bad("an integer");
          o.*member = int(v);
        } else {
          const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
          if (text.empty() || *end != '\0' || errno == ERANGE || text.find('-') != std::string::npos)
            bad("a non-negative integer");
          o.*member = T(v);
        }
      },
      spec->field);
}

}  // namespace neb
