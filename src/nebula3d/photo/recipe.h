// The recipe a photograph's volume carries in its header (issue #18): the
// preparation's box, centre, axis, sky, stars and decoding, so that
// `compare` (photo/compare.h) scores against exactly the input the
// reconstruction saw, and a user can see how a volume was made.
// Test: pipeline_test Replay.* (recorded keys replayed; a bare volume).
#pragma once
#include <string>
#include <utility>
#include <vector>

#include "nebula3d/geometry/volume.h"
#include "nebula3d/photo/prepare.h"

namespace neb {

// What the preparation was asked (beside what it found, PreparedImage).
struct PhotoRecipe {
  bool axial = true;
  bool background = true;   // the sky background was removed
  bool keep_stars = false;
  bool linear = false;      // 8/16-bit values taken as linear
  bool luma = false;        // the luminance alone
  std::string source;       // the photograph's absolute path, or "(in memory)"
  double inclination_deg = 0;  // recorded when not 0 (nebula3d_inclination_deg)
  double saturation = 0;       // --saturation, recorded when not 0 (nebula3d_saturation)
  std::vector<MaskDisc> mask;  // --mask, recorded when given (nebula3d_mask)
};

// The header keys of a photograph's volume (nebula3d_input_box, ...).
std::vector<std::pair<std::string, std::string>> preparation_keys(const PhotoRecipe& recipe, const PreparedImage& p);

// The options that replay a volume's recorded preparation on the same
// photograph. A volume without a recipe (made elsewhere, or before it was
// recorded) is replayed with the defaults over its nebula3d_input_box, or
// over the whole photograph padded about its centre.
struct Replay {
  PrepareOptions prepare;  // crop: the box; size: the volume's
  bool linear = false, luma = false;
  double saturation = 0;   // pixels at or above it were masked (core/image.h masked_pixels)
  std::vector<MaskDisc> mask;  // and these discs
  bool recorded = false;   // whether the volume held the recipe
};
Replay replay_preparation(const Volume& v, const std::string& name, int photo_width, int photo_height);

}  // namespace neb
