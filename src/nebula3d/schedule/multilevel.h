// Coarse to fine (issue #12, lever 2): the same problem at N/2ᴸ, …, N/2, N,
// each level warm-starting the next, so that most iterations run where one
// costs 1/64 or 1/8 of a fine one (a ray walk costs ∝ pixels × cells along
// the ray, both halved per axis at each level).
//
// A coarser level keeps the world: the voxel edge and the pixel size double,
// the sizes halve, directions, up vectors and offsets stay. Then pixel c' of
// a coarse image is centred where the fine pixels 2c' and 2c'+1 meet, so the
// coarse data are 2×2 means of the fine images, in the same units (line
// integrals in world length). Coarse voxel I is centred between fine voxels
// 2I and 2I+1, so the coarse start is the 2×2×2 mean of the fine one and the
// fine start is the coarse trilinear field sampled at fine voxel i's
// coordinate (i − ½)/2 (zero beyond the outermost coarse centres, CONTRACT §1).
//
// The objective keeps its balance: a coarse pixel stands for 4 fine pixels
// and a coarse voxel for 8, so with F_fine ≈ 4·(‖A_c x_c − b_c‖² + 2 Σ τ x_c)
// a coarse level needs τ_c = 2·τ_fine at the same world point (coarser_tau).
//
// Tests: tests/multilevel_test.cpp.
#pragma once
#include <memory>
#include <vector>

#include "nebula3d/geometry/grid.h"
#include "nebula3d/geometry/view.h"
#include "nebula3d/solvers/regularization.h"

namespace neb {

VolumeGeometry coarser(const VolumeGeometry& g);
View coarser(const View& v);
// 2×2 means of a w × h image (w, h even).
std::vector<float> coarser_image(const std::vector<float>& image, int width, int height);
// τ at the coarse level of `fine` (see above).
TauField coarser_tau(const TauField& tau, const VolumeGeometry& fine);

// Any ratio (the solve level of a photograph, schedule/reconstruct.h): the
// same world cube on `size` voxels an edge (voxel edge h·N/size), a view's
// image on the same square at width·size/N pixels, and images resampled by
// exact area averaging (so that the coarse data are line integrals in the
// same units). With size = N/2 these are coarser() and coarser_image().
VolumeGeometry scaled(const VolumeGeometry& g, int size);
View scaled(const View& v, const VolumeGeometry& fine, const VolumeGeometry& coarse);
std::vector<float> scaled_image(const std::vector<float>& image, int width, int height, int new_width, int new_height);
// One view set's images resampled for another (the same views at another
// grid: coarser() or scaled()): 2×2 means where a side halves exactly, area
// averaging otherwise; images that views share are resampled once and stay
// shared.
std::vector<std::shared_ptr<const std::vector<float>>> scaled_images(
    const std::vector<std::shared_ptr<const std::vector<float>>>& images, const std::vector<View>& from,
    const std::vector<View>& to);
// τ at the coarse grid of the same world cube (any ratio s = N/size): a
// coarse pixel stands for s² fine pixels and a voxel for s³, so τ_c = s·τ_f
// at the same world point (K·r: K_c = s²·K_f).
TauField scaled_tau(const TauField& tau, const VolumeGeometry& fine, const VolumeGeometry& coarse);

// How many levels (1 = fine only, at most `most`) keep every size even at
// each halving and the coarsest volume at least `min_size` voxels on its
// shortest edge.
int possible_levels(const VolumeGeometry& g, const std::vector<View>& views, int most, int min_size = 32);

// coarse = the 2×2×2 means of fine; both whole volumes, coarse at coarser(fine's geometry).
void restrict_field(const Field& fine, Field& coarse);
// fine (any brick) = the trilinear field of `coarse` (the whole coarser
// volume of the same world cube, any ratio) at fine's voxel centres; with
// `add`, fine = max(0, fine + that field) (a correction on a start).
void prolong_field(const Field& coarse, Field& fine, bool add = false);
// fine = max(0, fine + the correction `coarse` prolonged side by side): each
// fine voxel takes the trilinear weights of only those coarse samples on its
// own side of a support (side ≠ 0: inside; each mask indexed as its field's
// storage), renormalised. The support's edge then lies where the fine grid
// puts it, not on the coarse grid's staircase: FISTA's emission ball at 64³,
// carried up to 512³ by plain trilinear weights, left steps of 8 voxels on
// the ball's rim (a frame-filling nebula's side views, docs/gallery.md
// "The support's edge carried up"). Test: multilevel_test
// Multilevel.ProlongedBySideKeepsEachSidesValues.
void prolong_by_side(const Field& coarse, const std::vector<std::uint8_t>& coarse_side, Field& fine,
                     const std::vector<std::uint8_t>& fine_side);

}  // namespace neb
