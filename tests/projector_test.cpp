// Proves that the projector computes the exact line integral of the trilinear
// field (CONTRACT §1–2) and that the back projector is its exact transpose:
// chord lengths through a constant volume, linear fields integrated exactly, a
// single voxel's footprint integrating to its tent's volume, random rays
// against an independent quadrature, adjoint dot products ⟨Ax, y⟩ = ⟨x, Aᵀy⟩
// on awkward geometries, and bricks whose projections sum to the whole.
#include <gtest/gtest.h>

#include <algorithm>
#include <barrier>
#include <cmath>
#include <random>
#include <thread>

#include "nebula3d/projectors/projection_operator.h"
#include "nebula3d/projectors/earth_columns.h"
#include "nebula3d/projectors/occupancy.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/symmetry/cameras.h"
#include "reference.h"
#include "test_views.h"

namespace neb {
namespace {

using test::make_view;
using test::random_view;

std::vector<float> project(const VolumeGeometry& g, const std::vector<float>& dense, const std::vector<View>& views) {
  Field x(g, Box3::whole(g));
  x.from_dense(dense.data());
  Projector a(g, Box3::whole(g), views);
  std::vector<float> out(std::size_t(a.range_size()));
  a.forward(x, out.data());
  return out;
}

TEST(Projector, ChordLengthsOfConstantVolume) {
  // For v ≡ 1 the field is 1 on the hull of the centres and ramps to 0 over
  // one voxel outside, so a ray crossing only the two z faces integrates to
  // the chord through a slab of thickness N_z·h: N_z·h/|d_z|.
  VolumeGeometry g{{20, 24, 28}, 0.5};
  std::vector<float> ones(std::size_t(g.voxel_count()), 1.0f);
  const std::vector<View> views = {
      make_view({0, 0, -1}, {0, 1, 0}, 8, 8, 1.0),                   // axis-aligned, through centres
      make_view({0, 0, 1}, {0, 1, 0}, 8, 8, 0.37, {0.11, 0.23, 0}),  // axis-aligned, off-centre
      make_view({0.1, 0.2, -1}, {0, 1, 0}, 6, 6, 0.5),               // oblique
      make_view({-0.15, 0.05, 1}, {1, 0, 0}, 6, 6, 0.5),
  };
  const auto img = project(g, ones, views);
  std::size_t p = 0;
  for (const View& v : views) {
    const double expected = g.size.z * g.voxel_size / std::abs(v.direction.z);
    for (int i = 0; i < v.pixel_count(); ++i, ++p) EXPECT_NEAR(img[p], expected, 2e-5 * expected) << "pixel " << i;
  }
  // Along x through a y,z-interior line: N_x·h.
  const auto ix = project(g, ones, {make_view({1, 0, 0}, {0, 1, 0}, 4, 4, 0.9)});
  for (float x : ix) EXPECT_NEAR(x, g.size.x * g.voxel_size, 1e-5 * g.size.x);
}

TEST(Projector, LinearFieldAlongAxesIsExact) {
  // A linear field v = a + b i + c j + e k, projected along -z through the
  // voxel columns: each tent integrates to 1 along the column, so a pixel over
  // column (i, j) gets h·Σ_k v_ijk = h·(N_z (a + b i + c j) + e N_z (N_z-1)/2).
  VolumeGeometry g{{9, 7, 11}, 1.5};
  std::vector<float> v(std::size_t(g.voxel_count()));
  const double a = 0.5, b = 0.25, c = -0.125, e = 0.375;
  for (int k = 0; k < g.size.z; ++k)
    for (int j = 0; j < g.size.y; ++j)
      for (int i = 0; i < g.size.x; ++i) v[(std::size_t(k) * g.size.y + j) * g.size.x + i] = float(a + b * i + c * j + e * k);
  const View view = make_view({0, 0, -1}, {0, 1, 0}, g.size.x, g.size.y, g.voxel_size);
  const auto img = project(g, v, {view});
  const int nz = g.size.z;
  for (int r = 0; r < view.height; ++r)
    for (int col = 0; col < view.width; ++col) {
      const int i = col, j = g.size.y - 1 - r;  // row 0 is the top (+y)
      const double expected = g.voxel_size * (nz * (a + b * i + c * j) + e * nz * (nz - 1) / 2.0);
      EXPECT_NEAR(img[std::size_t(r) * view.width + col], expected, 1e-5 * std::abs(expected) + 1e-6);
    }
}

TEST(Projector, RandomRaysMatchReferenceQuadrature) {
  // Oblique rays through a linear field and through random samples, against
  // composite Simpson on the tent-sum definition (error < 1e-7 here).
  std::mt19937 rng(7);
  VolumeGeometry g{{6, 5, 7}, 1.0};
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> lin(std::size_t(g.voxel_count())), rnd(lin.size());
  for (int k = 0; k < g.size.z; ++k)
    for (int j = 0; j < g.size.y; ++j)
      for (int i = 0; i < g.size.x; ++i) {
        const std::size_t q = (std::size_t(k) * g.size.y + j) * g.size.x + i;
        lin[q] = float(1 + 0.5 * i - 0.25 * j + 0.125 * k);
        rnd[q] = u(rng);
      }
  for (int trial = 0; trial < 6; ++trial) {
    const View view = random_view(rng, 5, 4, 0.8);
    for (const auto* vol : {&lin, &rnd}) {
      const auto img = project(g, *vol, {view});
      for (int r = 0; r < view.height; ++r)
        for (int c = 0; c < view.width; ++c) {
          const double ref = test::line_integral(g, *vol, view.ray_origin(c, r), view.direction);
          EXPECT_NEAR(img[std::size_t(r) * view.width + c], ref, 2e-5 * (1 + std::abs(ref)));
        }
    }
  }
}

TEST(Projector, SingleVoxelFootprintIntegratesToTentVolume) {
  // Σ_pixels image·s² is the integral of the footprint, which is ∫ tent dV =
  // h³. Exact for axis-aligned views with s = h/m; a fine Riemann sum otherwise.
  VolumeGeometry g{{5, 5, 5}, 2.0};
  std::vector<float> v(std::size_t(g.voxel_count()), 0.0f);
  v[(std::size_t(2) * 5 + 2) * 5 + 2] = 1.0f;
  const double h3 = 8.0;
  for (double s : {2.0, 1.0, 0.5}) {
    const View view = make_view({0, 0, -1}, {0, 1, 0}, int(12 / s) + 1, int(12 / s) + 1, s);
    const auto img = project(g, v, {view});
    double sum = 0;
    for (float x : img) sum += x;
    EXPECT_NEAR(sum * s * s, h3, 1e-5 * h3) << "s = " << s;
  }
  const View oblique = make_view({1, 2, -2}, {0, 1, 0}, 121, 121, 0.1);
  const auto img = project(g, v, {oblique});
  double sum = 0;
  for (float x : img) sum += x;
  EXPECT_NEAR(sum * 0.01, h3, 2e-3 * h3);
}

double dot_double(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += double(a[i]) * b[i];
  return s;
}

// ⟨Ax, y⟩ = ⟨x, Aᵀy⟩ for random x and y over the whole volume, accumulated
// in double: relative mismatch < 1e-5.
void expect_adjoint(const Projector& a, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0, 1);
  const VolumeGeometry& g = a.geometry();
  std::vector<float> xd(std::size_t(g.voxel_count())), y(std::size_t(a.range_size()));
  for (float& q : xd) q = u(rng);
  for (float& q : y) q = u(rng);
  Field x(g, Box3::whole(g)), aty(g, Box3::whole(g));
  x.from_dense(xd.data());
  std::vector<float> ax(y.size());
  a.forward(x, ax.data());
  a.backward(y.data(), aty);
  const double lhs = dot_double(ax, y), rhs = dot_double(xd, aty.to_dense());
  EXPECT_LT(std::abs(lhs - rhs) / std::abs(lhs), 1e-5) << lhs << " vs " << rhs;
}

TEST(Projector, AdjointDotProduct) {
  // ⟨Ax, y⟩ = ⟨x, Aᵀy⟩ for random x, y over random, axis-parallel and 45°
  // views, a non-cubic volume and pixel sizes ≠ h.
  std::mt19937 rng(11);
  VolumeGeometry g{{13, 17, 11}, 0.8};
  std::vector<View> views;
  for (int i = 0; i < 5; ++i) views.push_back(random_view(rng, 19, 15, 0.7 + 0.2 * i));
  views.push_back(make_view({0, 0, -1}, {0, 1, 0}, 16, 18, 0.8));
  views.push_back(make_view({1, 0, 0}, {0, 0, 1}, 20, 14, 1.3));
  views.push_back(make_view({0, -1, 0}, {1, 0, 0}, 15, 15, 0.5));
  views.push_back(make_view({1, 0, -1}, {0, 1, 0}, 21, 17, 0.9));
  views.push_back(make_view({1, 1, 0}, {0, 0, 1}, 21, 17, 1.1, {0.3, -0.2, 0.1}));
  views.push_back(make_view({1, 1, 1}, {1, -1, 0}, 21, 17, 0.75));
  Projector a(g, Box3::whole(g), views);
  for (int trial = 0; trial < 3; ++trial) expect_adjoint(a, rng);
}

TEST(Projector, BricksSumToWhole) {
  // Splitting the volume into bricks, each projected alone, and summing the
  // partial images gives the whole projection; the bricks' back projections
  // are the whole back projection's pieces.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0, 1);
  VolumeGeometry g{{12, 10, 15}, 1.0};
  std::vector<View> views;
  for (int i = 0; i < 4; ++i) views.push_back(random_view(rng, 18, 18, 1.0));
  views.push_back(make_view({0, 0, -1}, {0, 1, 0}, 12, 10, 1.0));
  std::vector<float> dense(std::size_t(g.voxel_count()));
  for (float& q : dense) q = u(rng);
  const auto whole = project(g, dense, views);
  Projector full(g, Box3::whole(g), views);
  std::vector<float> y(whole.size());
  for (float& q : y) q = u(rng);
  Field back(g, Box3::whole(g));
  full.backward(y.data(), back);

  const int cuts[] = {0, 4, 9, 15};  // uneven bricks along z, and one split in x
  std::vector<float> sum(whole.size(), 0.0f);
  for (int b = 0; b < 3; ++b)
    for (int xs = 0; xs < 2; ++xs) {
      Box3 box{{xs ? 5 : 0, 0, cuts[b]}, {xs ? 12 : 5, 10, cuts[b + 1]}};
      Field part(g, box);
      for (int k = box.lo.z; k < box.hi.z; ++k)
        for (int j = box.lo.y; j < box.hi.y; ++j)
          for (int i = box.lo.x; i < box.hi.x; ++i) part.at(i, j, k) = dense[(std::size_t(k) * 10 + j) * 12 + i];
      Projector a(g, box, views);
      std::vector<float> img(whole.size());
      a.forward(part, img.data());
      for (std::size_t i = 0; i < img.size(); ++i) sum[i] += img[i];
      Field pb(g, box);
      a.backward(y.data(), pb);
      for (int k = box.lo.z; k < box.hi.z; ++k)
        for (int j = box.lo.y; j < box.hi.y; ++j)
          for (int i = box.lo.x; i < box.hi.x; ++i)
            EXPECT_NEAR(pb.at(i, j, k), back.at(i, j, k), 1e-5 * (1 + std::abs(back.at(i, j, k))));
    }
  for (std::size_t i = 0; i < sum.size(); ++i) EXPECT_NEAR(sum[i], whole[i], 1e-5 * (1 + std::abs(whole[i])));
}

// Projector's pixels and back projection against the one-ray walk
// (project_pixel, backproject_pixel) over a brick filled with random values.
void expect_matches_single_rays(const VolumeGeometry& g, const Box3& box, const std::vector<View>& views,
                                std::mt19937& rng) {
  std::uniform_real_distribution<float> u(0, 1);
  Field x(g, box);
  for (int k = box.lo.z; k < box.hi.z; ++k)
    for (int j = box.lo.y; j < box.hi.y; ++j)
      for (int i = box.lo.x; i < box.hi.x; ++i) x.at(i, j, k) = u(rng);
  Projector a(g, box, views);
  std::vector<float> lanes(a.range_size()), y(a.range_size());
  for (float& q : y) q = u(rng) < 0.2f ? 0.0f : u(rng);  // some zero pixels, which the CPU skips
  a.forward(x, lanes.data());
  Field back(g, box), one(g, box);
  a.backward(y.data(), back);
  const RayGrid grid = ray_grid(x);
  for (int k = 0; k < int(views.size()); ++k) {
    const ViewRays& r = a.view_rays()[k];
    for (int row = 0; row < r.height; ++row)
      for (int c = 0; c < r.width; ++c) {
        const std::int64_t p = a.image_offset(k) + std::int64_t(row) * r.width + c;
        EXPECT_NEAR(lanes[p], project_pixel(grid, x.data(), r, c, row), 1e-5f * (1 + std::abs(lanes[p])))
            << "view " << k << " pixel " << c << "," << row;
        if (y[p] != 0.0f) backproject_pixel(grid, one.data(), r, c, row, y[p]);
      }
  }
  one.zero_halo();
  for (int k = box.lo.z; k < box.hi.z; ++k)
    for (int j = box.lo.y; j < box.hi.y; ++j)
      for (int i = box.lo.x; i < box.hi.x; ++i)
        EXPECT_NEAR(back.at(i, j, k), one.at(i, j, k), 1e-5f * (1 + std::abs(one.at(i, j, k))))
            << "voxel " << i << "," << j << "," << k;
}

TEST(Projector, OneLaneAndEightLanesAgree) {
  // The CPU projector walks 16 or 8 rays per step (ray_walk.h with L =
  // CpuLanes); the GPU walks one per thread (L = float). Both must give the
  // same pixels and the same back projection: rows whose width is no multiple
  // of 8 or 16 (spare lanes), rays along axes and diagonals, rays that miss, a
  // sub-brick.
  std::mt19937 rng(11);
  VolumeGeometry g{{11, 9, 13}, 1.0};
  std::vector<View> views;
  for (int i = 0; i < 5; ++i) views.push_back(random_view(rng, 21, 13, 0.8));
  views.push_back(make_view({0, 0, -1}, {0, 1, 0}, 13, 11, 1.0));
  views.push_back(make_view({1, 0, 0}, {0, 1, 0}, 17, 9, 1.0));
  views.push_back(make_view({1, 1, 1}, {0, 1, 0}, 19, 19, 0.7));
  views.push_back(make_view({1, -1, 0}, {0, 0, 1}, 30, 7, 1.3, {0.5, 0.25, 0}));
  expect_matches_single_rays(g, {{2, 0, 3}, {11, 7, 13}}, views, rng);
}

TEST(Projector, TranslatedRaysShareOneWalk) {
  // Views whose rows (or columns) are whole-cell translates along a grid axis
  // take the shared-walk path (ray_families.h): levels along x (contiguous),
  // y and z; steps of ±1 and 2 cells; rows and columns; fractions along the
  // axis ≠ ½; images that overhang the volume; level counts and image sizes
  // that are no multiple of 8; a sub-brick. Pixels and back projection must
  // equal the one-ray walk's, and the adjoint identity must hold.
  std::mt19937 rng(23);
  const VolumeGeometry g{{13, 10, 9}, 1.0};
  const double c = std::cos(0.6), s = std::sin(0.6);
  std::vector<View> views = {
      make_view({c, 0, -s}, {0, 1, 0}, 19, 14, 1.0, {0.2, 0.3, 0}),  // levels along y, rows
      make_view({-s, 0, -c}, {0, -1, 0}, 11, 7, 2.0, {0, 0.45, 0}),  // y, step +2
      make_view({0, c, s}, {1, 0, 0}, 12, 17, 1.0, {0.35, 0, 0}),    // x, rows
      make_view({c, s, 0}, {0, 0, -1}, 23, 12, 1.0, {0, 0, 0.1}),    // z, rows
      make_view({0, -1, -1}, {0, 1, -1}, 18, 13, 1.0, {0.25, 0, 0}),  // right = +x: columns share
      make_view({0, 0, -1}, {0, 1, 0}, 15, 12, 1.0),                  // Earth view: x preferred
  };
  const int axis[] = {1, 1, 0, 2, 0, 0};
  Projector plan(g, Box3::whole(g), views);
  for (int k = 0; k < int(views.size()); ++k) {
    EXPECT_TRUE(plan.family_plan(k).shared) << "view " << k;
    EXPECT_EQ(plan.family_plan(k).axis, axis[k]) << "view " << k;
  }
  EXPECT_TRUE(plan.family_plan(0).columns);   // a family is an image column
  EXPECT_FALSE(plan.family_plan(4).columns);  // ... or a row
  EXPECT_FALSE(plan.family_plan(5).columns);
  expect_matches_single_rays(g, Box3::whole(g), views, rng);
  expect_matches_single_rays(g, {{3, 1, 2}, {11, 10, 7}}, views, rng);

  expect_adjoint(plan, rng);
}

TEST(Projector, RandomTranslatedRaysShareOneWalk) {
  // Random views with up along ±x, ±y or ±z, pixels of 1–3 voxels, the ray
  // at a random angle in the plane ⟂ up (or along an axis, or at 45°, so that
  // rays run through cell edges and corners), random offsets and image sizes,
  // random sub-bricks of random volumes: the shared walk must equal the
  // one-ray walk (a 5000-trial run of this found no mismatch beyond 1e-5).
  std::mt19937 rng(99);
  std::uniform_int_distribution<int> size(3, 20), axis(0, 2), step(1, 3), sign(0, 1), pixels(1, 40);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI), offset(-3, 3);
  for (int trial = 0; trial < 200 && !::testing::Test::HasFailure(); ++trial) {
    const VolumeGeometry g{{size(rng), size(rng), size(rng)}, 1.0};
    const int a = axis(rng), p = (a + 1) % 3, q = (a + 2) % 3;
    double t = angle(rng);
    if (trial % 7 == 0) t = M_PI / 2 * (trial % 4);
    if (trial % 11 == 0) t = M_PI / 4;
    double up[3] = {0, 0, 0}, d[3] = {0, 0, 0};
    up[a] = sign(rng) ? 1 : -1;
    d[p] = std::cos(t);
    d[q] = std::sin(t);
    const Vec3 o = trial % 5 == 0 ? Vec3{} : Vec3{offset(rng), offset(rng), offset(rng)};
    const std::vector<View> views = {
        make_view({d[0], d[1], d[2]}, {up[0], up[1], up[2]}, pixels(rng), pixels(rng), step(rng), o)};
    Box3 box = Box3::whole(g);
    if (trial % 3 == 0)
      for (int k = 0; k < 3; ++k) {
        box.lo[k] = sign(rng) ? 0 : g.size[k] / 3;
        box.hi[k] = std::max(box.lo[k] + 1, g.size[k] - (sign(rng) ? 0 : g.size[k] / 4));
      }
    ASSERT_TRUE(Projector(g, box, views).family_plan(0).shared) << "trial " << trial;
    expect_matches_single_rays(g, box, views, rng);
    if (::testing::Test::HasFailure()) ADD_FAILURE() << "trial " << trial;
  }
}

TEST(Projector, UnjitteredAxialViewsShareWalks) {
  // Axial cameras about an axis along the image's up (θ = 0) or right
  // (θ = 90°, where cos 90° leaves 6e-17 in the vectors) share walks when not
  // jittered; with jitter only the Earth view among them does.
  for (double theta : {0.0, 90.0, -90.0})
    for (double jitter : {0.0, 4.0}) {
      CameraSetup c;
      c.axis_angle_deg = theta;
      c.jitter = jitter;
      c.views = 16;
      c.width = c.height = 24;
      const VolumeGeometry g{{24, 24, 24}, 1.0};
      const Projector a(g, Box3::whole(g), make_symmetry_views(c));
      int shared = 0;
      for (int k = 0; k < int(a.views().size()); ++k) shared += a.family_plan(k).shared;
      if (jitter == 0)
        EXPECT_EQ(shared, int(a.views().size())) << "θ = " << theta;
      else
        EXPECT_LE(shared, 1) << "θ = " << theta;
    }
}

TEST(Projector, SparseVolumesSkipEmptySpaceExactly) {
  // The CPU forward walks only the span of occupied 8³ blocks (occupancy.h).
  // On volumes that are mostly empty — blobs, single voxels on block corners
  // and faces, nothing at all, a brick — it must give what the full walk gives
  // (up to the rounding of walks that start at another t: 2e-5; a missed cell
  // would be off by 1e-2 or more).
  std::mt19937 rng(13);
  std::uniform_real_distribution<float> u(0, 1);
  VolumeGeometry g{{40, 33, 27}, 1.0};
  std::vector<View> views;
  for (int i = 0; i < 6; ++i) views.push_back(random_view(rng, 45, 41, 0.9));
  views.push_back(make_view({0, 0, -1}, {0, 1, 0}, 40, 33, 1.0));
  views.push_back(make_view({1, 1, 0}, {0, 0, 1}, 57, 27, 0.7));
  views.push_back(make_view({1, 1, 1}, {0, 1, 0}, 50, 50, 0.8));
  std::vector<Box3> boxes = {Box3::whole(g), Box3{{3, 0, 5}, {37, 30, 27}}};
  for (int scene = 0; scene < 4; ++scene)
    for (const Box3& box : boxes) {
      Field x(g, box);
      auto put = [&](int i, int j, int k, float v) {
        if (i >= box.lo.x && i < box.hi.x && j >= box.lo.y && j < box.hi.y && k >= box.lo.z && k < box.hi.z)
          x.at(i, j, k) = v;
      };
      if (scene == 0) {  // two blobs
        for (int k = 0; k < g.size.z; ++k)
          for (int j = 0; j < g.size.y; ++j)
            for (int i = 0; i < g.size.x; ++i) {
              const double r1 = std::hypot(i - 10.0, j - 12.0, k - 9.0), r2 = std::hypot(i - 30.0, j - 25.0, k - 20.0);
              if (r1 < 4 || r2 < 3) put(i, j, k, u(rng));
            }
      } else if (scene == 1) {  // single voxels on block corners, edges and faces
        put(7, 8, 15, 1.0f);
        put(16, 16, 16, 0.5f);
        put(31, 0, 23, 2.0f);
        put(39, 32, 26, 1.5f);
      } else if (scene == 2) {  // a thin plane of voxels
        for (int j = 0; j < g.size.y; ++j)
          for (int i = 0; i < g.size.x; ++i) put(i, j, 8, u(rng));
      }  // scene 3: empty
      const RayGrid grid = ray_grid(x);
      if (scene < 3) {
        EXPECT_FALSE(Occupancy(x, grid).all_occupied());
      }
      Projector a(g, box, views);
      std::vector<float> img(a.range_size());
      a.forward(x, img.data());
      for (int k = 0; k < int(views.size()); ++k) {
        const ViewRays& r = a.view_rays()[k];
        for (int row = 0; row < r.height; ++row)
          for (int c = 0; c < r.width; ++c) {
            const float want = project_pixel(grid, x.data(), r, c, row);
            const float got = img[a.image_offset(k) + std::int64_t(row) * r.width + c];
            ASSERT_NEAR(got, want, 2e-5f * (1 + std::abs(want))) << "scene " << scene << " view " << k << " pixel " << c << ","
                                                                  << row;
          }
      }
    }
}

}  // namespace
}  // namespace neb

namespace neb {
namespace {

// The grid-aligned Earth view as column sums (projectors/earth_columns.h):
// equal to the exact projector's line integrals pixel by pixel, on every
// brick, its adjoint the transpose, and B W Bᵀ its normal diagonal.
TEST(EarthColumns, EqualTheProjectorOnBricksAndAreItsTranspose) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<float> u(0, 1);
  const VolumeGeometry g{{13, 11, 9}, 0.7};
  const View earth = earth_view(13, 11, 0.7);
  ASSERT_TRUE(is_grid_earth_view(g, earth));
  View shifted = earth;
  shifted.offset = {0.1, 0, 0};
  EXPECT_FALSE(is_grid_earth_view(g, shifted));
  EXPECT_FALSE(is_grid_earth_view(g, earth_view(13, 11, 1.4)));
  std::vector<float> dense(std::size_t(g.voxel_count())), y(13 * 11);
  for (float& q : dense) q = u(rng);
  for (float& q : y) q = u(rng);
  const std::vector<float> want = project(g, dense, {earth});
  for (const Box3& box : {Box3::whole(g), Box3{{0, 0, 2}, {13, 11, 6}}, Box3{{3, 1, 0}, {10, 11, 9}}}) {
    Field x(g, box);
    for (int k = box.lo.z; k < box.hi.z; ++k)
      for (int j = box.lo.y; j < box.hi.y; ++j)
        for (int i = box.lo.x; i < box.hi.x; ++i) x.at(i, j, k) = dense[(std::size_t(k) * 11 + j) * 13 + i];
    EarthColumnOperator b(g, box);
    Projector p(g, box, {earth});
    std::vector<float> got(y.size()), ref(y.size());
    b.apply(x, got.data());
    p.forward(x, ref.data());
    for (std::size_t i = 0; i < got.size(); ++i) EXPECT_NEAR(got[i], ref[i], 1e-5 * (1 + ref[i]));
    Field bt = b.make_domain(), pt = b.make_domain();
    b.adjoint(y.data(), bt);
    p.backward(y.data(), pt);
    for (std::size_t i = 0; i < bt.storage_size(); ++i) EXPECT_NEAR(bt.data()[i], pt.data()[i], 1e-5);
    // B W Bᵀ is diagonal: (B W Bᵀ e_p)_p = B(w · Bᵀ e_p)_p.
    std::vector<float> d(y.size());
    ASSERT_TRUE(b.normal_diagonal(x, d.data()));
    for (int pix : {0, 17, 140}) {
      std::vector<float> e(y.size(), 0.0f), col(y.size());
      e[std::size_t(pix)] = 1;
      Field t = b.make_domain();
      b.adjoint(e.data(), t);
      for (std::size_t i = 0; i < t.storage_size(); ++i) t.data()[i] *= x.data()[i];
      b.apply(t, col.data());
      for (std::size_t q = 0; q < col.size(); ++q) EXPECT_NEAR(col[q], q == std::size_t(pix) ? d[q] : 0.0f, 1e-5);
    }
  }
  ProjectionOperator general(Projector(g, Box3::whole(g), {earth}));
  Field w(g, Box3::whole(g));
  std::vector<float> d(y.size(), -1.0f);
  EXPECT_FALSE(general.normal_diagonal(w, d.data()));
  EXPECT_EQ(d[0], -1.0f);
}

// The exact projection onto {B x' = B x + r, x' ≥ 0} in the metric of
// diag(w)⁻¹: each column meets its new sum (or empties where that sum is
// not positive), and x' = max(x + λw, 0) with one λ per column (the KKT
// conditions of the projection). Only where the brick holds whole columns.
TEST(EarthColumns, ProjectOntoTheirSumsAndNonNegativeExactly) {
  std::mt19937 rng(29);
  std::uniform_real_distribution<float> u(0, 1);
  const VolumeGeometry g{{13, 11, 9}, 0.7};
  const float share[] = {-1.5f, -0.97f, -0.9f, -0.5f, -0.1f, 0.0f, 0.3f};
  for (const Box3& box : {Box3::whole(g), Box3{{3, 1, 0}, {10, 11, 9}}, Box3{{0, 0, 2}, {13, 11, 6}}}) {
    Field x(g, box), w(g, box);
    for (int k = box.lo.z; k < box.hi.z; ++k)
      for (int j = box.lo.y; j < box.hi.y; ++j)
        for (int i = box.lo.x; i < box.hi.x; ++i) {
          // Some voxels empty, as a photograph's volume has them.
          x.at(i, j, k) = u(rng) < 0.3f ? 0.0f : u(rng);
          w.at(i, j, k) = 0.05f + u(rng);
        }
    EarthColumnOperator b(g, box);
    std::vector<float> before(std::size_t(b.range_size())), r(before.size()), after(before.size());
    b.apply(x, before.data());
    for (std::size_t p = 0; p < r.size(); ++p) r[p] = share[p % 7] * before[p];
    const Field x0 = x;
    const bool whole = box.lo.z == 0 && box.hi.z == g.size.z;
    ASSERT_EQ(b.project_nonnegative(w, r.data(), x, nullptr), whole);
    if (!whole) {
      for (std::size_t q = 0; q < x.storage_size(); ++q) ASSERT_EQ(x.data()[q], x0.data()[q]);
      continue;
    }
    b.apply(x, after.data());
    for (int j = box.lo.y; j < box.hi.y; ++j)
      for (int i = box.lo.x; i < box.hi.x; ++i) {
        const std::size_t p = std::size_t(g.size.y - 1 - j) * g.size.x + i;
        const double want = std::max(0.0, double(before[p]) + r[p]);
        EXPECT_NEAR(after[p], want, 1e-5 * (1 + before[p])) << i << "," << j;
        // One λ per column: from a voxel that stays positive, checked on all.
        double lambda = 0;
        bool found = false;
        for (int k = 0; k < g.size.z && !found; ++k)
          if (x.at(i, j, k) > 0 && x0.at(i, j, k) > 0) {
            lambda = (double(x.at(i, j, k)) - x0.at(i, j, k)) / w.at(i, j, k);
            found = true;
          }
        if (!found) continue;
        for (int k = 0; k < g.size.z; ++k) {
          ASSERT_GE(x.at(i, j, k), 0.0f);
          const double free = x0.at(i, j, k) + lambda * w.at(i, j, k);
          EXPECT_NEAR(x.at(i, j, k), std::max(0.0, free), 1e-5) << i << "," << j << "," << k;
        }
      }
  }
}

// P threads as P processes (what MPI's Allreduce does for
// DistributedOperator), each with its own rank's view of the sums.
class ThreadRanks {
 public:
  explicit ThreadRanks(int p) : sync_(p), parts_(std::size_t(p)), locals_(std::size_t(p)) {}
  class Rank : public AcrossProcesses {
   public:
    Rank(ThreadRanks& all, int me) : all_(all), me_(me) {}
    void sum(double* values, std::int64_t n) const override {
      all_.parts_[std::size_t(me_)] = values;
      all_.sync_.arrive_and_wait();
      if (me_ == 0) {
        all_.total_.assign(std::size_t(n), 0.0);
        for (const double* part : all_.parts_)
          for (std::int64_t i = 0; i < n; ++i) all_.total_[std::size_t(i)] += part[i];
      }
      all_.sync_.arrive_and_wait();
      std::copy(all_.total_.begin(), all_.total_.end(), values);
      all_.sync_.arrive_and_wait();
    }
    double max(double local) const override {
      all_.locals_[std::size_t(me_)] = local;
      all_.sync_.arrive_and_wait();
      const double top = *std::max_element(all_.locals_.begin(), all_.locals_.end());
      all_.sync_.arrive_and_wait();
      return top;
    }

   private:
    ThreadRanks& all_;
    int me_;
  };

 private:
  std::barrier<> sync_;
  std::vector<double*> parts_;
  std::vector<double> locals_, total_;
};

// Over slabs of z-planes, each holding part of every column, with the
// slabs' partial sums added up (`across`), the projection is the one of the
// whole columns; a brick that does not span the image plane answers false.
TEST(EarthColumns, ProjectAcrossSlabsAsOverWholeColumns) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<float> u(0, 1);
  const VolumeGeometry g{{13, 11, 10}, 0.7};
  const Box3 whole = Box3::whole(g);
  Field x(g, whole), w(g, whole);
  for (int k = 0; k < g.size.z; ++k)
    for (int j = 0; j < g.size.y; ++j)
      for (int i = 0; i < g.size.x; ++i) {
        x.at(i, j, k) = u(rng) < 0.3f ? 0.0f : u(rng);
        w.at(i, j, k) = 0.05f + u(rng);
      }
  const EarthColumnOperator b(g, whole);
  std::vector<float> r(std::size_t(b.range_size()));
  b.apply(x, r.data());
  const float share[] = {-1.5f, -0.97f, -0.9f, -0.5f, -0.1f, 0.0f, 0.3f};
  for (std::size_t p = 0; p < r.size(); ++p) r[p] *= share[p % 7];
  Field ref = x;
  ASSERT_TRUE(b.project_nonnegative(w, r.data(), ref, nullptr));
  // Three slabs of unequal depth (one a single plane).
  const int cuts[] = {0, 3, 4, 10};
  ThreadRanks ranks(3);
  std::vector<Field> xs, ws;
  for (int p = 0; p < 3; ++p) {
    const Box3 slab{{0, 0, cuts[p]}, {g.size.x, g.size.y, cuts[p + 1]}};
    xs.emplace_back(g, slab);
    ws.emplace_back(g, slab);
    for (int k = slab.lo.z; k < slab.hi.z; ++k)
      for (int j = 0; j < g.size.y; ++j)
        for (int i = 0; i < g.size.x; ++i) {
          xs.back().at(i, j, k) = x.at(i, j, k);
          ws.back().at(i, j, k) = w.at(i, j, k);
        }
  }
  std::vector<int> answered(3, -1);
  std::vector<std::thread> threads;
  for (int p = 0; p < 3; ++p)
    threads.emplace_back([&, p] {
      const ThreadRanks::Rank rank(ranks, p);
      const EarthColumnOperator slab(g, xs[std::size_t(p)].box());
      answered[std::size_t(p)] = slab.project_nonnegative(ws[std::size_t(p)], r.data(), xs[std::size_t(p)], &rank);
    });
  for (std::thread& t : threads) t.join();
  for (int p = 0; p < 3; ++p) {
    ASSERT_EQ(answered[std::size_t(p)], 1);
    const Box3 slab = xs[std::size_t(p)].box();
    for (int k = slab.lo.z; k < slab.hi.z; ++k)
      for (int j = 0; j < g.size.y; ++j)
        for (int i = 0; i < g.size.x; ++i)
          ASSERT_NEAR(xs[std::size_t(p)].at(i, j, k), ref.at(i, j, k), 1e-5 * (1 + ref.at(i, j, k)))
              << i << "," << j << "," << k;
  }
  // Not the whole image plane: every process would reduce other columns.
  const Box3 part{{2, 0, 0}, {g.size.x, g.size.y, g.size.z}};
  Field xp(g, part), wp(g, part);
  ThreadRanks one(1);
  const ThreadRanks::Rank alone(one, 0);
  EXPECT_FALSE(EarthColumnOperator(g, part).project_nonnegative(wp, r.data(), xp, &alone));
}

}  // namespace
}  // namespace neb
