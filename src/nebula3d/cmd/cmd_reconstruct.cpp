#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>

#include <fmt/core.h>

#include "nebula3d/cmd/commands.h"
#include "nebula3d/core/error.h"
#include "nebula3d/distributed/comm.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/pipeline/multilevel.h"
#include "nebula3d/pipeline/prepare.h"
#include "nebula3d/pipeline/reconstruct.h"
#include "nebula3d/symmetry/abel.h"
#include "nebula3d/symmetry/cameras.h"

namespace neb::cmd {

namespace {

struct Options {
  std::string image, out, views_file, save_views, log_json, checkpoint, config;
  std::string symmetry = "axial", axis_angle = "0", distribution = "random", tau = "auto", channels = "auto";
  std::string centre, crop = "auto", init = "abel", levels = "auto";
  int views = 128, size = 128, iterations = 1, inner = 2, checkpoint_every = 5, cg_steps = 4;
  int coarse_iterations = 6, final_inner = 8;
  double jitter = -1, tolerance = 0, tau_scale = 0.02;
  std::uint64_t seed = 1;
  bool keep_stars = false, linear = false, no_background = false, resume = false, quiet = false;
};

// τ "auto": r·K with K chosen so that τ at the volume's edge (r = N/2) is
// tau_scale · max(2Aᵀb): large enough to clear the streaks far from the
// centre, small against the data term where the nebula is (paper Fig. 10).
TauField automatic_tau(const ReconstructJob& job, bool axial, Vec3 axis, double tau_scale) {
  const Comm& comm = Comm::world();
  DistributedOperator a(job.geometry, job.views, comm);
  std::vector<float> b;
  for (const auto& img : job.channel_images[0]) b.insert(b.end(), img->begin(), img->end());
  Field atb = a.make_domain();
  a.adjoint(b.data(), atb);
  double mx = 0;
  for (std::size_t i = 0; i < atb.storage_size(); ++i) mx = std::max(mx, 2.0 * atb.data()[i]);
  mx = comm.max(mx);
  TauField t;
  t.kind = axial ? TauField::Kind::axial : TauField::Kind::radial;
  t.axis = axis;
  t.value = tau_scale * mx / std::max(1.0, 0.5 * job.geometry.size.x);
  return t;
}

// The photograph as every virtual camera sees it (pipeline/prepare.h).
PreparedImage prepare_image(const Options& o, Symmetry sym) {
  const Image photo = read_image(o.image, {o.linear});
  PrepareOptions p;
  p.size = o.size;
  p.background = !o.no_background;
  p.keep_stars = o.keep_stars;
  p.axial = sym == Symmetry::axial;
  if (o.crop == "auto") {
    p.crop = CropMode::automatic;
  } else if (o.crop == "none") {
    p.crop = CropMode::none;
  } else {
    p.crop = CropMode::box;
    p.box = parse_crop_box(o.crop, photo.width, photo.height);
  }
  if (!o.centre.empty()) {
    double cx, cy;
    char comma;
    std::istringstream in(o.centre);
    require(bool(in >> cx >> comma >> cy) && comma == ',', "--centre must be X,Y in pixels");
    require(p.crop != CropMode::box, "give --centre or --crop X0,Y0,X1,Y1, not both (the box's centre is the symmetry centre)");
    p.centre = std::make_pair(cx, cy);
  }
  if (o.axis_angle == "auto") {
    p.auto_axis = true;
  } else {
    char* end = nullptr;
    p.axis_angle = std::strtod(o.axis_angle.c_str(), &end);
    require(end && *end == '\0' && std::isfinite(p.axis_angle), "--axis-angle must be a number of degrees or 'auto'");
  }
  PreparedImage prep = prepare_photograph(photo, p);
  if (o.channels == "luma") prep.image = luminance(prep.image);
  return prep;
}

// Rank 0 reads and prepares; the others receive the result (the input is
// read once).
void broadcast_image(Image& img, const Comm& comm) {
  int dims[3] = {img.width, img.height, img.channels};
  comm.broadcast(dims, sizeof dims);
  if (comm.rank() != 0) img = Image(dims[0], dims[1], dims[2]);
  comm.broadcast(img.data.data(), img.data.size() * sizeof(float));
}

void run(const Options& o) {
  const Comm& comm = Comm::world();
  if (const char* f = std::getenv("NEB_TEST_FAIL_RANK"); f && std::atoi(f) == comm.rank() && comm.distributed())
    fail("failure injected for a test (NEB_TEST_FAIL_RANK)");
  require(!o.out.empty(), "-o OUT is required");
  check_writable(o.out);
  const std::string ext = lower_extension(o.out);
  require(ext == ".nrrd" || ext == ".vti" || ext == ".vdb" || is_fits_path(o.out),
          "unknown volume extension '" + ext + "' of '" + o.out + "' (use .nrrd, .fits, .vti or .vdb)");
  require(ext != ".vdb" || openvdb_available(), "cannot write '" + o.out + "': this build has no OpenVDB");
  require(o.iterations >= 0, "--iterations must not be negative");
  require(o.init == "abel" || o.init == "zero", "--init must be abel or zero, not '" + o.init + "'");
  require(o.iterations >= 1 || (o.init == "abel" && o.views_file.empty()),
          "--iterations 0 writes the symmetric inversion alone: it needs an IMAGE and --init abel");
  require(o.inner >= 0, "--inner must not be negative");
  require(o.final_inner >= 0, "--final-inner must not be negative");
  require(o.coarse_iterations >= 0, "--coarse-iterations must not be negative");
  require(o.channels == "auto" || o.channels == "rgb" || o.channels == "luma", "--channels must be rgb or luma");
  ReconstructJob job;
  job.quiet = o.quiet;
  job.log_json = o.log_json;
  job.options.iterations = o.iterations;
  job.options.inner = o.inner;
  job.options.cg_steps = o.cg_steps;
  job.options.final_inner = o.inner > 0 ? o.final_inner : 0;
  job.options.tolerance = o.tolerance;
  job.options.checkpoint = o.checkpoint;
  job.options.checkpoint_every = o.checkpoint_every;
  job.options.resume = o.resume;
  bool axial = false;
  Vec3 axis{0, 1, 0};
  std::vector<std::string> fits_cards;
  std::vector<std::pair<std::string, std::string>> keys;
  double prepare_seconds = 0;
  if (!o.views_file.empty()) {
    require(o.image.empty(), "give either IMAGE or --views-file, not both");
    ViewSet set = read_views_file(o.views_file);
    job.geometry = set.volume;
    std::map<std::string, std::shared_ptr<const std::vector<float>>> cache;
    int channels = 0;
    std::vector<std::vector<std::shared_ptr<const std::vector<float>>>> per_view;
    for (View& v : set.views) {
      const std::string path = resolve_image_path(o.views_file, v.image);
      Image img;
      if (comm.rank() == 0) img = read_image(path);
      broadcast_image(img, comm);
      v.width = img.width;
      v.height = img.height;
      if (channels == 0) channels = img.channels;
      require(img.channels == channels, "'" + path + "': all images of a views file need the same channels");
      std::vector<std::shared_ptr<const std::vector<float>>> chans;
      for (int c = 0; c < channels; ++c) {
        const std::string key = path + "#" + std::to_string(c);
        if (!cache.count(key)) cache[key] = std::make_shared<const std::vector<float>>(img.channel(c).data);
        chans.push_back(cache[key]);
      }
      per_view.push_back(chans);
    }
    if (o.channels == "luma") require(channels == 1, "--channels luma needs a single-channel views file");
    job.views = set.views;
    if (!set.start.empty() && o.init == "abel") {
      // The run this views file was saved from started here.
      const auto start = std::make_shared<const Volume>(read_volume(resolve_image_path(o.views_file, set.start)));
      require(start->geometry == job.geometry && start->channels == channels,
              "'" + set.start + "': the start volume does not match the views file's volume and channels");
      job.initial = [start](int ch, Field& x) {
        const Box3 b = x.box();
        const Index3 n = start->geometry.size;
        for (int k = b.lo.z; k < b.hi.z; ++k)
          for (int j = b.lo.y; j < b.hi.y; ++j)
            for (int i = b.lo.x; i < b.hi.x; ++i)
              x.at(i, j, k) = start->data[(i + std::size_t(n.x) * (j + std::size_t(n.y) * k)) * start->channels + ch];
      };
    }
    job.channel_images.resize(channels);
    for (auto& pv : per_view)
      for (int c = 0; c < channels; ++c) job.channel_images[c].push_back(pv[c]);
  } else {
    require(!o.image.empty(), "give an IMAGE or --views-file");
    require(o.size > 0 && o.size <= 2048, "--size must be between 1 and 2048");
    require(o.views >= 1, "--views must be at least 1");
    const Symmetry sym = parse_symmetry(o.symmetry);
    require(o.crop == "auto" || o.crop == "none" || o.crop.find(',') != std::string::npos,
            "--crop must be auto, none or X0,Y0,X1,Y1, not '" + o.crop + "'");
    PreparedImage prep;
    const auto t_prepare = std::chrono::steady_clock::now();
    if (comm.rank() == 0) prep = prepare_image(o, sym);
    prepare_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_prepare).count();
    Image& img = prep.image;
    broadcast_image(img, comm);
    double shared[9] = {prep.axis_angle, prep.centre_x, prep.centre_y, prep.nebula_radius, prep.fwhm,
                        double(prep.input_box.x0), double(prep.input_box.y0), double(prep.input_box.x1),
                        double(prep.input_box.y1)};
    comm.broadcast(shared, sizeof shared);
    const double axis_angle = shared[0];
    const CropBox box{int(shared[5]), int(shared[6]), int(shared[7]), int(shared[8])};
    if (is_fits_path(o.image) && comm.rank() == 0)
      fits_cards = resample_wcs_cards(read_fits_wcs_cards(o.image), box.x0, box.y1, double(box.width()) / o.size,
                                      prep.cleaned.height);
    const std::string box_text = fmt::format("{} {} {} {}", box.x0, box.y0, box.x1, box.y1);
    keys = {{"nebula3d_input_box", box_text},
            {"nebula3d_symmetry", o.symmetry},
            {"nebula3d_axis_angle", fmt::format("{:.3f}", axis_angle)},
            {"nebula3d_centre", fmt::format("{:.2f} {:.2f}", shared[1], shared[2])},
            {"nebula3d_nebula_radius", fmt::format("{:.2f}", shared[3])},
            {"nebula3d_source", std::filesystem::absolute(o.image).string()}};
    job.log_extra = {{"input_box", {box.x0, box.y0, box.x1, box.y1}},
                     {"axis_angle_deg", axis_angle},
                     {"centre", {shared[1], shared[2]}},
                     {"nebula_radius_voxels", shared[3]},
                     {"stars_found", prep.stars_found},
                     {"stars_removed", prep.stars_removed},
                     {"psf_fwhm_pixels", shared[4]},
                     {"prepare_s", prepare_seconds}};
    if (!o.quiet && comm.rank() == 0)
      std::fprintf(stderr,
                   "prepared: centre (%.1f, %.1f), %s %.2f deg, %d of %d point sources removed (FWHM %.1f px), "
                   "input box [%d, %d, %d, %d] -> %dx%d\n",
                   shared[1], shared[2], sym == Symmetry::axial ? "axis angle" : "spherical, axis unused",
                   axis_angle, prep.stars_removed, prep.stars_found, shared[4], box.x0, box.y0, box.x1, box.y1,
                   o.size, o.size);
    CameraSetup cs;
    cs.symmetry = sym;
    cs.distribution = parse_distribution(o.distribution);
    cs.axis_angle_deg = axis_angle;
    cs.views = o.views;
    cs.jitter = o.jitter >= 0 ? o.jitter : (sym == Symmetry::axial ? 4.0 : 0.0);
    cs.seed = o.seed;
    cs.width = cs.height = o.size;
    job.geometry = {{o.size, o.size, o.size}, 1.0};
    job.views = make_symmetry_views(cs);
    axial = sym == Symmetry::axial;
    axis = axial_axis(axis_angle);
    if (!o.quiet && comm.rank() == 0)
      std::fprintf(stderr, "%s symmetry, axis angle %.2f deg, %zu views (%s), jitter %g\n", o.symmetry.c_str(),
                   axis_angle, job.views.size(), o.distribution.c_str(), cs.jitter);
    job.channel_images.resize(img.channels);
    for (int c = 0; c < img.channels; ++c) {
      auto data = std::make_shared<const std::vector<float>>(img.channel(c).data);
      job.channel_images[c].assign(job.views.size(), data);  // the photograph, stored once
    }
    if (o.init == "abel") {
      // FISTA starts from the symmetric inversion of each channel (symmetry/abel.h).
      const auto shared_img = std::make_shared<const Image>(img);
      job.initial = [shared_img, axial_sym = axial, axis_angle](int ch, Field& x) {
        const Image plane = shared_img->channel(ch);
        if (axial_sym)
          axial_inversion(plane, axis_angle, x);
        else
          spherical_inversion(plane, x);
      };
    }
    if (!o.save_views.empty() && comm.rank() == 0) {
      // The prepared image beside the views file, so that `reconstruct
      // --views-file` reproduces this run exactly.
      const std::filesystem::path vf(o.save_views);
      const std::string name = vf.stem().string() + "_input.fits";
      write_fits_image((vf.parent_path() / name).string(), img, fits_cards);
      ViewSet set{job.geometry, job.views, ""};
      for (View& v : set.views) v.image = name;
      if (job.initial) {
        // FISTA's start too, so the replay starts where this run did.
        Volume start;
        start.geometry = job.geometry;
        start.channels = img.channels;
        for (int c = 0; c < img.channels; ++c) {
          Field x(job.geometry, Box3::whole(job.geometry));
          job.initial(c, x);
          start.set_channel(c, x.to_dense());
        }
        set.start = vf.stem().string() + "_start.nrrd";
        write_volume((vf.parent_path() / set.start).string(), start);
      }
      write_views_file(o.save_views, set);
    }
  }
  {
    // Coarse to fine (pipeline/multilevel.h): "auto" halves while the coarsest
    // level keeps at least 32 voxels an edge, at most 3 levels, for a
    // photograph; a views file is solved as given (one level), as a
    // tomography user expects of FISTA's iterations.
    int wanted = o.views_file.empty() ? 3 : 1;
    if (o.levels != "auto") {
      char* end = nullptr;
      const long v = std::strtol(o.levels.c_str(), &end, 10);
      require(end && *end == '\0' && v >= 1 && v <= 6, "--levels must be auto or a number from 1 to 6");
      wanted = int(v);
    }
    const int possible = possible_levels(job.geometry, job.views, wanted, o.levels == "auto" ? 32 : 4);
    require(o.levels == "auto" || possible == wanted,
            fmt::format("--levels {}: the volume and image sizes allow only {} (each level halves them)", wanted,
                        possible));
    job.levels = possible;
    job.coarse_iterations = o.coarse_iterations;
  }
  if (o.tau == "auto" || o.tau == "r*auto")
    job.tau = automatic_tau(job, axial, axis, o.tau_scale);
  else
    job.tau = parse_tau(o.tau, job.geometry, axial, {0, 0, 0}, axis);
  require(!comm.distributed() || ext == ".nrrd", "an MPI run writes NRRD volumes: use -o OUT.nrrd");
  BrickResult part = run_reconstruction(job, comm);
  part.keys = keys;
  VolumeWriteOptions wo;
  wo.fits_cards = fits_cards;
  const auto t_write = std::chrono::steady_clock::now();
  write_bricks(o.out, part, comm, wo);
  const double write_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_write).count();
  // The result is safe on disk: the checkpoints are spent.
  if (!o.checkpoint.empty()) {
    const std::string rank = comm.distributed() ? ".rank" + std::to_string(comm.rank()) : "";
    std::filesystem::remove(o.checkpoint + rank);
    for (int c = 0; c < 3; ++c) std::filesystem::remove(o.checkpoint + ".c" + std::to_string(c) + rank);
  }
  if (!o.quiet && comm.rank() == 0)
    std::fprintf(stderr, "wrote %s (prepare %.2f s, solve %.2f s, write %.2f s)\n", o.out.c_str(), prepare_seconds,
                 part.solver_seconds, write_seconds);
}

}  // namespace

void add_reconstruct(CLI::App& app) {
  auto opt = std::make_shared<Options>();
  CLI::App* sub = app.add_subcommand("reconstruct", "Reconstruct a 3D emission volume from one image (or a views file)");
  sub->option_defaults()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  sub->add_option("image", opt->image, "input image (.png, .jpg, .tif, .fits)");
  sub->add_option("-o,--output", opt->out, "output volume (.nrrd, .fits, .vti, .vdb)");
  sub->add_option("--config", opt->config, "TOML file with any of these options (flags override it)");
  sub->add_option("--views-file", opt->views_file, "general tomography: views and images from a views file");
  sub->add_option("--symmetry", opt->symmetry, "axial or spherical")->capture_default_str();
  sub->add_option("--axis-angle", opt->axis_angle, "axial: degrees counter-clockwise from image up, or 'auto'")
      ->capture_default_str();
  sub->add_option("--views", opt->views, "number of virtual cameras")->capture_default_str();
  sub->add_option("--size", opt->size, "volume edge N (N³ voxels)")->capture_default_str();
  sub->add_option("--iterations", opt->iterations, "outer FISTA iterations at the full size, after the coarser levels (0: the symmetric inversion alone)")
      ->capture_default_str();
  sub->add_option("--levels", opt->levels, "coarse to fine: levels in all (1: the full size only), or auto")
      ->capture_default_str();
  sub->add_option("--coarse-iterations", opt->coarse_iterations, "FISTA iterations at each coarser level")
      ->capture_default_str();
  sub->add_option("--init", opt->init, "FISTA's start: abel (the symmetric inversion) or zero")->capture_default_str();
  sub->add_option("--inner", opt->inner, "Earth-view constraint iterations (0: none)")->capture_default_str();
  sub->add_option("--final-inner", opt->final_inner, "extra Earth-view constraint iterations after the last one")
      ->capture_default_str();
  sub->add_option("--cg-steps", opt->cg_steps, "CG steps per constraint iteration")->capture_default_str();
  sub->add_option("--tau", opt->tau, "number, r*K, a volume file, or auto")->capture_default_str();
  sub->add_option("--tau-scale", opt->tau_scale, "auto tau: tau at the edge as a fraction of max 2A'b")
      ->capture_default_str();
  sub->add_option("--jitter", opt->jitter, "axial: axis tilt in degrees (default 4); spherical: centre shift in voxels (default 0)");
  sub->add_option("--distribution", opt->distribution, "random or uniform")->capture_default_str();
  sub->add_option("--seed", opt->seed, "random seed")->capture_default_str();
  sub->add_option("--save-views", opt->save_views, "write the virtual cameras as a views file");
  sub->add_option("--centre,--center", opt->centre, "symmetry centre X,Y in input pixels (default: estimated)");
  sub->add_option("--crop", opt->crop, "auto (frame the nebula), none (the whole image) or X0,Y0,X1,Y1")
      ->capture_default_str();
  sub->add_option("--channels", opt->channels, "rgb (default for colour input) or luma")->capture_default_str();
  sub->add_flag("--keep-stars", opt->keep_stars, "leave point sources (stars) in the image");
  sub->add_flag("--linear", opt->linear, "take 8/16-bit values as linear instead of decoding sRGB");
  sub->add_flag("--no-background", opt->no_background, "keep the sky background");
  sub->add_option("--tolerance", opt->tolerance, "stop when the relative change of x falls below")->capture_default_str();
  sub->add_option("--log-json", opt->log_json, "write the per-iteration log as JSON");
  sub->add_option("--checkpoint", opt->checkpoint, "checkpoint file (written atomically)");
  sub->add_option("--checkpoint-every", opt->checkpoint_every, "iterations between checkpoints")->capture_default_str();
  sub->add_flag("--resume", opt->resume, "continue from --checkpoint if it exists");
  sub->add_flag("-q,--quiet", opt->quiet, "no progress output");
  sub->callback([opt] { run(*opt); });
}

}  // namespace neb::cmd
