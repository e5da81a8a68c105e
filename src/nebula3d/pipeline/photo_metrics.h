// How a reconstruction of a real photograph looks, in numbers (issue #11,
// docs/validation.md "Real photographs"): the Earth view against the
// photograph as displayed, the stars left, the flux kept, and the clutter and
// artefacts of novel views. `nebula3d compare` prints them.
//
// Tests: pipeline_test PhotoMetrics.*.
#pragma once
#include "nebula3d/io/image.h"

namespace neb {

// Relative L2 error of the displayed (sRGB-encoded) values of `render` against
// those of `photo`, after one exposure s fitted in linear light
// (s = ⟨R, P⟩ / ⟨R, R⟩ over all channels). Both are linear images of one size
// and channel count. With `quantise`, the render is first rounded to 8 bits
// after its default tone mapping, as its PNG stores it.
double displayed_error(const Image& render, const Image& photo, bool quantise = true);

// Fraction of a view's flux outside the disc of `radius` pixels about the
// image centre: a reconstruction confined to the nebula's ball projects
// inside that disc from every side, so this is clutter (stars turned into
// rings, streaks, noise).
double outside_flux_fraction(const Image& view, double radius);
// The brightest pixel outside the disc as a fraction of the view's white
// level (its 99.5th luminance percentile, what `render` maps to white): how
// visible the worst streak or ring is.
double outside_peak(const Image& view, double radius);

// Point sources of `photo` (sky subtracted) that are still point sources,
// within `tolerance` pixels, in `render` (same size); stars within
// `keep_radius` of the centre (a nebula's central star) are not counted.
struct PointSourceCount {
  int in_photo = 0, in_render = 0;
  double star_flux = 0;  // the photograph's point-source flux (top-hat), luminance
};
PointSourceCount point_sources_left(const Image& photo, const Image& render, double tolerance = 1.5,
                                    double keep_radius = 0);

}  // namespace neb
