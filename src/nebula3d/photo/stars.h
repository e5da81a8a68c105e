// Point sources (foreground stars) in a photograph of a nebula: detected at
// the scale of the point-spread function, separated from the nebula's
// extended emission, and filled from their surroundings (issue #11).
//
// Why: every virtual camera sees the same photograph, so a star becomes a
// sphere (spherical setup) or a ring about the axis (axial) in the volume,
// and novel views show it as a ring or a streak. A planetary nebula's central
// star belongs to it and is kept (`keep_near`).
//
// Method (in the spirit of DAOFIND / Source Extractor, with OpenCV's
// morphology and connected components):
//  1. The white top-hat T = L − opening(L, disc of radius ≈ 3 FWHM) of the
//     luminance keeps what is narrower than the disc (stars, their spikes)
//     and drops the nebula's extended emission.
//  2. A star is a local maximum of T standing k·σ over the noise with a
//     point-like profile: the median of T on a ring at 3 half-widths is a small
//     fraction of the peak (a filament or a ridge crossing the ring is not);
//     on bright nebula its 90th percentile (a knot on a sharp rim is not).
//  3. Its footprint grows with its brightness: the radius where its radial
//     profile has come down to the local sky (or flattens onto the nebula
//     under it; for a saturated star on dark sky, while its ring stays
//     round, flat in linear light as well as displayed, since the sRGB
//     curve flattens a halo's wing), plus,
//     for saturated stars on dark sky, the top-hat pixels near it (halo and
//     diffraction spikes) where the top-hat is at least half the light and
//     that the star reaches without climbing (a nebula's texture is
//     neither).
//  4. Saturated stars wider than the disc (a flat core the top-hat misses)
//     are the round saturated blobs.
//  5. Colour: a detection whose excess over its surroundings is red line
//     emission (R ≫ G ≈ B, from Hα + [N II]), with no broadband peak, is a
//     nebular knot, not a star, and stays (issue #23 item 1; stars are
//     broadband, their green never small beside both other channels).
//  6. The footprints are filled per channel from the surrounding nebula
//     (multi-scale normalized convolution, Knutsson & Westin 1993).
// Detection works on the luminance as displayed (sRGB-encoded), where a
// processed photograph's noise is even and a star is what the eye sees.
//
// Tests: pipeline_test Stars.* (planted stars of known flux on a known
// nebula, bright stars with spikes, the central star kept, knots on a sharp
// rim kept, emission knots kept by their colour, a bright star's halo and
// spikes on dark sky).
#pragma once
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "nebula3d/io/image.h"

namespace neb {

struct Star {
  double x = 0, y = 0;  // peak, pixels (column, row from the top)
  double peak = 0;      // top-hat peak above the local sky (displayed luminance)
  double flux = 0;      // top-hat flux inside the footprint (linear luminance)
  double radius = 0;    // footprint radius, pixels
  // A saturated star's halo followed down to dark sky may still stand a
  // displayed step over the sky at the footprint's rim: the outer radius
  // out to which subtract_halos looks for it (0: none).
  double halo = 0;
  // Found by a broad bright core that does not clip (stars.cpp step 5); such
  // a core inside the nebula's region that holds over a quarter of its
  // light is the nebula's and is not a star (detect_stars).
  bool broad = false;
};

struct StarOptions {
  double sigma = 5;    // detection threshold in noise σ of the top-hat
  double fwhm = 0;     // point-spread function FWHM in pixels; 0: measured
  double noise = 0;    // noise σ of the displayed top-hat; 0: measured (MAD)
};

struct StarField {
  int width = 0, height = 0;
  std::vector<Star> stars;
  std::vector<int> owner;  // per pixel: 1 + the index of the star whose footprint holds it, or 0
  double fwhm = 0, noise = 0;
  std::vector<std::uint8_t> mask() const;  // 1 where a footprint lies
};

// Detects the point sources of a background-subtracted linear image.
StarField detect_stars(const Image& img, const StarOptions& options = {});

// Drops the stars within `radius` pixels of (x, y) or whose footprint holds
// it, and their footprints (a planetary nebula's central star).
void keep_stars_near(StarField& field, double x, double y, double radius);

// The diffraction spikes of a bright star kept in the image (a planetary
// nebula's central star, issue #23 item 2): in 3D every view would carry
// them, so they become bright planes through the nebula. Found in the
// angular profile of the top-hat just outside the star's core (where the
// ring median falls to half the centre's value; the median over 6 FWHM of
// radius, per half-degree): a four-vane spider's two opposite,
// perpendicular pairs of narrow arms standing 8 robust σ over the profile's
// level. Each arm is followed out while its crest, averaged over 5 px,
// stands 2σ over the top-hat's noise; the mask holds the arms (FWHM + ½ px either side, 2 px at least) beyond the
// core, so the core stays. Empty without four arms.
std::vector<std::uint8_t> spike_mask(const Image& img, const Star& star, double fwhm);

// Drops from the field the detections that come in mirror pairs about the
// nebula's symmetry, and returns how many: two detections of fluxes within a
// factor 2, each at the other's mirror point within max(1 px, 0.4 FWHM) +
// 0.5 % of its distance from the centre, under a reflection that maps the
// symmetric nebula onto itself (through the centre; axial, with the axis
// angle in degrees, also across the axis or across the equator). Stars fall
// where they will, so a pair is taken only where the detections as bright
// would make such a pair by chance less than once in 20 photographs. The
// twin need not be a detection (noise may take it below the detector's
// tests): where no footprint lies at the mirror point, the top-hat of `img`
// (the image the field was detected on) about the detection and about its
// mirror point, correlated at 0.8 or more with a peak within a factor 2,
// also makes a pair. An equatorial ring seen edge on ends in two such knots,
// a bipolar nebula's ansae are two more; in a monochrome or synthetic image
// they have no colour to tell them from stars (line_dominated), and the PSF
// measured on them makes them point-like. Test: Stars.MirrorPairsAreNebula.
int keep_mirror_pairs(StarField& field, const Image& img, double cx, double cy, std::optional<double> axis_angle);

// Drops the star at (x, y) from the field (keep_stars_near, the radius
// max(4, 3 FWHM)) and returns the mask to fill: the other footprints and the
// kept star's spikes.
std::vector<std::uint8_t> keep_central_star(StarField& field, const Image& img, double x, double y);

// Fills the masked pixels of every channel from their surroundings: each
// takes the Gaussian-weighted mean of the valid pixels about it at the finest
// scale (1.5 to 192 px) whose window is at least a quarter valid, relaxed
// to the harmonic fill (Laplace's equation with the surroundings as the
// boundary), so that a hole follows its own rim. `under_the_image` (for
// stars and their spikes, which only add light) keeps every filled pixel at
// or below the largest value of `img` within 1 px of it, while it is
// solved (projected SOR). Test: Stars.FillAcrossAnEdgeStaysUnderThePhotograph.
void inpaint(Image& img, const std::vector<std::uint8_t>& mask, bool under_the_image = false);

// Gives the fills of `inpaint(filled, mask, true)` the fine texture of
// their surroundings (issue #23 item 3): a harmonic fill is smooth, and on
// grainy nebula or in a field of faint stars it shows as a blotch. Each hole
// (a footprint and the 2 px about it that inpaint fills) takes the fine
// texture (the image less its 2 px blur) of the same shape moved to a
// nearby place clear of fills and of the stars' wings about them, from 16
// directions at 1–4 times its span: the place whose spread per channel is
// nearest that of the clear pixels about the hole (their RMS, at most 3
// robust σ), scaled down to it, never up. All channels take the same place
// and one factor per pixel, so the grain keeps its colour. A pixel of the
// source more than 3 robust σ out (a faint star's peak) is brought down to
// 3σ; a dip is at most half the fill's level and a rise at most the level,
// so dark sky takes no specks; and the result stays at or under `photo`
// (the image before the fill, its largest value within 1 px), as the fill
// does. Test: Stars.FillTakesTheTextureOfItsSurroundings.
void match_texture(Image& filled, const Image& photo, const std::vector<std::uint8_t>& mask);

// Takes off each star's halo beyond its footprint (Star::halo), before the
// footprints are filled, so that a fill takes the sky's level at its rim
// and not the halo's (issue #23 item 3: the Antennae's and M58's field
// stars, 512², left grey discs 40–50 px across; the Cat's Eye's, on the
// nebula's faint outer halo, a smooth patch). The halo is radial: per
// channel, the mean over eight 45° sectors of each sector's median in
// each 1 px ring, less the least such mean in the outer half of the
// reach, held non-increasing outward. A smooth background's ring mean does
// not fall with the radius where it is harmonic, and rises where it is
// convex (a nebula's outskirts), so the nebula about a star is not taken
// for its halo. Taken off only where it looks like a star's (Star::halo is
// set only where the sky three footprint radii out is dark): it falls by
// 4× from the rim to midway, and holds under a fifth of the light within
// the footprint (stars' halos 0.04–0.13; a galaxy's clipped core, a
// reflection nebula about its star or a filament through a small star
// 0.3–4), and no pixel goes under the sky less its spread. Test:
// Stars.HaloBesideANebulaIsTakenOffBeyondTheFootprint.
void subtract_halos(Image& img, const StarField& field);

// Detects and removes the stars; returns the number removed.
int remove_stars(Image& img, const StarOptions& options = {},
                 std::optional<std::pair<double, double>> keep_centre = {});

}  // namespace neb
