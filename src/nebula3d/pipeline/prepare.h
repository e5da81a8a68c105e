// From a photograph to the data of the reconstruction (paper Fig. 2): sky
// background subtraction, optional star removal, the symmetry axis estimate,
// centring, padding to a square and area-averaged resampling (CONTRACT §6).
#pragma once
#include <optional>

#include "nebula3d/io/image.h"

namespace neb {

// Robust sky level per channel: the sigma-clipped median (3σ, 5 rounds) of
// a border frame `frame` (fraction of the shorter side) of the image.
std::vector<float> estimate_background(const Image& img, double frame = 0.05);
// Subtracts `level` per channel and clamps at zero (emission is non-negative).
void subtract_background(Image& img, const std::vector<float>& level);

// Removes compact point sources (stars): pixels standing more than `sigma`
// robust deviations above a median-filtered copy (window `window`), and the
// ring of pixels around them, are replaced by that local median. Returns the
// number of pixels replaced.
int remove_stars(Image& img, double sigma = 5.0, int window = 9);

// Symmetry-axis angle θ (degrees, counter-clockwise from image up, in
// [0, 180)) about the intensity centroid: the principal axis of the second
// moments, refined by maximising mirror symmetry about the axis.
double estimate_axis_angle(const Image& img);
// Intensity centroid in pixels (column, row from the top).
std::pair<double, double> intensity_centroid(const Image& img);

// Crops or pads (with zeros) to the square of least size centred on
// (cx, cy) (default: the image centre) that holds the whole image, then
// resamples to n × n by exact area averaging. Values are means, so the
// intensity scale is kept.
Image square_and_resample(const Image& img, int n, std::optional<std::pair<double, double>> centre = {});

}  // namespace neb
