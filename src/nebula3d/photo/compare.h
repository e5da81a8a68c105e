// `nebula3d compare` and Python's `nebula3d.compare` (issue #24 item 4): a
// reconstruction scored against its photograph, the preparation that made it
// replayed (schedule/jobs.h), with the sheet of the photograph, the Earth
// view and three novel views. The measures are photo_metrics.h's; the
// command only prints and writes what this returns.
//
// Test: python/test_nebula3d.py test_compare_equals_the_cli_json (the
// library against the command), and the gallery figures of docs/gallery.md.
#pragma once
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "nebula3d/core/image.h"
#include "nebula3d/distributed/backend.h"
#include "nebula3d/geometry/volume.h"
#include "nebula3d/photo/prepare.h"

namespace neb {

// The novel views that compare scores and shows (azimuth, elevation), and on
// which a reconstruction's streak guard measures FISTA's answer
// (ReconstructJob::streak_guard).
inline constexpr double kCompareNovelViews[3][2] = {{90, 0}, {45, 30}, {0, 90}};

struct CompareOptions {
  // For volumes that do not record their preparation (those that do say it
  // themselves): the sky was kept; 8/16-bit values were taken as linear.
  bool no_background = false, linear = false;
  Backend backend = Backend::cpu;  // the renders'
  int tile = 0;                    // sheet tiles of N × N pixels; 0: the volume's size
};

struct NovelViewScore {
  double azimuth = 0, elevation = 0;
  double clutter = 0, outside_peak = 0, streak_ratio = 0;
  // The clutter beyond the Earth view's own share outside the disc (≥ 0):
  // a photograph whose faint outskirts reach past the nebula's radius puts
  // that flux outside the disc in every view, rightly; what exceeds it is
  // what the reconstruction added (rings, streaks, haze).
  double clutter_excess = 0;
  // Line artefacts (photo_metrics.h line_artefacts) at 256²: bands, stripes
  // and hair beyond the Earth view's share.
  double lines = 0;
};

struct Comparison {
  double earth_displayed_error = 0;                         // against the photograph as displayed
  double earth_displayed_error_sky_subtracted = 0;          // against it with the sky subtracted
  double earth_displayed_error_input_as_reconstructed = 0;  // against the input the solver saw
  double detail = 0;
  int detail_width = 0;  // the photograph's pixels across the box
  int point_sources_photo = 0, point_sources_render = 0;
  double nebula_flux_kept = 0, nebula_radius = 0;
  std::vector<NovelViewScore> novel_views;  // azimuth 90°; 45° at 30°; elevation 90°
  double worst_clutter = 0, worst_streak_ratio = 0;
  double earth_outside = 0;  // the Earth view's share of flux outside the nebula's disc
  double worst_clutter_excess = 0;
  double worst_lines = 0;
  // An ensemble's volume (`reconstruct --ensemble K`, its std beside it):
  // K, and the std relative to the mean's luminance over the nebula's
  // voxels (luminance above 5 % of its peak), mean and 90th percentile.
  int ensemble = 0;
  double ensemble_relative_std_mean = 0, ensemble_relative_std_p90 = 0;
  CropBox input_box;
  Image sheet;  // sRGB: the photograph, the Earth view, the three novel views

  // CONTRACT §8's `compare --json` document (the sheet left out).
  nlohmann::json to_json() const;
};

// `image_path`'s photograph against volume v (read from `volume_name`, for
// messages). Throws InputError on sizes compare cannot score.
Comparison compare_with_photograph(const std::string& image_path, const Volume& v, const std::string& volume_name,
                                   const CompareOptions& options = {});

// Adds an ensemble's figures (above) when v records one and its std lies
// beside `volume_path` (io/volume_io.h: ensemble_std_path); else nothing.
void add_ensemble_figures(Comparison& c, const Volume& v, const std::string& volume_path);

}  // namespace neb
