// From a photograph to the data of the reconstruction (paper Fig. 2, issue
// #11): sky background subtraction, star removal, the nebula's main region,
// its centre and symmetry axis, the crop that frames it, and the area-
// averaged resampling to N × N (CONTRACT §6, §7). `reconstruct` and `compare`
// share this one recipe, so a comparison sees what the reconstruction saw.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "nebula3d/io/image.h"
#include "nebula3d/photo/stars.h"

namespace neb {

// Robust sky level per channel: the sigma-clipped median (3σ, 5 rounds) of
// a border frame `frame` (fraction of the shorter side) of the image. With
// `sigma`, also the clipped noise σ per channel.
std::vector<float> estimate_background(const Image& img, double frame = 0.05, std::vector<float>* sigma = nullptr);
// The sky level that a photograph's preparation subtracts (CONTRACT §7;
// `--no-background` keeps it): estimate_background's, unless the border
// frame holds no flat sky. A nebula (or a synthetic projection) that fills
// the frame brings itself into the border, and its median there, taken for
// the sky, cut half of it away (Marschner–Lobb's Earth view lost its dim
// half). The frame is taken for nebula where the darkest of its 16 parts (4
// a side) is above 5 % of white (the 99.9th percentile of the luminance)
// and under half its brightest: a sky, flat or with a gradient, is dark
// beside the nebula, and a pedestal of raw counts is flat. The level is then
// the darkest part's, which a sky under the nebula cannot exceed, and
// `frame_is_nebula` says so. Test: Prepare.FrameFillingNebulaKeepsItsDimSide.
std::vector<float> sky_level(const Image& img, bool* frame_is_nebula = nullptr);
// Subtracts `level` per channel and clamps at zero (emission is non-negative).
void subtract_background(Image& img, const std::vector<float>& level);

// The nebula in a starless, sky-subtracted image: the connected region of the
// smoothed luminance above the noise that holds the most flux, with the
// regions of at least 3 % of its flux (detached lobes).
struct NebulaRegion {
  double cx = 0, cy = 0;           // flux centroid, pixels (column, row from the top)
  double flux = 0;                 // luminance summed over the region
  std::vector<std::uint8_t> mask;  // 1 inside the region
};
NebulaRegion find_nebula(const Image& starless);

// Symmetry-axis angle θ (degrees, counter-clockwise from image up, in
// [0, 180)) about (cx, cy): the principal axis of the second moments inside
// `mask` (all pixels if empty), refined by maximising the mirror symmetry of
// the image about the axis line.
double estimate_axis_angle(const Image& img, double cx, double cy, const std::vector<std::uint8_t>& mask = {});
// The same about the intensity centroid, over the whole image.
double estimate_axis_angle(const Image& img);
// Intensity centroid in pixels (column, row from the top).
std::pair<double, double> intensity_centroid(const Image& img);
// Refines a symmetry centre: axial (axis angle given) by the mirror symmetry
// about the axis and about the equator, spherical (no angle) by the point
// symmetry; searched within `reach` pixels of (cx, cy).
std::pair<double, double> refine_centre(const Image& img, double cx, double cy, double reach,
                                        std::optional<double> axis_angle, const std::vector<std::uint8_t>& mask = {});

// A region of the input, input pixels, top-left origin, end exclusive
// (CONTRACT §7 "input_box"); it may extend past the image (padded with zeros).
struct CropBox {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  std::array<int, 4> as_array() const { return {x0, y0, x1, y1}; }
};
// "X0,Y0,X1,Y1"; one-line errors for malformed, empty or off-image boxes.
CropBox parse_crop_box(const std::string& text, int image_width, int image_height);
// The least integer square box whose half side is at least `half`, centred
// on (cx, cy) (pixel centres at integers) within half a pixel: an even side
// centres on a pixel edge, an odd one on a pixel centre, and the parity that
// misses less is taken.
CropBox square_box(double cx, double cy, double half);
// The same centring for a given side.
CropBox square_box_of_side(double cx, double cy, int side);

// Resamples a square box of the image to n × n by exact area averaging (each
// output pixel the mean of the piecewise-constant input over its footprint,
// zero outside the image), so the intensity scale is kept.
Image resample_box(const Image& img, const CropBox& box, int n);
// Crops or pads (with zeros) to the square of least size centred on
// (cx, cy) (default: the image centre) that holds the whole image, then
// resamples to n × n by exact area averaging.
Image square_and_resample(const Image& img, int n, std::optional<std::pair<double, double>> centre = {});

enum class CropMode { automatic, none, box };

// --size auto (CONTRACT §8): the covered region's pixel size rounded up to
// a multiple of 16, at most max_size (and at least 16).
int automatic_size(int region_pixels, int max_size);

struct PrepareOptions {
  int size = 128;           // N; 0: automatic_size of the input box
  int max_size = 512;       // the cap of size 0
  bool background = true;   // subtract the sky level
  bool keep_stars = false;  // leave point sources in
  CropMode crop = CropMode::automatic;
  CropBox box;                                    // CropMode::box
  std::optional<std::pair<double, double>> centre;  // symmetry centre, input pixels (default: estimated
                                                  // with crop auto, the image's or the box's centre else)
  bool axial = true;                              // axial (else spherical) symmetry
  bool auto_axis = false;                         // estimate the axis angle
  double axis_angle = 0;                          // axial, when not estimated
  double margin = 0.15;                           // automatic crop: radius · (1 + margin) + 2 px
};

struct PreparedImage {
  Image image;          // n × n, what every virtual camera sees
  Image cleaned;        // the full input, sky subtracted and stars removed (unless kept)
  Image valid;          // n × n: the fraction of each pixel the input had values for (empty: all)
  CropBox input_box;    // the region of the input that `image` covers
  double axis_angle = 0;
  double centre_x = 0, centre_y = 0;  // symmetry centre, input pixels
  double nebula_radius = 0;           // the nebula's radius in output pixels (voxels)
  // Axial runs: along the axis (axis_angle) in steps of one output pixel,
  // sample i at (i − (size − 1)/2) from the centre, the nebula's region's
  // largest distance from the axis there, output pixels; −1 where it has
  // none. Empty for spherical runs.
  std::vector<double> axial_extent;
  int stars_found = 0, stars_removed = 0;
  bool frame_is_nebula = false;       // sky_level took the border's darkest part, not its median
  double fwhm = 0;                    // measured point-spread function, input pixels
  // The point sources kept in `cleaned` (a planetary nebula's central star,
  // photo/stars.h keep_central_star): their light-weighted centroids, input
  // pixels, and their footprints (1) in the input.
  struct KeptStar {
    double x = 0, y = 0;
  };
  std::vector<KeptStar> kept_stars;
  std::vector<std::uint8_t> kept_star_mask;
  // n × n: the kept stars' light, taken out of `image` (schedule/jobs.cpp
  // holds it apart as PointSource balls); empty: none.
  Image kept_light;
};

PreparedImage prepare_photograph(const Image& photo, const PrepareOptions& options);

}  // namespace neb
