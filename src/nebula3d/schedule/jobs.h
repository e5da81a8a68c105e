// From a user's input to a ReconstructJob (schedule/reconstruct.h), for the
// two kinds of run: a photograph with a symmetry (virtual cameras, the
// symmetric start, the header keys that record the preparation) and a views
// file (general tomography). Also automatic τ and the checkpoints' names.
// The recipe keys a photograph's volume records are photo/recipe.h's.
// The commands (cmd/) only parse options into these. In an MPI run rank 0
// reads and prepares, and the others receive the result.
// Test: tests/pipeline_test.cpp, tests/cli_test.cpp, tests/mpi_test.cpp.
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "nebula3d/photo/prepare.h"
#include "nebula3d/photo/recipe.h"
#include "nebula3d/schedule/reconstruct.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb {

struct PhotoSetup {
  std::string image;           // path
  // The photograph in memory (Python), read instead of `image` when given.
  std::shared_ptr<const Image> pixels;
  // Its FITS header cards, when in memory (an astropy HDU's); the WCS family
  // among them is resampled to the volume, as a FITS file's is.
  std::vector<std::string> header_cards;
  bool linear = false;         // 8/16-bit values are linear (no sRGB decoding)
  bool luma = false;           // reconstruct the luminance alone
  // Pixels at or above this value in any channel (as read: linear, [0, 1]
  // for 8/16-bit files, verbatim for FITS) are masked as saturated, like
  // the file's NaN, ±inf and BLANK pixels; 0: none.
  double saturation = 0;
  std::vector<MaskDisc> mask;  // discs masked too (--mask), in the input's pixels
  PrepareOptions prepare;      // size, crop, centre, axis (auto or given), stars, background
  std::string crop_box;        // crop box: "X0,Y0,X1,Y1", checked against the image (parse_crop_box)
  CameraSetup cameras;         // symmetry, distribution, views, jitter (< 0: the default), seed
  bool abel_start = true;      // start FISTA from the symmetric inversion
  std::string save_views;      // also write the virtual cameras as a views file (rank 0)
  // With prepare.size 0 (auto): the memory a run at N³ with this many
  // channels would need; N steps down by 16 until it fits what is available.
  std::function<std::uint64_t(int n, int channels)> memory_at;
};

struct PhotoJob {
  ReconstructJob job;
  PreparedImage prepared;      // rank 0's (the others hold the image alone)
  bool axial = true;
  Vec3 axis{0, 1, 0};
  std::vector<std::string> fits_cards;                     // WCS of the input, resampled
  std::vector<std::pair<std::string, std::string>> keys;   // the volume's header: the recipe
  double prepare_seconds = 0;
  std::int64_t masked_pixels = 0;                         // of the input (NaN, ±inf, BLANK, saturated)
};
PhotoJob photo_job(const PhotoSetup& setup, bool talk, const Comm& comm);

// General tomography: the views file's geometry, views and images (read by
// rank 0, broadcast), and its start volume when it names one and
// use_start.
// `schedule` (optional) receives the file's record of how its photograph's
// run was solved (ViewSet::Schedule).
ReconstructJob views_file_job(const std::string& path, bool use_start, const Comm& comm,
                              ViewSet::Schedule* schedule = nullptr);

// --save-views (rank 0): the views file of a photograph's job, once its
// options and τ are set, with the prepared image `img`, FISTA's starts, the
// pixel weights and the schedule beside it, so that `reconstruct
// --views-file` reproduces the run bit for bit.
void save_photo_views(const PhotoSetup& setup, const ReconstructJob& job, const Image& img,
                      const std::vector<std::string>& fits_cards, double job_axis_angle);

// Parses --tau: a number, "r*K" / "K*r" (distance to `centre`, or to the axis
// through `centre` along `axis` when axial is true), or the path of a volume
// file of the volume's size. Throws InputError on anything else.
TauField parse_tau(const std::string& text, const VolumeGeometry& g, bool axial, Vec3 centre, Vec3 axis);

// τ "auto": r·K (radial, or distance from the axis) with K chosen so that τ
// at the volume's edge (r = N/2) is tau_scale · max(2Aᵀb) of the first
// channel: large enough to clear the streaks far from the centre, small
// against the data term where the nebula is (paper Fig. 10).
TauField automatic_tau(const ReconstructJob& job, bool axial, Vec3 axis, double tau_scale, const Comm& comm);

// The checkpoint file of one channel of one rank: base, base.cC with several
// channels, and .rankR in an MPI run.
std::string checkpoint_path(const std::string& base, int channel, int channels, const Comm& comm);
// Removes this rank's checkpoints of every channel (the result is written).
void remove_checkpoints(const std::string& base, int channels, const Comm& comm);

}  // namespace neb
