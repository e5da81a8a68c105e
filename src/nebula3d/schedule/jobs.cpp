#include "nebula3d/schedule/jobs.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <sstream>
#include <type_traits>

#include <fmt/core.h>

#include "nebula3d/core/error.h"
#include "nebula3d/core/memory.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/schedule/multilevel.h"
#include "nebula3d/photo/stars.h"
#include "nebula3d/symmetry/abel.h"

namespace neb {

namespace {

// Rank 0's image to every rank (the input is read once).
void broadcast_image(Image& img, const Comm& comm) {
  int dims[3] = {img.width, img.height, img.channels};
  comm.broadcast(dims, sizeof dims);
  if (comm.rank() != 0) img = Image(dims[0], dims[1], dims[2]);
  comm.broadcast(img.data.data(), img.data.size() * sizeof(float));
}


// Refills the masked pixels of `img` (input coordinates) from the symmetry:
// each takes the value at its mirror image across the axis through the
// centre (axial) or through the centre (spherical), when that pixel is
// valid; the others keep their fill from the surroundings. The symmetric
// inversion then starts from what the symmetry says is there.
void fill_from_symmetry(Image& img, const std::vector<std::uint8_t>& mask, const PreparedImage& pr, bool axial) {
  const double t = pr.axis_angle * M_PI / 180.0;
  const double ax = -std::sin(t), ay = -std::cos(t);  // the axis in (column, row), rows downward
  for (int r = 0; r < img.height; ++r)
    for (int c = 0; c < img.width; ++c) {
      if (!mask[std::size_t(r) * img.width + c]) continue;
      const double dx = c - pr.centre_x, dy = r - pr.centre_y;
      const double along = dx * ax + dy * ay;
      const double mx = axial ? pr.centre_x + 2 * along * ax - dx : pr.centre_x - dx;
      const double my = axial ? pr.centre_y + 2 * along * ay - dy : pr.centre_y - dy;
      const int mc = int(std::lround(mx)), mr = int(std::lround(my));
      if (mc < 0 || mr < 0 || mc >= img.width || mr >= img.height || mask[std::size_t(mr) * img.width + mc]) continue;
      for (int ch = 0; ch < img.channels; ++ch) img.at(c, r, ch) = img.at(mc, mr, ch);
    }
}

}  // namespace

namespace {

// Rank 0's part: the photograph read (or given), its masked pixels filled,
// prepared (photo/prepare.h), N stepped down to what memory holds, and
// the masked pixels refilled from the symmetry.
void prepare_on_root(const PhotoSetup& s, bool axial, bool talk, PhotoJob& out) {
  PrepareOptions p = s.prepare;
  p.axial = axial;
  Image photo = s.pixels ? *s.pixels : read_image(s.image, {s.linear});
  if (p.crop == CropMode::box && !s.crop_box.empty()) p.box = parse_crop_box(s.crop_box, photo.width, photo.height);
  // Masked pixels are filled from their surroundings for the preparation
  // (background, stars, region, axis), from the symmetry for the start,
  // and get zero weight in the data term and the constraint.
  for (const MaskDisc& d : s.mask)
    require(disc_holds_a_pixel(d, photo.width, photo.height),
            fmt::format("--mask {},{},{} holds no pixel of the {} × {} image (X is the column, Y the row from the top)",
                        d.x, d.y, d.radius, photo.width, photo.height));
  const std::vector<std::uint8_t> mask = masked_pixels(photo, s.saturation, s.mask);
  out.masked_pixels = std::count(mask.begin(), mask.end(), std::uint8_t(1));
  require(out.masked_pixels < std::int64_t(mask.size()),
          (s.pixels ? std::string("the image") : "'" + s.image + "'") + " has no valid pixel");
  if (out.masked_pixels) {
    if (talk)
      std::fprintf(stderr, "masked: %lld pixels (NaN, inf, BLANK%s) get no weight\n",
                   static_cast<long long>(out.masked_pixels),
                   s.saturation > 0 && !s.mask.empty() ? ", saturated or in --mask"
                   : s.saturation > 0                  ? " or saturated"
                   : !s.mask.empty()                   ? " or in --mask"
                                                       : "");
    inpaint(photo, mask);
  }
  out.prepared = prepare_photograph(photo, p);
  PreparedImage& pr = out.prepared;
  if (p.size == 0 && s.memory_at) {
    // --size auto: step down while the run would not fit in memory.
    const int wanted = pr.image.width, channels = s.luma ? 1 : pr.image.channels;
    const std::uint64_t have = available_memory_bytes();
    int n = wanted;
    while (n > 16 && s.memory_at(n, channels) >= have) n -= 16;
    if (n != wanted) {
      if (talk)
        std::fprintf(stderr, "size auto: %d³ would need about %.0f MiB but %.0f MiB are available; using %d³\n",
                     wanted, s.memory_at(wanted, channels) / 1048576.0, have / 1048576.0, n);
      pr.nebula_radius *= double(n) / wanted;
      pr.image = resample_box(pr.cleaned, pr.input_box, n);
    }
  }
  if (out.masked_pixels) {
    fill_from_symmetry(pr.cleaned, mask, pr, axial);
    pr.image = resample_box(pr.cleaned, pr.input_box, pr.image.width);
    // The valid share of each prepared pixel. A box that reaches past the
    // photograph's edge holds zeros there, which are known (the sky beyond
    // the frame is taken as empty, as without masks), so the share is one
    // less the masked share: resampling the valid pixels themselves had
    // left the padding unweighted, and novel views' rings showed there in
    // the Earth view (Cli.MaskedDiscsGetNoWeight).
    Image masked(photo.width, photo.height, 1);
    for (std::size_t i = 0; i < mask.size(); ++i) masked.data[i] = mask[i] ? 1.0f : 0.0f;
    pr.valid = resample_box(masked, pr.input_box, pr.image.width);
    for (float& v : pr.valid.data) v = 1.0f - v;
  }
  if (s.luma) pr.image = luminance(pr.image);
  // A kept central star is held apart from the tomography (geometry/view.h
  // PointSource): its light, the prepared image less the same with the
  // star's footprint filled, leaves the image and comes back as a ball.
  if (!pr.kept_stars.empty()) {
    Image bare = pr.cleaned;
    inpaint(bare, pr.kept_star_mask, true);
    Image nebula = resample_box(bare, pr.input_box, pr.image.width);
    if (s.luma) nebula = luminance(nebula);
    pr.kept_light = pr.image;
    for (std::size_t i = 0; i < pr.image.data.size(); ++i) {
      pr.kept_light.data[i] = std::max(0.0f, pr.image.data[i] - nebula.data[i]);
      pr.image.data[i] -= pr.kept_light.data[i];
    }
  }
}

// The kept stars' balls, from the prepared image's kept light (every rank
// makes the same from the shared preparation). Each star takes the kept light nearer to it
// than to any other kept star, all of it (a saturated star's footprint holds
// its halo and spikes' roots, which a fixed radius missed: Jones–Emberson 1's
// Earth error rose by 0.005), about its light-weighted centroid there.
std::vector<PointSource> kept_star_balls(const PreparedImage& pr, const View& earth, const VolumeGeometry& g) {
  std::vector<PointSource> out;
  if (!pr.kept_light.data.empty()) {
    const Image& light = pr.kept_light;
    const int n = light.width;
    const double scale = double(n) / pr.input_box.width();
    std::vector<std::pair<double, double>> at;  // in the image's pixels
    for (const auto& k : pr.kept_stars)
      at.emplace_back((k.x + 0.5 - pr.input_box.x0) * scale - 0.5, (k.y + 0.5 - pr.input_box.y0) * scale - 0.5);
    std::vector<int> owner(std::size_t(n) * n, -1);
    for (int r = 0; r < n; ++r)
      for (int c = 0; c < n; ++c) {
        double best = 1e300;
        for (std::size_t k = 0; k < at.size(); ++k) {
          const double d2 = (c - at[k].first) * (c - at[k].first) + (r - at[k].second) * (r - at[k].second);
          if (d2 < best) {
            best = d2;
            owner[std::size_t(r) * n + c] = int(k);
          }
        }
      }
    for (std::size_t q = 0; q < at.size(); ++q) {
      Image own = light;
      double s = 0, su = 0, sv = 0;
      for (int r = 0; r < n; ++r)
        for (int c = 0; c < n; ++c) {
          double lum = 0;
          for (int ch = 0; ch < light.channels; ++ch) {
            if (owner[std::size_t(r) * n + c] != int(q)) own.at(c, r, ch) = 0;
            lum += own.at(c, r, ch);
          }
          s += lum;
          su += lum * c;
          sv += lum * r;
        }
      if (!(s > 0)) continue;
      const double u = su / s, v = sv / s;
      double reach = 1;
      for (int r = 0; r < n; ++r)
        for (int c = 0; c < n; ++c)
          for (int ch = 0; ch < light.channels; ++ch)
            if (own.at(c, r, ch) > 0) reach = std::max(reach, std::hypot(c - u, r - v) + 1);
      out.push_back(point_source_ball(own, u, v, reach, earth, g));
    }
  }
  return out;
}

// Every rank gets rank 0's prepared image and its numbers.
void share_preparation(PreparedImage& prep, const Comm& comm) {
  Image& img = prep.image;
  broadcast_image(img, comm);
  double shared[9] = {prep.axis_angle, prep.centre_x, prep.centre_y, prep.nebula_radius, prep.fwhm,
                      double(prep.input_box.x0), double(prep.input_box.y0), double(prep.input_box.x1),
                      double(prep.input_box.y1)};
  comm.broadcast(shared, sizeof shared);
  prep.axis_angle = shared[0];
  prep.centre_x = shared[1];
  prep.centre_y = shared[2];
  prep.nebula_radius = shared[3];
  prep.fwhm = shared[4];
  prep.input_box = {int(shared[5]), int(shared[6]), int(shared[7]), int(shared[8])};
  // The kept stars' light and centroids (kept_star_balls).
  broadcast_image(prep.kept_light, comm);
  std::uint64_t kept = prep.kept_stars.size();
  comm.broadcast(&kept, sizeof kept);
  prep.kept_stars.resize(kept);
  static_assert(std::is_trivially_copyable_v<PreparedImage::KeptStar>);
  comm.broadcast(prep.kept_stars.data(), kept * sizeof(PreparedImage::KeptStar));
  std::uint64_t extent = prep.axial_extent.size();
  comm.broadcast(&extent, sizeof extent);
  prep.axial_extent.resize(extent);
  comm.broadcast(prep.axial_extent.data(), extent * sizeof(double));
}

// PreparedImage::axial_extent as the constraint's support (AxialOutline),
// widened as the support ball is widened from the nebula's radius R (1.25 R
// + 4 voxels): each sample to 1.25 ρ + 4 of the largest extent ρ within
// 0.25 R + 4 of it along the axis, so that the nebula's ends get the margin
// too. World units are voxels at N.
AxialOutline revolved_outline(const std::vector<double>& extent, Vec3 axis, double radius) {
  const int reach = int(std::lround(0.25 * radius + 4)), size = int(extent.size());
  AxialOutline o;
  o.axis = axis;
  o.radius.assign(std::size_t(size + 2 * reach), 0.0);
  for (int i = 0; i < size + 2 * reach; ++i) {
    double top = -1;
    for (int j = std::max(0, i - 2 * reach); j <= std::min(size - 1, i); ++j) top = std::max(top, extent[std::size_t(j)]);
    o.radius[std::size_t(i)] = top >= 0 ? 1.25 * top + 4 : 0.0;
  }
  return o;
}

// The data b: each channel of the prepared image, stored once for all views,
// with the pixel weights (a pixel counts when at least half of it was valid
// in the input; rank 0 knows, every rank gets them).
void photo_data(ReconstructJob& job, const PreparedImage& prep, const Comm& comm) {
  const Image& img = prep.image;
  const int n = img.width;
  std::int64_t weighted = comm.rank() == 0 && !prep.valid.data.empty() ? 1 : 0;
  comm.broadcast(&weighted, sizeof weighted);
  std::shared_ptr<std::vector<float>> weights;
  if (weighted) {
    weights = std::make_shared<std::vector<float>>(std::size_t(n) * n, 0.0f);
    if (comm.rank() == 0)
      for (std::size_t i = 0; i < weights->size(); ++i) (*weights)[i] = prep.valid.data[i] >= 0.5f ? 1.0f : 0.0f;
    comm.broadcast(weights->data(), weights->size() * sizeof(float));
    job.pixel_weights.assign(job.views.size(), weights);
  }
  job.channel_images.resize(img.channels);
  for (int c = 0; c < img.channels; ++c) {
    std::vector<float> plane = img.channel(c).data;
    if (weights)
      for (std::size_t i = 0; i < plane.size(); ++i) plane[i] *= (*weights)[i];
    auto data = std::make_shared<const std::vector<float>>(std::move(plane));
    job.channel_images[c].assign(job.views.size(), data);  // the photograph, stored once
  }
}

// FISTA's start: the symmetric inversion of each channel (symmetry/abel.h),
// at any level's size; axial ones averaged over the cameras' axis jitter
// (tilt_averaged), spherical ones exact (their jitter shifts the centre).
std::function<void(int, Field&)> abel_start(const Image& img, bool axial, double axis_angle, double jitter,
                                           double inclination) {
  const auto shared_img = std::make_shared<const Image>(img);
  return [shared_img, axial, angle = axis_angle, jitter, inclination](int ch, Field& x) {
    Image plane = shared_img->channel(ch);
    const int m = x.geometry().size.x;
    if (m != plane.width) {
      // A level of another size (the solve size): the image area-averaged to it.
      Image small(m, m, 1);
      small.data = scaled_image(plane.data, plane.width, plane.height, m, m);
      plane = std::move(small);
    }
    if (axial)
      axial_inversion(plane, angle, x, jitter, inclination);
    else
      spherical_inversion(plane, x);
  };
}

}  // namespace

// --save-views: the prepared image, FISTA's starts, the pixel weights and
// the schedule (levels, solve size, iterations, the resolved τ) beside the
// views file, so that `reconstruct --views-file` reproduces this run bit for
// bit (Cli.SavedViewsReproduceTheRun*).
void save_photo_views(const PhotoSetup& s, const ReconstructJob& job, const Image& img,
                      const std::vector<std::string>& fits_cards, double job_axis_angle) {
  const std::filesystem::path vf(s.save_views);
  const std::string stem = vf.stem().string();
  const std::string name = stem + "_input.fits";
  write_fits_image((vf.parent_path() / name).string(), img, fits_cards);
  ViewSet set;
  set.volume = job.geometry;
  set.views = job.views;
  set.support_radius = job.support_radius;
  set.emission_radius = job.options.emission_radius;
  set.earth_columns = job.exact_earth;
  set.constraint_power = job.constraint_power;
  set.constraint_fine_sigma = job.constraint_fine_sigma;
  set.support_outline = job.support_outline;
  set.point_sources = job.point_sources;
  if (s.cameras.symmetry == Symmetry::axial) {
    set.axis_angle_deg = job_axis_angle;
    set.inclination_deg = s.cameras.inclination_deg;
  }
  for (View& v : set.views) v.image = name;
  ViewSet::Schedule& sc = set.schedule;
  sc.present = true;
  sc.iterations = job.options.iterations;
  sc.levels = job.levels;
  sc.coarse_iterations = job.coarse_iterations;
  sc.solve_size = has_hold_level(job) ? job.solve_size : 0;
  sc.final_inner = job.options.final_inner;
  sc.probe_power = job.probe_power;
  sc.depth_tilt = job.depth_tilt;
  sc.streak_guard = job.streak_guard;
  sc.guard_radius = job.guard_radius;
  using K = TauField::Kind;
  if (job.tau.kind != K::volume) {
    sc.tau_kind = job.tau.kind == K::constant ? "constant" : job.tau.kind == K::radial ? "radial" : "axial";
    sc.tau_value = job.tau.value;
    sc.tau_centre = job.tau.centre;
    sc.tau_axis = job.tau.axis;
  }
  if (!job.pixel_weights.empty()) {
    Image w(img.width, img.height, 1);
    w.data = *job.pixel_weights[0];
    set.pixel_weights = stem + "_weights.fits";
    write_fits_image((vf.parent_path() / set.pixel_weights).string(), w, {});
  }
  if (job.initial) {
    // FISTA's starts too (at N, and at the solve size where FISTA runs
    // there), so the replay starts where this run did.
    const auto save_start = [&](const VolumeGeometry& g, const std::string& file) {
      Volume start;
      start.geometry = g;
      start.channels = img.channels;
      for (int c = 0; c < img.channels; ++c) {
        Field x(g, Box3::whole(g));
        job.initial(c, x);
        start.set_channel(c, x.to_dense());
      }
      write_volume((vf.parent_path() / file).string(), start);
      return file;
    };
    set.start = save_start(job.geometry, stem + "_start.nrrd");
    if (sc.solve_size > 0) set.solve_start = save_start(solve_geometry(job), stem + "_solve_start.nrrd");
  }
  write_views_file(s.save_views, set);
}

PhotoJob photo_job(const PhotoSetup& s, bool talk, const Comm& comm) {
  PhotoJob out;
  ReconstructJob& job = out.job;
  const bool axial = s.cameras.symmetry == Symmetry::axial;
  const auto t0 = std::chrono::steady_clock::now();
  if (comm.rank() == 0) prepare_on_root(s, axial, talk, out);
  out.prepare_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  PreparedImage& prep = out.prepared;
  Image& img = prep.image;
  share_preparation(prep, comm);
  const CropBox& box = prep.input_box;
  const int n = img.width;  // --size, or the automatic size
  if (comm.rank() == 0) {
    std::vector<std::string> wcs;
    if (!s.pixels && is_fits_path(s.image)) wcs = read_fits_wcs_cards(s.image);
    for (std::string card : s.pixels ? s.header_cards : std::vector<std::string>{}) {
      card.erase(card.find_last_not_of(' ') + 1);  // as CFITSIO reads a file's cards
      if (is_wcs_card(card)) wcs.push_back(card);
    }
    if (!wcs.empty())
      out.fits_cards = resample_wcs_cards(wcs, box.x0, box.y1, double(box.width()) / n, prep.cleaned.height);
  }
  out.keys = preparation_keys({s.cameras.symmetry == Symmetry::axial, s.prepare.background, s.prepare.keep_stars, s.linear,
                               s.luma, s.pixels ? std::string("(in memory)") : std::filesystem::absolute(s.image).string(),
                               s.cameras.inclination_deg, s.saturation, s.mask},
                              prep);
  job.log_extra = {{"input_box", {box.x0, box.y0, box.x1, box.y1}},
                   {"axis_angle_deg", prep.axis_angle},
                   {"centre", {prep.centre_x, prep.centre_y}},
                   {"nebula_radius_voxels", prep.nebula_radius},
                   {"stars_found", prep.stars_found},
                   {"stars_removed", prep.stars_removed},
                   {"psf_fwhm_pixels", prep.fwhm},
                   {"sky_frame_is_nebula", prep.frame_is_nebula},
                   {"prepare_s", out.prepare_seconds}};
  if (talk)
    std::fprintf(stderr,
                 "prepared: centre (%.1f, %.1f), %s %.2f deg, %d of %d point sources removed (FWHM %.1f px), "
                 "input box [%d, %d, %d, %d] -> %dx%d\n",
                 prep.centre_x, prep.centre_y, axial ? "axis angle" : "spherical, axis unused", prep.axis_angle,
                 prep.stars_removed, prep.stars_found, prep.fwhm, box.x0, box.y0, box.x1, box.y1, n, n);
  if (talk && prep.frame_is_nebula)
    std::fprintf(stderr,
                 "sky: the border frame holds no flat sky (the nebula fills it), so the level of its darkest part was "
                 "subtracted; --no-background keeps the image as it is\n");
  CameraSetup cs = s.cameras;
  cs.axis_angle_deg = prep.axis_angle;
  if (cs.jitter < 0) cs.jitter = axial ? 4.0 : 0.0;
  cs.width = cs.height = n;
  job.geometry = {{n, n, n}, 1.0};
  job.exact_earth = true;  // the Earth view is grid-aligned: exact column sums
  // The photograph's asymmetric rest gathered onto the symmetric model's
  // bright voxels along each ray (x²/x̄ + ε, EqualityConstraint::
  // weight_power): 35 % less line artefact over 32 photographs, the
  // phantoms' novel views within 0.001, the gallery's Earth error 0.0154 →
  // 0.0162 (docs/gallery.md "Gathered on the shells").
  job.constraint_power = 2;
  // The residual's fine part (σ 1.5 px) is placed apart, in x³/x̄² + ε,
  // onto the brightest voxel of each ray (EqualityConstraint::fine_sigma):
  // worst lines −11 % over the 32 photographs of docs/gallery.md "Lines"
  // (Σ 37.9 → 33.8), −26 % and −28 % over 14 and 22 more, mostly
  // frame-filling (51.4 → 38.2, 102.2 → 73.2), the Earth errors and the
  // phantoms' figures the same (docs/gallery.md "The fine rest on the
  // shells").
  job.constraint_fine_sigma = 1.5;
  job.views = make_symmetry_views(cs);
  // Every point of a nebula symmetric about an axis in the sky plane (or a
  // centre) projects within its largest projected distance R from the
  // centre, so a ball a little larger than R holds it. Outside the ball the
  // Earth-view constraint leaves empty voxels empty, so that the residual of
  // the photograph's corners (sky, faint field) does not spread along whole
  // rays into haze in the novel views. 1.25 R + 4 voxels keeps faint halos;
  // on five stellarium photographs it cut the worst clutter by 2–50 % (M27
  // 0.93 → 0.73 %, Jones–Emberson 1 1.73 → 0.97 %), with the Earth-view
  // error from −0.013 (Abell 39) to +0.010 (Jones–Emberson 1). 1.08 R + 2 cut
  // the clutter 4–5× but raised the Earth-view error by up to 0.02.
  // The ball stays inside the cube (its inscribed ball, N/2): the framed
  // region is about 1.2 R wide on each side, so 1.25 R + 4 reached 1.0–1.09
  // of N/2, and the cube's faces cut the ball's taper off at up to a sixth
  // of its peak: a flat-faced haze along the rays in the novel views (issue
  // #23 item 5). Inside the cube the taper ends at 0: the axial photographs'
  // clutter beyond the disc fell by a quarter (M27 0.39 → 0.24 %, NGC 7008
  // 0.67 → 0.39 %), their Earth errors within 0.0002 (docs/gallery.md "The
  // support ball inside the cube").
  job.support_radius = prep.nebula_radius > 0 ? std::min(1.25 * prep.nebula_radius + 4.0, 0.5 * n) : 0.0;
  // A spherically symmetric nebula is no larger in depth than on the sky, so
  // FISTA keeps its emission inside a ball a little larger than R (a tilted
  // axial nebula is longer in depth than its projection: no ball there).
  // 1.06 R + 3.4 voxels cut the hair that inconsistent views leave around
  // the shell: worst clutter M57 1.64 → 0.70 %, Helix 0.73 → 0.51 %, with
  // the Earth-view error as low or lower (docs/gallery.md).
  job.options.emission_radius = !axial && prep.nebula_radius > 0 ? 1.06 * prep.nebula_radius + 3.4 : 0.0;
  // The rings on which the streak guard measures the novel views: compare's
  // (its nebula radius, 1.5 voxels wider).
  job.guard_radius = prep.nebula_radius > 0 ? (prep.nebula_radius + 1.5) * job.geometry.voxel_size : 0.0;
  // With the exact Earth-view steps at N (projectors/earth_columns.h) the
  // whole residual of the photograph's outskirts is placed, so a spherical
  // nebula's constraint keeps to the emission ball too: Jones–Emberson 1's
  // clutter 1.57/1.44/1.49 → 1.43/1.20/1.42 %, Abell 39's 0.72/0.80/0.71 →
  // 0.57/0.62/0.56 %, their Earth-view errors unchanged (0.016, 0.021).
  if (job.options.emission_radius > 0) job.support_radius = job.options.emission_radius;
  out.axial = axial;
  out.axis = axial_axis(prep.axis_angle, cs.inclination_deg);
  // A nebula symmetric about an axis in the sky plane lies within its
  // outline revolved about the axis, as a spherical one within a ball; where
  // it is narrower than long, the ball holds far more. So the constraint's ε
  // is kept inside the outline too, widened as the ball is (see
  // revolved_outline): the rest of a ray through the nebula's waist no
  // longer spreads in depth beyond its width, as lines that novel views show
  // outside it (docs/gallery.md "The outline revolved").
  if (axial && cs.inclination_deg == 0 && job.support_radius > 0)
    job.support_outline = revolved_outline(prep.axial_extent, out.axis, prep.nebula_radius);
  if (talk)
    std::fprintf(stderr, "%s symmetry, axis angle %.2f deg%s, %zu views (%s), jitter %g\n",
                 axial ? "axial" : "spherical", prep.axis_angle,
                 cs.inclination_deg != 0 ? fmt::format(", inclined {:.1f} deg", cs.inclination_deg).c_str() : "",
                 job.views.size(),
                 cs.distribution == Distribution::uniform ? "uniform" : "random", cs.jitter);
  job.point_sources = kept_star_balls(prep, job.views[0], job.geometry);
  photo_data(job, prep, comm);
  if (s.abel_start) job.initial = abel_start(img, axial, prep.axis_angle, axial ? cs.jitter : 0.0, cs.inclination_deg);
  return out;
}

ReconstructJob views_file_job(const std::string& path, bool use_start, const Comm& comm,
                              ViewSet::Schedule* schedule) {
  ReconstructJob job;
  ViewSet set = read_views_file(path);
  if (schedule) *schedule = set.schedule;
  job.geometry = set.volume;
  std::map<std::string, std::shared_ptr<const std::vector<float>>> cache;
  int channels = 0;
  std::vector<std::vector<std::shared_ptr<const std::vector<float>>>> per_view;
  for (View& v : set.views) {
    const std::string file = resolve_image_path(path, v.image);
    Image img;
    if (comm.rank() == 0) img = read_image(file);
    broadcast_image(img, comm);
    v.width = img.width;
    v.height = img.height;
    if (channels == 0) channels = img.channels;
    require(img.channels == channels, "'" + file + "': all images of a views file need the same channels");
    std::vector<std::shared_ptr<const std::vector<float>>> chans;
    for (int c = 0; c < channels; ++c) {
      const std::string key = file + "#" + std::to_string(c);
      if (!cache.count(key)) cache[key] = std::make_shared<const std::vector<float>>(img.channel(c).data);
      chans.push_back(cache[key]);
    }
    per_view.push_back(chans);
  }
  job.views = set.views;
  job.support_radius = set.support_radius;
  job.support_outline = set.support_outline;
  job.options.emission_radius = set.emission_radius;
  job.exact_earth = set.earth_columns;
  job.constraint_power = set.constraint_power;
  job.constraint_fine_sigma = set.constraint_fine_sigma;
  job.point_sources = set.point_sources;
  if (!set.start.empty() && use_start) {
    // The run this views file was saved from started here (and at the solve
    // size, where its FISTA ran there).
    std::vector<std::shared_ptr<const Volume>> starts;
    for (const std::string& file : {set.start, set.solve_start}) {
      if (file.empty()) continue;
      starts.push_back(std::make_shared<const Volume>(read_volume(resolve_image_path(path, file))));
      require(starts.back()->channels == channels && starts.back()->geometry.size.x == starts.back()->geometry.size.y &&
                  starts.back()->geometry.size.y == starts.back()->geometry.size.z,
              "'" + file + "': the start volume does not match the views file's channels");
    }
    require(starts[0]->geometry == job.geometry,
            "'" + set.start + "': the start volume does not match the views file's volume and channels");
    job.initial = [starts, file = set.start](int ch, Field& x) {
      const auto it = std::find_if(starts.begin(), starts.end(), [&](const auto& s) { return s->geometry == x.geometry(); });
      require(it != starts.end(), fmt::format("'{}': the views file has no start at {}³ (the solve size it was saved with "
                                              "is its 'schedule')",
                                              file, x.geometry().size.x));
      const Volume& start = **it;
      const Box3 b = x.box();
      const Index3 n = start.geometry.size;
      for (int k = b.lo.z; k < b.hi.z; ++k)
        for (int j = b.lo.y; j < b.hi.y; ++j)
          for (int i = b.lo.x; i < b.hi.x; ++i)
            x.at(i, j, k) = start.data[(i + std::size_t(n.x) * (j + std::size_t(n.y) * k)) * start.channels + ch];
    };
  }
  if (!set.pixel_weights.empty()) {
    // A photograph's pixels that count, for every view; its images are zero
    // where they do not (photo_data).
    const std::string file = resolve_image_path(path, set.pixel_weights);
    Image w;
    if (comm.rank() == 0) w = read_image(file);
    broadcast_image(w, comm);
    require(w.channels == 1, "'" + file + "': pixel weights need one channel");
    for (const View& v : job.views)
      require(v.width == w.width && v.height == w.height, "'" + file + "': the pixel weights do not match the views' images");
    const auto weights = std::make_shared<const std::vector<float>>(std::move(w.data));
    job.pixel_weights.assign(job.views.size(), weights);
    for (auto& pv : per_view)
      for (auto& plane : pv) {
        std::vector<float> masked = *plane;
        for (std::size_t i = 0; i < masked.size(); ++i) masked[i] *= (*weights)[i];
        plane = std::make_shared<const std::vector<float>>(std::move(masked));
      }
  }
  job.channel_images.resize(channels);
  for (auto& pv : per_view)
    for (int c = 0; c < channels; ++c) job.channel_images[c].push_back(pv[c]);
  return job;
}

TauField parse_tau(const std::string& text, const VolumeGeometry& g, bool axial, Vec3 centre, Vec3 axis) {
  TauField t;
  t.centre = centre;
  t.axis = normalized(axis);
  auto number = [&](const std::string& s, double& out) {
    char* end = nullptr;
    out = std::strtod(s.c_str(), &end);
    return !s.empty() && end && *end == '\0' && std::isfinite(out);
  };
  double v;
  if (number(text, v)) {
    require(v >= 0, "--tau must not be negative");
    t.kind = TauField::Kind::constant;
    t.value = v;
    return t;
  }
  std::string s = text;
  for (const char* prefix : {"r*", "R*"})
    if (s.rfind(prefix, 0) == 0 && number(s.substr(2), v)) {
      require(v >= 0, "--tau: K must not be negative");
      t.kind = axial ? TauField::Kind::axial : TauField::Kind::radial;
      t.value = v;
      return t;
    }
  if (s.size() > 2 && (s.substr(s.size() - 2) == "*r" || s.substr(s.size() - 2) == "*R") &&
      number(s.substr(0, s.size() - 2), v)) {
    require(v >= 0, "--tau: K must not be negative");
    t.kind = axial ? TauField::Kind::axial : TauField::Kind::radial;
    t.value = v;
    return t;
  }
  std::error_code ec;
  require(std::filesystem::exists(text, ec),
          "--tau '" + text + "' is neither a number, nor r*K, nor an existing volume file");
  Volume vol = read_volume(text);
  require(vol.geometry.size == g.size && vol.channels == 1, "--tau volume '" + text + "' does not match the volume size");
  t.kind = TauField::Kind::volume;
  t.samples = std::make_shared<const std::vector<float>>(std::move(vol.data));
  return t;
}

TauField automatic_tau(const ReconstructJob& job, bool axial, Vec3 axis, double tau_scale, const Comm& comm) {
  // Measured where FISTA runs (the solve size's grid, whole on every
  // process, or the job's over the bricks), then stated at the job's grid.
  const bool hold = has_hold_level(job);
  const VolumeGeometry g = solve_geometry(job);
  const std::vector<View> views = solve_views(job);
  static const Comm local;  // the operator keeps a reference
  const auto a = make_operator(g, views, job.backend, hold ? local : comm);
  // A kept central star's light (job.point_sources) counts as it did while
  // the star was in the photograph: in every view that shares the Earth
  // view's image (a photograph's copies), so that holding the star apart
  // leaves τ, and the nebula's solution, as they were (without it, τ fell
  // 17× on Abell 39, whose star set max 2Aᵀb, and the clutter doubled).
  std::vector<std::shared_ptr<const std::vector<float>>> images = job.channel_images[0];
  if (!job.point_sources.empty() && !job.views.empty()) {
    std::vector<float> with = point_source_light(job.point_sources, 0, job.views[0], job.geometry);
    const auto earth = images[0];
    for (std::size_t i = 0; i < with.size() && i < earth->size(); ++i) with[i] += (*earth)[i];
    const auto shared = std::make_shared<const std::vector<float>>(std::move(with));
    for (auto& img : images)
      if (img == earth) img = shared;
  }
  std::vector<float> b;
  for (const auto& img : hold ? scaled_images(images, job.views, views) : images) b.insert(b.end(), img->begin(), img->end());
  Field atb = a->make_domain();
  a->adjoint(b.data(), atb);
  double mx = 0;
  for (std::size_t i = 0; i < atb.storage_size(); ++i) mx = std::max(mx, 2.0 * atb.data()[i]);
  mx = hold ? mx : comm.max(mx);
  TauField t;
  t.kind = axial ? TauField::Kind::axial : TauField::Kind::radial;
  t.axis = axis;
  t.value = tau_scale * mx / std::max(1.0, 0.5 * g.size.x);
  // K·r at the solve grid is (K/s²)·r at the job's (multilevel.h, scaled_tau).
  const double s = g.voxel_size / job.geometry.voxel_size;
  t.value /= s * s;
  return t;
}

std::string checkpoint_path(const std::string& base, int channel, int channels, const Comm& comm) {
  std::string p = base;
  if (channels > 1) p += ".c" + std::to_string(channel);
  if (comm.distributed()) p += ".rank" + std::to_string(comm.rank());
  return p;
}

void remove_checkpoints(const std::string& base, int channels, const Comm& comm) {
  if (base.empty()) return;
  for (int c = 0; c < channels; ++c) std::filesystem::remove(checkpoint_path(base, c, channels, comm));
}

}  // namespace neb
