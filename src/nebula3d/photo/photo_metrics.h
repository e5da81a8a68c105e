// How a reconstruction of a real photograph looks, in numbers (issue #11,
// docs/validation.md "Real photographs"): the Earth view against the
// photograph as displayed, the stars left, the flux kept, and the clutter and
// artefacts of novel views. `nebula3d compare` prints them.
//
// Tests: pipeline_test PhotoMetrics.*.
#pragma once
#include <cstdint>
#include <vector>

#include "nebula3d/io/image.h"
#include "nebula3d/photo/prepare.h"

namespace neb {

// Relative L2 error of the displayed (sRGB-encoded) values of `render` against
// those of `photo`, after one exposure s fitted in linear light
// (s = ⟨R, P⟩ / ⟨R, R⟩ over all channels). Both are linear images of one size
// and channel count. With `quantise`, the render is first rounded to 8 bits
// after its default tone mapping, as its PNG stores it. Pixels where
// `exclude` (one per pixel, or empty) is 1 are left out: the photograph's
// masked ones (FITS NaN, ±inf, BLANK), which hold no value.
double displayed_error(const Image& render, const Image& photo, bool quantise = true,
                       const std::vector<std::uint8_t>& exclude = {});

// Fraction of a view's flux outside the disc of `radius` pixels about the
// image centre: a reconstruction confined to the nebula's ball projects
// inside that disc from every side, so this is clutter (stars turned into
// rings, streaks, noise).
double outside_flux_fraction(const Image& view, double radius);
// The brightest pixel outside the disc as a fraction of the view's white
// level (render.h luminance_level at the default percentile): how
// visible the worst streak or ring is.
double outside_peak(const Image& view, double radius);

// Streaks: radial hair shows as fine structure along circles about the
// centre. The share of a view's energy, on circles of radius 0.15 to 0.95 of
// `radius`, above a running mean over 9° of arc. A novel view of a
// symmetric reconstruction holds no finer angular detail than the Earth
// view, so the ratio of the two measures the streaks.
double angular_fine_structure(const Image& view, double radius);

// Lines (issue #23 item 6): the artefacts that a person sees in a novel view
// are thin straight structures that run further than the nebula's own
// texture: bands along the Earth view's rays, rings about the axis seen
// edge-on (parallel stripes), radial hair, the edges of the cube. The view's
// displayed values (sRGB after the default exposure, as its PNG shows them)
// are band-passed (difference of Gaussians, σ 1 and 3 pixels: what can be
// seen at 256²). At 16 orientations the band-pass is averaged over the three
// thirds of a segment of `length` pixels centred on each pixel; where all
// three have one sign, the smallest squared is that orientation's energy (a
// line runs through all three thirds, a point or a knot lies in one).
// Over the disc of `radius` pixels:
//  - bands: the energy of the strongest orientation summed over the disc,
//    less the mean over orientations (parallel stripes share one);
//  - radial: the energy along each pixel's radius less its mean over
//    orientations (hair);
//  - all: the mean over orientations (every segment-long structure).
// Each is per pixel of the disc, in displayed units squared.
struct LineEnergy {
  double bands = 0, radial = 0, all = 0;
};
LineEnergy line_energy(const Image& view, double radius, double length);
// A novel view's line artefacts against its Earth view: the shares of bands
// and of radial energy in all its segment energy, each beyond the Earth
// view's share (the photograph's own elongation and filaments), summed.
// 0: no more lines than the photograph; docs/gallery.md "Lines" shows how it
// ranks pictures against a person's judgements.
double line_artefacts(const LineEnergy& view, const LineEnergy& earth);

// Fine detail kept (CONTRACT §8 "detail", issue #22): the band-pass energy
// (difference of Gaussians, σ 0.7 and 2 pixels) of the luminance of
// `render` over that of `photo`, both at the photograph's resolution and
// size, the render's exposure fitted in linear light, over the pixels where
// `exclude` is 0 (the photograph's point sources and a margin). 1: as sharp
// as the photograph; a 128³ volume of a 512-pixel nebula scores about 0.4.
double detail_ratio(const Image& render, const Image& photo, const std::vector<std::uint8_t>& exclude);
// The pixels of the photograph's point sources (its star footprints grown by
// `margin` pixels), for detail_ratio.
std::vector<std::uint8_t> point_source_mask(const Image& photo, int margin = 2);

// The photograph's point sources (detected at full resolution in the
// sky-subtracted `photo`) inside `box`, and how many of them are still point
// sources, within 1.5 pixels, in `render` (the Earth view of the box at its
// own resolution). Stars within `keep_radius` input pixels of the box's
// centre (a nebula's central star) are not counted, nor the detections that
// the preparation keeps as mirror pairs about `centre` (the recorded
// symmetry centre; none: the box's) and `axis_angle` (none: spherical;
// photo/stars.h keep_mirror_pairs). `star_flux` is their
// top-hat luminance flux in the render's units (summed over its pixels).
struct PointSourceCount {
  int in_photo = 0, in_render = 0;
  double star_flux = 0;
};
PointSourceCount point_sources_left(const Image& photo, const CropBox& box, const Image& render, double keep_radius,
                                    std::optional<double> axis_angle = std::nullopt,
                                    std::optional<std::pair<double, double>> centre = std::nullopt);

}  // namespace neb
