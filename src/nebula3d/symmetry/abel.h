// The symmetric inversion (issue #16): for an exactly axisymmetric or
// spherically symmetric nebula, the Earth view alone determines the volume
// through the inverse Abel transform. nebula3d uses it as an instant preview
// (`--iterations 0`) and as FISTA's start (`--init abel`), which the
// tomography then corrects towards the jittered, constrained, asymmetric
// answer.
//
// Abel transform. A profile f(r) seen from the side projects to
//     P(x) = ∫ f(√(x² + z²)) dz = 2 ∫ₓ^∞ f(r) r / √(r² − x²) dr.
// Onion peeling with the exact chord integrals: f is piecewise linear on the
// nodes r_k = k·Δ (f_K = 0 beyond the last), so on a segment f = α + βr and
//     ∫ (α + βr) r / u dr = α·u + (β/2)(r·u + x² ln(r + u)),  u = √(r² − x²),
// exactly. Sampling P at x_i = r_i makes the matrix M (P = M f) upper
// triangular, and back substitution from the outside in, clamped at zero,
// inverts it (Dasch 1992 compares onion peeling with the three-point and
// other methods; the exact hat-function chords here avoid the annulus
// approximation of the textbook version).
//
// Axial: the prepared image is sampled along lines across the axis (the
// average of both sides, so a real image's left/right difference is split),
// each line inverted, and the profiles swept about the axis. Spherical: the
// azimuthal mean about the centre is inverted once and swept into a ball.
// The sweep samples each voxel centre, the trilinear field's convention.
//
// Tests: symmetry_test Abel.* (the Abel transforms of a Gaussian and of a
// uniform ball, round trips, phantoms at any axis angle).
#pragma once
#include <vector>

#include "nebula3d/geometry/grid.h"
#include "nebula3d/core/image.h"
#include "nebula3d/geometry/view.h"

namespace neb {

// M for nodes r_k = (k + o)·Δ, k < K, sampled at x_i = r_i: P = M f. With
// o = ½ the nodes are the pixels' distances from a centre between pixels
// (an even-sized image's), so that no sample is interpolated.
std::vector<double> abel_matrix(int nodes, double spacing, double offset = 0);
// P(x_i) of the piecewise-linear profile f (f_K = 0).
std::vector<double> abel_project(const std::vector<double>& f, double spacing);
// The non-negative f whose projection is p, by back substitution.
std::vector<double> abel_invert(const std::vector<double>& p, double spacing);
// The same with M given (abel_matrix(p.size(), spacing)), for many profiles on one set of nodes.
std::vector<double> abel_invert(const std::vector<double>& p, const std::vector<double>& m);

// Fills `x` (any brick of the volume) with the axisymmetric field whose Earth
// view is `image` (one channel, n × n, the volume's pixel grid), about the
// axis at `axis_angle_deg` through the volume's centre, averaged over the
// virtual cameras' axis tilts of up to `jitter_deg` (tilt_averaged; 0: the
// exact inversion). With `inclination_deg` the axis leans out of the sky
// plane (cameras.h axial_axis) and the profiles are swept about it,
// stretched by 1/cos i along it: an approximate start, not an inversion.
void axial_inversion(const Image& image, double axis_angle_deg, Field& x, double jitter_deg = 0,
                     double inclination_deg = 0);

// The axisymmetric profiles f(s, ρ) (profiles[reach + s][ρ], node units)
// averaged over the cameras' axis jitter (symmetry/cameras.h: a tilt θ
// uniform in [0, J] toward a uniform direction ψ). The mean of the tilted
// fields, E[f(R p)], is what the jittered views agree on, and what FISTA at
// full size converges toward. To first order a tilt moves a point p by
// θ n × p; its component along the axis is θρ sin(ψ − φ) and its radial one
// −θs sin(ψ − φ) (the azimuthal one leaves an axisymmetric field as it is),
// so in the meridional (s, ρ) plane p turns about the centre by
// α = θ sin(ψ − φ) (exactly: p keeps its distance r from the centre, so it
// stays on its circle in that plane), with density arccosh(J/|α|)/(πJ) on
// |α| < J and variance J²/6. The average is therefore a blur along circles
// about the centre of that plane by that density, in bins of at most one
// voxel of arc: none at the centre, an rms of 0.0285·r at J = 4° (10 px at
// r = 360). First order in θ: on the axis itself a tilt moves p off by θ·r,
// where α gives θ·|cos ω| (a blur up to 2× narrower there).
// A photograph's fine structure along and across the axis, which the exact
// inversion turns into sharp rings and sheets about the axis (issue #23
// item 5), is averaged as the views average it; the Earth view's own detail
// is restored by the hold. Test: symmetry_test Abel.TiltAverage*.
// `along_offset` and `node_offset` place line l at s = l − reach + along_offset
// and node k at ρ = k + node_offset (0 or ½).
std::vector<std::vector<double>> tilt_averaged(const std::vector<std::vector<double>>& profiles, int reach,
                                               double jitter_deg, double along_offset = 0, double node_offset = 0);
// The same for a spherically symmetric field about the centre.
void spherical_inversion(const Image& image, Field& x);

// A point source's ball (geometry/view.h PointSource) from its light alone:
// `light` (the star less the nebula beneath it, in the Earth view's pixels,
// every channel), its azimuthal mean about pixel (u, v) out to `radius`
// pixels on nodes half a pixel apart, inverted per channel, centred where
// the Earth view's ray through (u, v) meets the plane of the sky through the
// volume's centre. Its Earth view is that mean profile about (u, v); where
// the Earth view is grid-aligned (along −z, its pixels on the columns of
// `g`), the ball's columns are also scaled to the light itself
// (PointSource::columns), so that the Earth view is the star.
PointSource point_source_ball(const Image& light, double u, double v, double radius, const View& earth,
                              const VolumeGeometry& g);
// The Earth view's light of the balls that have columns (their column
// sums at the Earth view's pixels, grid-aligned as point_source_ball makes
// them; zero elsewhere): what was taken out of the photograph.
std::vector<float> point_source_light(const std::vector<PointSource>& sources, int channel, const View& earth,
                                      const VolumeGeometry& g);
// Adds channel `channel` of the ball to `x` (any brick; nothing where the
// source has no such channel). Test: symmetry_test Abel.PointSourceBall*.
void add_point_source(const PointSource& source, int channel, Field& x);

}  // namespace neb
