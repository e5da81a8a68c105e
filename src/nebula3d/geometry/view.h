// Orthographic views (virtual cameras), CONTRACT §2. Views are plain data:
// symmetry setups generate them, the views file stores them, the projector
// consumes them (ASTRA's GeometryUtil3D).
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "nebula3d/core/vec3.h"
#include "nebula3d/geometry/grid.h"
#include "nebula3d/geometry/outline.h"

namespace neb {

struct View {
  Vec3 direction{0, 0, -1};  // unit; light travels along it toward the image plane
  Vec3 up{0, 1, 0};          // unit, perpendicular to direction
  int width = 1, height = 1;
  double pixel_size = 1.0;   // world units
  Vec3 offset{0, 0, 0};      // in-plane offset of the projection centre
  bool constraint = false;   // enforced by Bx = c when inner iterations are asked for
  std::string image;         // file name (views files); empty for generated views

  Vec3 right() const { return cross(direction, up); }
  std::int64_t pixel_count() const { return std::int64_t(width) * height; }
  // Start point (t = 0) of pixel (c, r)'s ray, CONTRACT §2.
  Vec3 ray_origin(double c, double r) const {
    return ((c - (width - 1) * 0.5) * pixel_size) * right() +
           (((height - 1) * 0.5 - r) * pixel_size) * up + offset;
  }
};

// The Earth view for an image of w×h pixels of size s.
View earth_view(int width, int height, double pixel_size);

// Throws InputError when the view is not usable: zero or non-finite direction,
// up parallel to the direction, non-positive sizes. Normalises direction and
// re-orthogonalises up (within 1e-6 of perpendicular is accepted as given).
void validate_view(View& v, const std::string& where);

// A point source held apart from the tomography (issue #23 item 4: a
// planetary nebula's kept central star). Every virtual camera sees it at the
// same place in its copy of the photograph, which no one point in 3D does
// unless it sits at the symmetry centre; the solver would make it a ring or a
// shell and lay its rest along the Earth view's ray, a line through the
// volume in the side and top views. Instead it is taken out of the images and
// added to the result as a spherically symmetric ball about `centre`
// (world), with the profile f(r) = profile[channel][k] at r = k·spacing,
// piecewise linear, zero beyond the last node (symmetry/abel.h
// point_source_ball): a star from every direction, whose Earth view is the
// star's azimuthal mean profile. With `columns`, each column of voxels
// (i, j) along z in the square [x0, x0 + size) × [y0, y0 + size) is scaled
// so that its sum is columns[channel][(j − y0)·size + (i − x0)] (the
// photograph's star, for a grid-aligned Earth view): the Earth view is then
// the star itself, not its mean profile.
struct PointSource {
  Vec3 centre{0, 0, 0};
  double spacing = 1.0;  // world units
  std::vector<std::vector<float>> profile;  // [channel][node]
  int x0 = 0, y0 = 0, size = 0;             // the columns' square (size 0: none)
  std::vector<std::vector<float>> columns;  // [channel][size²]: column sums, world units × values
};

struct ViewSet {
  VolumeGeometry volume;
  std::vector<View> views;
  std::string start;  // optional "start": a volume FISTA starts from (path relative to the file)
  // Optional "support_radius" (world units): the Earth-view constraint fills
  // empty voxels only inside this ball (EqualityConstraint); 0: everywhere.
  double support_radius = 0;
  // Optional "emission_radius" (world units): FISTA keeps x = 0 outside this
  // ball (FistaOptions::emission_radius); 0: nowhere.
  double emission_radius = 0;
  // Optional "earth_columns": the Earth-view constraint projects exactly by
  // the column sums where the Earth view is grid-aligned, with a
  // photograph's 2 final steps (projectors/earth_columns.h), as the
  // photograph's run that saved the file did; false: the projector and CG.
  bool earth_columns = false;
  // Optional "constraint_power" (1 or 2): the metric of the Earth-view
  // constraint's correction, x + ε or x²/x̄ + ε (EqualityConstraint::
  // weight_power); a photograph's run writes 2.
  int constraint_power = 1;
  // Optional "constraint_fine_sigma" (pixels, ≥ 0): the residual's fine part
  // placed apart (EqualityConstraint::fine_sigma); a photograph's run
  // writes 1.5. 0: none.
  double constraint_fine_sigma = 0;
  // Optional "symmetry" record of a photograph's run (what made the views;
  // the views themselves are what counts): its axis angle and its
  // inclination out of the sky plane, degrees (CONTRACT §8). Written for
  // axial runs; NaN when absent.
  double axis_angle_deg = std::nan("");
  double inclination_deg = std::nan("");
  // Optional "point_sources": balls added to the result (PointSource), as a
  // photograph's run with a kept central star adds them.
  std::vector<PointSource> point_sources{};
  // Optional "support_outline" {axis, step, radius}: the Earth-view
  // constraint fills empty voxels only inside this solid of revolution too
  // (geometry/outline.h), as an axial photograph's run writes it.
  AxialOutline support_outline{};
  // Optional "schedule": how the photograph's run that saved the file was
  // solved, so that `reconstruct --views-file` solves it so too (options
  // left at "auto" take it; docs/guide.md "Views files"). Without it a views
  // file is solved as general tomography (FISTA at N, one level).
  struct Schedule {
    bool present = false;
    int iterations = 1, levels = 1, coarse_iterations = 6, solve_size = 0, final_inner = 2;
    bool probe_power = false;
    double depth_tilt = 0;
    // The streak guard and its radius (world units; ReconstructJob::
    // streak_guard, guard_radius); 0: none.
    double streak_guard = 0, guard_radius = 0;
    // The run's τ as resolved ("auto" measures it where FISTA runs):
    // "constant", "radial" (value·|p − centre|) or "axial" (value·distance
    // from the axis through centre); empty: not recorded (a τ volume).
    std::string tau_kind;
    double tau_value = 0;
    Vec3 tau_centre{0, 0, 0}, tau_axis{0, 1, 0};
  } schedule{};
  // Optional "solve_start": FISTA's start at the solve size (a volume of
  // schedule.solve_size³; "start" is the one at N).
  std::string solve_start;
  // Optional "pixel_weights": an image of 0/1 weights for every view (a
  // photograph's pixels that count: ReconstructJob::pixel_weights); the
  // views' images are taken as zero where it is.
  std::string pixel_weights;
};

// Views file (CONTRACT §4). Paths in "image" stay as written; resolve them
// against the file's folder with resolve_image_path.
ViewSet read_views_file(const std::string& path);
void write_views_file(const std::string& path, const ViewSet& set);
std::string resolve_image_path(const std::string& views_file, const std::string& image);

}  // namespace neb
