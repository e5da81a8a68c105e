// Proves the command line of CONTRACT §6 end to end: phantom → project →
// reconstruct --views-file round trip, reconstruct IMAGE with --save-views
// reproduced exactly by reconstruct --views-file, and bad input answered by a
// one-line message, a non-zero exit and no output file. A photograph is
// framed about its nebula and the box recorded in the volume and the log.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

#include <nlohmann/json.hpp>

#include "nebula3d/geometry/view.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/projectors/projector.h"
#include "test_dir.h"

namespace neb {
namespace {

std::string test_dir() { return test::test_dir("cli_test_files"); }

struct Result {
  int status;
  std::string err;
};

void write_photograph(const std::string& path);

// `env`: variable assignments put before the program (e.g. "NAME=value ").
Result run(const std::string& args, const std::string& env = "") {
  const std::string errfile = test_dir() + "/stderr.txt";
  const int rc = std::system((env + std::string(NEB_EXE) + " " + args + " 2>" + errfile + " >/dev/null").c_str());
  std::ifstream in(errfile);
  return {WEXITSTATUS(rc), std::string((std::istreambuf_iterator<char>(in)), {})};
}

// Runs the program and sends it SIGTERM once the shell test `ready` holds
// (a file it writes once under way), or after 60 s: a fixed delay raced the
// program's start on a loaded CI machine, where the default action killed it
// before its handler was installed. Returns the program's status.
Result run_until(const std::string& args, const std::string& ready) {
  const std::string errfile = test_dir() + "/stderr.txt";
  const std::string script = "( " + std::string(NEB_EXE) + " " + args + " 2>" + errfile +
                             " >/dev/null & pid=$!; i=0; while ! [ " + ready +
                             " ] && kill -0 $pid 2>/dev/null && [ $i -lt 3000 ]; do sleep 0.02; i=$((i+1)); done; "
                             "kill -TERM $pid 2>/dev/null; wait $pid )";
  const int rc = std::system(script.c_str());
  std::ifstream in(errfile);
  return {WEXITSTATUS(rc), std::string((std::istreambuf_iterator<char>(in)), {})};
}

std::string text_of_info() {
  const std::string out = test_dir() + "/info_skip.txt";
  if (std::system((std::string(NEB_EXE) + " info >" + out).c_str()) != 0) return "";
  std::ifstream in(out);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

TEST(Cli, PhantomProjectReconstructRoundTrip) {
  const std::string dir = test_dir();
  ASSERT_EQ(run("phantom ball --size 16 -o " + dir + "/ball.nrrd").status, 0);
  ViewSet s;
  s.volume = {{16, 16, 16}, 1.0};
  for (int k = 0; k < 12; ++k) {
    View v = earth_view(16, 16, 1.0);
    const double phi = M_PI * (k - 6) / 12;
    v.direction = rotate(v.direction, {0, 1, 0}, phi);
    v.image = fmt::format("p{}.fits", k);
    v.constraint = k == 6;
    s.views.push_back(v);
  }
  write_views_file(dir + "/views.json", s);
  ASSERT_EQ(run("project " + dir + "/ball.nrrd --views-file " + dir + "/views.json --out-dir " + dir).status, 0);
  ASSERT_TRUE(std::filesystem::exists(dir + "/p11.fits"));
  // A volume of another voxel size is refused, not projected as another
  // object than the views file's reconstruction solves for.
  ASSERT_EQ(run("phantom ball --size 16 --voxel-size 2 -o " + dir + "/ball2.nrrd").status, 0);
  std::filesystem::remove_all(dir + "/p2");
  const Result other = run("project " + dir + "/ball2.nrrd --views-file " + dir + "/views.json --out-dir " + dir + "/p2");
  EXPECT_NE(other.status, 0);
  EXPECT_NE(other.err.find("voxel size 2, the views file 1"), std::string::npos) << other.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/p2"));
  const Result r = run("reconstruct --views-file " + dir + "/views.json -o " + dir + "/rec.nrrd --iterations 60 --inner 2 --tau 0 -q");
  ASSERT_EQ(r.status, 0) << r.err;
  const Volume truth = read_volume(dir + "/ball.nrrd"), rec = read_volume(dir + "/rec.nrrd");
  double e = 0, t = 0;
  for (std::size_t i = 0; i < truth.data.size(); ++i) {
    e += (rec.data[i] - truth.data[i]) * (rec.data[i] - truth.data[i]);
    t += truth.data[i] * truth.data[i];
  }
  EXPECT_LT(e / t, 0.05);
}

// A Gaussian blob photograph, dir/blob.png.
void write_blob(const std::string& dir) {
  Image img(40, 30, 1);
  for (int r = 0; r < 30; ++r)
    for (int c = 0; c < 40; ++c) img.at(c, r) = float(std::exp(-((c - 20) * (c - 20) + (r - 15) * (r - 15)) / 40.0));
  write_png(dir + "/blob.png", img, 16);
}

TEST(Cli, SavedViewsReproduceTheRun) {
  const std::string dir = test_dir();
  write_blob(dir);
  const std::string common = " --iterations 5 --inner 1 -q --tau 0.01";
  ASSERT_EQ(run("reconstruct " + dir + "/blob.png -o " + dir + "/a.nrrd --symmetry axial --views 8 --size 16 --save-views " +
                dir + "/saved.json" + common).status, 0);
  ASSERT_EQ(run("reconstruct --views-file " + dir + "/saved.json -o " + dir + "/b.nrrd" + common).status, 0);
  EXPECT_EQ(read_volume(dir + "/a.nrrd").data, read_volume(dir + "/b.nrrd").data);
  // A TOML config supplies options; flags override it.
  std::ofstream(dir + "/cfg.toml") << "symmetry = \"spherical\"\nviews = 6\nsize = 12\niterations = 3\nquiet = true\n";
  ASSERT_EQ(run("reconstruct " + dir + "/blob.png -o " + dir + "/c.nrrd --config " + dir + "/cfg.toml --size 10").status, 0);
  EXPECT_EQ(read_volume(dir + "/c.nrrd").geometry.size.x, 10);
}

// A photograph's --save-views at the defaults (FISTA at a solve size below
// N, τ auto, an automatic axis; and masked pixels) replays bit for bit with
// no options: the views file records the schedule, the resolved τ, both
// starts and the pixel weights. Without them the replay ran 1 iteration at N
// with a radial τ (M57 at the defaults: 19 % apart, relative L2).
TEST(Cli, SavedViewsReproduceADefaultRun) {
  const std::string dir = test_dir();
  write_photograph(dir + "/photo.png");
  Image masked = read_image(dir + "/photo.png");
  for (int r = 30; r < 34; ++r)
    for (int c = 60; c < 66; ++c) masked.at(c, r, 1) = std::nanf("");
  write_fits_image(dir + "/masked.fits", masked);
  for (const std::string input : {"photo.png --symmetry axial --axis-angle auto", "masked.fits --symmetry spherical"}) {
    std::filesystem::remove_all(dir + "/saved");
    std::filesystem::create_directory(dir + "/saved");
    ASSERT_EQ(run("reconstruct " + dir + "/" + input + " -o " + dir + "/a.nrrd --size 48 --solve-size 16 --views 8 -q " +
                  "--save-views " + dir + "/saved/run.json")
                  .status,
              0)
        << input;
    const ViewSet saved = read_views_file(dir + "/saved/run.json");
    EXPECT_EQ(saved.schedule.solve_size, 16);
    EXPECT_EQ(saved.schedule.iterations, 6);
    EXPECT_EQ(saved.schedule.tau_kind, input.find("axial") != std::string::npos ? "axial" : "radial");
    EXPECT_EQ(saved.pixel_weights.empty(), input.find("masked") == std::string::npos);
    ASSERT_EQ(run("reconstruct --views-file " + dir + "/saved/run.json -o " + dir + "/b.nrrd -q").status, 0) << input;
    EXPECT_EQ(read_volume(dir + "/a.nrrd").data, read_volume(dir + "/b.nrrd").data) << input;
  }
}

// SIGTERM during reconstruct (issue #25, item 3): the current FISTA iteration
// ends, a checkpoint is written beside the output, one line names --resume,
// the exit status is 143, nothing is written under the output's name; the
// same command with --resume then writes exactly the uninterrupted volume.
TEST(Cli, SigtermCheckpointsAndResumeIsIdentical) {
  const std::string dir = test_dir();
  write_photograph(dir + "/photo.png");
  const std::string args = "reconstruct " + dir + "/photo.png --symmetry spherical --views 8 --iterations 400 --size 32 -q";
  ASSERT_EQ(run(args + " -o " + dir + "/whole.nrrd").status, 0);
  std::filesystem::remove(dir + "/part.nrrd");
  // The signal goes once FISTA is iterating: a periodic checkpoint (every
  // iteration, same volume) shows it.
  const std::string ckpt = dir + "/part.nrrd.checkpoint";
  std::filesystem::remove(ckpt + ".c0");
  const auto stopped = run_until(args + " -o " + dir + "/part.nrrd --checkpoint " + ckpt + " --checkpoint-every 1",
                                 "-e " + ckpt + ".c0");
  if (stopped.status == 0) GTEST_SKIP() << "the run ended before the signal (a very fast machine)";
  EXPECT_EQ(stopped.status, 143) << stopped.err;
  EXPECT_NE(stopped.err.find("--resume"), std::string::npos) << stopped.err;
  EXPECT_EQ(std::count(stopped.err.begin(), stopped.err.end(), '\n'), 1) << stopped.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/part.nrrd"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/part.nrrd.checkpoint.c0"));
  ASSERT_EQ(run(args + " -o " + dir + "/part.nrrd --checkpoint " + ckpt + " --resume").status, 0);
  // Byte for byte, header included (what cmp(1) checks).
  auto bytes = [](const std::string& f) {
    std::ifstream in(f, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), {});
  };
  EXPECT_EQ(bytes(dir + "/part.nrrd"), bytes(dir + "/whole.nrrd"));
  for (int c = 0; c < 3; ++c) EXPECT_FALSE(std::filesystem::exists(dir + "/part.nrrd.checkpoint.c" + std::to_string(c)));
}

// SIGTERM during `animate` into a folder: exit 143, one line, and only whole
// frames (each readable, none under a temporary name); into a video, no file
// under the output name.
TEST(Cli, SigtermStopsAnimateAndRenderWithNoPartialFile) {
  const std::string dir = test_dir();
  ASSERT_EQ(run("phantom torus --size 48 -o " + dir + "/torus.nrrd").status, 0);
  std::filesystem::remove_all(dir + "/frames");
  const auto stopped = run_until("animate " + dir + "/torus.nrrd -o " + dir + "/frames/ --frames 2000 --size 160x120 -q",
                                 "-n \"$(ls " + dir + "/frames/ 2>/dev/null | grep '\\.png$')\"");
  if (stopped.status == 0) GTEST_SKIP() << "the animation ended before the signal (a very fast machine)";
  EXPECT_EQ(stopped.status, 143) << stopped.err;
  EXPECT_NE(stopped.err.find("stopped by SIGTERM"), std::string::npos) << stopped.err;
  EXPECT_EQ(stopped.err.find("--resume"), std::string::npos) << stopped.err;
  EXPECT_EQ(std::count(stopped.err.begin(), stopped.err.end(), '\n'), 1) << stopped.err;
  int frames = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/frames")) {
    EXPECT_EQ(e.path().extension(), ".png") << e.path();
    EXPECT_EQ(read_image(e.path().string()).width, 160) << e.path();
    ++frames;
  }
  EXPECT_GT(frames, 0);
  EXPECT_LT(frames, 2000);
  for (const std::string out : {"movie.mp4", "still.png"}) std::filesystem::remove(dir + "/" + out);
  const auto video = run("animate " + dir + "/torus.nrrd -o " + dir + "/movie.mp4 --frames 2000 --size 160x120 -q",
                         "timeout --preserve-status -s TERM 1.5 ");
  EXPECT_EQ(video.status, 143) << video.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/movie.mp4"));
  // A render stops after its image, before writing it.
  const auto still = run("render " + dir + "/torus.nrrd -o " + dir + "/still.png --size 6000x6000 --absorption 0.5",
                         "timeout --preserve-status -s TERM 0.5 ");
  if (still.status != 0) {
    EXPECT_EQ(still.status, 143) << still.err;
    EXPECT_FALSE(std::filesystem::exists(dir + "/still.png"));
  }
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << "left behind: " << e.path();
}

// --inclination (CONTRACT §8) is recorded in the NRRD header and the views
// file, the views turn about the inclined axis, and it needs an axis.
TEST(Cli, InclinationIsRecorded) {
  const std::string dir = test_dir();
  const std::string base = "reconstruct " + std::string(NEB_SOURCE_DIR) + "/data/bipolar.png --size 32 --views 16 -q ";
  ASSERT_EQ(run(base + "--axis-angle 10 --inclination 20 --save-views " + dir + "/v.json -o " + dir + "/i.nrrd").status, 0);
  EXPECT_EQ(read_volume(dir + "/i.nrrd").key("nebula3d_inclination_deg"), "20.000");
  const ViewSet set = read_views_file(dir + "/v.json");
  EXPECT_DOUBLE_EQ(set.inclination_deg, 20.0);
  EXPECT_DOUBLE_EQ(set.axis_angle_deg, 10.0);
  const double t = 10 * M_PI / 180, inc = 20 * M_PI / 180;
  const Vec3 a{-std::sin(t) * std::cos(inc), std::cos(t) * std::cos(inc), std::sin(inc)};
  for (const View& v : set.views) EXPECT_NEAR(dot(v.direction, a), -std::sin(inc), std::sin(4 * M_PI / 180) + 1e-9);
  ASSERT_EQ(run(base + "-o " + dir + "/flat.nrrd").status, 0);
  EXPECT_EQ(read_volume(dir + "/flat.nrrd").key("nebula3d_inclination_deg"), "");
  const auto bad = run(base + "--symmetry spherical --inclination 20 -o " + dir + "/s.nrrd");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.err.find("--inclination"), std::string::npos) << bad.err;
  EXPECT_NE(run(base + "--inclination 95 -o " + dir + "/s.nrrd").status, 0);
}

// `reconstruct --ensemble K` writes the mean to OUT and the luminance's std
// to OUT_std.EXT beside it, same format and grid, with K and what was
// varied in both headers (CONTRACT §8); K = 1 is the plain run, std 0.
TEST(Cli, EnsembleWritesMeanAndStd) {
  const std::string dir = test_dir();
  const std::string base = "reconstruct " + std::string(NEB_SOURCE_DIR) +
                           "/data/bipolar.png --symmetry axial --axis-angle auto --size 32 --views 16 -q ";
  ASSERT_EQ(run(base + "-o " + dir + "/plain.nrrd").status, 0);
  ASSERT_EQ(run(base + "--ensemble 1 -o " + dir + "/one.nrrd").status, 0);
  EXPECT_EQ(read_volume(dir + "/one.nrrd").data, read_volume(dir + "/plain.nrrd").data);
  const Volume zero = read_volume(dir + "/one_std.nrrd");
  EXPECT_EQ(*std::max_element(zero.data.begin(), zero.data.end()), 0.0f);
  ASSERT_EQ(run(base + "--ensemble 4 -o " + dir + "/four.nrrd").status, 0);
  const Volume mean = read_volume(dir + "/four.nrrd"), sd = read_volume(dir + "/four_std.nrrd");  // K = 4
  EXPECT_EQ(sd.geometry, mean.geometry);
  EXPECT_EQ(sd.channels, 1);
  EXPECT_GT(*std::max_element(sd.data.begin(), sd.data.end()), 0.0f);
  for (const Volume* v : {&mean, &sd}) {
    EXPECT_EQ(v->key("nebula3d_ensemble"), "4");
    EXPECT_NE(v->key("nebula3d_ensemble_varied").find("seed"), std::string::npos);
  }
  // The memory check counts the ensemble's accumulators beside each member:
  // its mean and the luminance's mean and sum of squares, 96³ × (1 + 2)
  // floats = 10.1 MiB more than one run for this grey photograph.
  auto estimate = [&](const std::string& extra) {
    const auto r = run("reconstruct " + std::string(NEB_SOURCE_DIR) + "/data/bipolar.png --symmetry axial "
                       "--axis-angle auto --size 96 --views 16 -q -o " + dir + "/big.nrrd" + extra,
                       "NEB_TEST_AVAILABLE_MIB=1 ");
    EXPECT_NE(r.status, 0);
    const auto at = r.err.find("the reconstruction needs about ");
    EXPECT_NE(at, std::string::npos) << r.err;
    return at == std::string::npos ? 0.0 : std::atof(r.err.c_str() + at + 30);
  };
  EXPECT_NEAR(estimate(" --ensemble 2") - estimate(""), 96.0 * 96 * 96 * 3 * 4 / 1048576, 1.0);
  EXPECT_FALSE(std::filesystem::exists(dir + "/big.nrrd"));
  // compare reports the std against the mean; render --uncertainty tints
  // the render where it is large, and needs the std.
  ASSERT_EQ(run("compare " + std::string(NEB_SOURCE_DIR) + "/data/bipolar.png " + dir + "/four.nrrd -o " + dir +
                "/sheet.png --json " + dir + "/c.json")
                .status,
            0);
  const nlohmann::json c = nlohmann::json::parse(std::ifstream(dir + "/c.json"));
  EXPECT_EQ(c.value("ensemble", 0), 4);
  EXPECT_GT(c.value("ensemble_relative_std_p90", 0.0), c.value("ensemble_relative_std_mean", 1.0) * 0.999);
  EXPECT_GT(c.value("ensemble_relative_std_mean", 0.0), 0.0);
  ASSERT_EQ(run("render " + dir + "/four.nrrd --uncertainty --azimuth 90 -o " + dir + "/u.png").status, 0);
  ASSERT_EQ(run("render " + dir + "/four.nrrd --azimuth 90 -o " + dir + "/plain.png").status, 0);
  const Image tinted = read_image(dir + "/u.png", {true}), plain = read_image(dir + "/plain.png", {true});
  const auto magenta = [](const Image& img) {  // red and blue over green; 0 for grey
    double m = 0;
    for (std::size_t p = 0; img.channels == 3 && p < img.data.size() / 3; ++p)
      m += img.data[3 * p] + img.data[3 * p + 2] - 2 * img.data[3 * p + 1];
    return m;
  };
  EXPECT_GT(magenta(tinted), magenta(plain) + 0.01 * tinted.width * tinted.height);
  const auto no_std = run("render " + dir + "/plain.nrrd --uncertainty -o " + dir + "/none.png");
  EXPECT_NE(no_std.status, 0);
  EXPECT_NE(no_std.err.find("plain_std.nrrd"), std::string::npos) << no_std.err;
  // Nothing of the members is left behind.
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".m"), std::string::npos) << e.path();
  std::filesystem::remove(dir + "/bad.nrrd");
  const auto bad = run(base + "--ensemble -2 -o " + dir + "/bad.nrrd");
  EXPECT_NE(bad.status, 0);
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad.nrrd"));
}

// Masked pixels (issue #25): a symmetric phantom's Earth view with a hole of
// NaN on one side of the axis comes back filled from its symmetry. The
// volume's error along the hole's lines of sight is at most twice its error
// along the others; the same hole read as zeros (no mask) leaves them dark,
// many times worse (so the test can fail).
TEST(Cli, MaskedHoleIsFilledFromTheSymmetry) {
  const std::string dir = test_dir();
  const int n = 48;
  ASSERT_EQ(run("phantom bipolar --size 48 -o " + dir + "/truth.nrrd").status, 0);
  const Volume truth = read_volume(dir + "/truth.nrrd");
  const VolumeGeometry g = truth.geometry;
  const Projector earth(g, Box3::whole(g), {earth_view(n, n, 1.0)});
  auto earth_of = [&](const Volume& v) {
    Field x(g, Box3::whole(g));
    x.from_dense(v.data.data());
    Image img(n, n, 1);
    earth.forward(x, img.data.data());
    return img;
  };
  const Image clean = earth_of(truth);
  const float peak = *std::max_element(clean.data.begin(), clean.data.end());
  // A disc of radius 5 px, 9 px right of the axis and 7 px below the centre.
  std::vector<std::uint8_t> hole(std::size_t(n) * n, 0);
  Image nan_hole = clean, zero_hole = clean;
  int holes = 0;
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      if ((c - 32.5) * (c - 32.5) + (r - 30.5) * (r - 30.5) <= 25 && clean.at(c, r) > 0.05f * peak) {
        hole[std::size_t(r) * n + c] = 1;
        nan_hole.at(c, r) = std::nanf("");
        zero_hole.at(c, r) = 0;
        ++holes;
      }
  ASSERT_GT(holes, 40);
  write_fits_image(dir + "/nan.fits", nan_hole);
  write_fits_image(dir + "/zero.fits", zero_hole);
  auto errors = [&](const std::string& name, std::string* err) {
    const Result r = run("reconstruct " + dir + "/" + name + ".fits -o " + dir + "/" + name +
                         ".nrrd --symmetry axial --axis-angle 0 --centre 23.5,23.5 --crop none --size 48 "
                         "--no-background --keep-stars --views 32");
    EXPECT_EQ(r.status, 0) << r.err;
    if (err) *err = r.err;
    const Volume got = read_volume(dir + "/" + name + ".nrrd");
    double e[2] = {0, 0}, t[2] = {0, 0};
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          // Voxel (i, j, k) lies on the Earth view's pixel (i, n − 1 − j) (row 0 the top).
          const std::size_t p = std::size_t(n - 1 - j) * n + i, q = (std::size_t(k) * n + j) * n + i;
          if (clean.data[p] <= 0.05f * peak) continue;
          e[hole[p]] += std::abs(got.data[q] - truth.data[q]);
          t[hole[p]] += truth.data[q];
        }
    return std::pair{e[1] / t[1], e[0] / t[0]};  // relative error on the hole's rays, elsewhere
  };
  std::string said;
  const auto [in_hole, elsewhere] = errors("nan", &said);
  const auto [dark, rest] = errors("zero", nullptr);
  std::printf("%d masked pixels: hole error %.4f, elsewhere %.4f; unmasked zeros: %.4f, %.4f\n", holes, in_hole,
              elsewhere, dark, rest);
  EXPECT_NE(said.find("masked: " + std::to_string(holes) + " pixels"), std::string::npos) << said;
  EXPECT_LE(in_hole, 2 * elsewhere);
  EXPECT_GT(dark, 4 * rest);
}

// --mask X,Y,R masks a disc as the file's NaN pixels are masked: a broad
// blob on the nebula (a star the detector leaves, as ξ Persei beside NGC
// 1499) is then left out, and the volume holds the nebula alone. The frame
// (120 × 90, --crop none) is padded to a square; the padding's zeros stay
// weighted, so that the Earth view keeps to them (they had lost their
// weight with any mask, and the Earth view's error against its input rose).
// compare replays the recorded mask and leaves its pixels out.
TEST(Cli, MaskedDiscsGetNoWeight) {
  const std::string dir = test_dir();
  for (const bool blob : {false, true}) {
    Image img(120, 90, 3);
    for (int r = 0; r < 90; ++r)
      for (int c = 0; c < 120; ++c) {
        double v = 0.5 * std::exp(-((c - 60.0) * (c - 60.0) + (r - 45.0) * (r - 45.0)) / (2 * 14.0 * 14.0));
        if (blob) v += 0.4 * std::exp(-((c - 78.0) * (c - 78.0) + (r - 32.0) * (r - 32.0)) / (2 * 4.0 * 4.0));
        for (int ch = 0; ch < 3; ++ch) img.at(c, r, ch) = linear_to_srgb(float(v));
      }
    write_png(dir + (blob ? "/blob.png" : "/plain.png"), img, 8, true);
  }
  const std::string common = " --crop none --symmetry spherical --size 40 --views 8 --iterations 2";
  auto sum_of = [&](const std::string& name) {
    const Volume v = read_volume(dir + "/" + name + ".nrrd");
    return std::accumulate(v.data.begin(), v.data.end(), 0.0);
  };
  ASSERT_EQ(run("reconstruct " + dir + "/plain.png -o " + dir + "/plain.nrrd" + common + " -q").status, 0);
  ASSERT_EQ(run("reconstruct " + dir + "/blob.png -o " + dir + "/blob.nrrd" + common + " -q").status, 0);
  const Result masked = run("reconstruct " + dir + "/blob.png -o " + dir + "/masked.nrrd" + common +
                            " --mask '78,32,11' --save-views " + dir + "/masked_views.json");
  ASSERT_EQ(masked.status, 0) << masked.err;
  // The weights as the run used them (40 × 40 over the 120 px square: rows
  // 0–4 and 35–39 are the padding), and the disc's pixels without weight.
  const Image w = read_image(dir + "/masked_views_weights.fits");
  ASSERT_EQ(w.width, 40);
  for (const int row : {0, 4, 35, 39})
    for (const int col : {0, 20, 39}) EXPECT_EQ(w.at(col, row), 1.0f) << "padding at " << col << ", " << row;
  EXPECT_EQ(w.at(26, 15), 0.0f) << "the disc's centre, (78, 32) in the photograph";
  int in_disc = 0;
  for (int r = 0; r < 90; ++r)
    for (int c = 0; c < 120; ++c) in_disc += (c - 78) * (c - 78) + (r - 32) * (r - 32) <= 121;
  EXPECT_NE(masked.err.find("masked: " + std::to_string(in_disc) + " pixels"), std::string::npos) << masked.err;
  EXPECT_EQ(read_volume(dir + "/masked.nrrd").key("nebula3d_mask"), "78,32,11");
  const double plain = sum_of("plain"), with_blob = sum_of("blob"), without = sum_of("masked");
  ASSERT_EQ(run("compare " + dir + "/blob.png " + dir + "/masked.nrrd -o " + dir + "/masked_sheet.png --json " + dir +
                "/masked.json")
                .status,
            0);
  std::ifstream in(dir + "/masked.json");
  const double earth = nlohmann::json::parse(in).at("earth_displayed_error_input_as_reconstructed").get<double>();
  std::printf("volume sums: nebula %.2f, with the blob %.2f, the blob masked %.2f; Earth error masked %.5f\n", plain,
              with_blob, without, earth);
  EXPECT_GT(with_blob, 1.05 * plain);
  EXPECT_NEAR(without / plain, 1.0, 0.02);
  EXPECT_LT(earth, 0.002);
  // Malformed discs are refused in one line, and nothing is written.
  for (const std::string bad : {"78,32", "78,32,0", "a,b,c", "78,32,11;1,2", "32,200,5"}) {
    const Result r = run("reconstruct " + dir + "/blob.png -o " + dir + "/bad.nrrd" + common + " --mask '" + bad + "'");
    EXPECT_EQ(r.status, 1) << bad;
    EXPECT_NE(r.err.find(bad == "32,200,5" ? "holds no pixel of the 120 × 90 image" : "--mask must be X,Y,R"),
              std::string::npos)
        << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad.nrrd"));
}

// render, animate and convert refuse what cannot fit with one line naming
// the estimate, and write nothing (issue #25 item 5).
TEST(Cli, RenderAnimateConvertRefuseWhatCannotFit) {
  const std::string dir = test_dir();
  ASSERT_EQ(run("phantom ball --size 64 -o " + dir + "/ball.nrrd").status, 0);
  const std::string small = "NEB_TEST_AVAILABLE_MIB=3 ";  // the 64³ volume is 1 MiB, its fields 1.1 MiB each
  for (const std::string& cmd : {"render " + dir + "/ball.nrrd -o " + dir + "/big.png --size 2000x2000",
                                 "animate " + dir + "/ball.nrrd -o " + dir + "/frames_big/ --frames 2 --size 2000x2000",
                                 "convert " + dir + "/ball.nrrd -o " + dir + "/big.vdb"}) {
    std::filesystem::remove_all(dir + "/frames_big");
    const Result r = run(cmd, cmd.rfind("convert", 0) == 0 ? "NEB_TEST_AVAILABLE_MIB=1.5 " : small);
    EXPECT_EQ(r.status, 1) << cmd << ": " << r.err;
    EXPECT_NE(r.err.find("not enough memory"), std::string::npos) << cmd << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/big.png"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/big.vdb"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/frames_big/frame_00000.png"));
  EXPECT_EQ(run("render " + dir + "/ball.nrrd -o " + dir + "/fits.png", small).status, 0);
}

TEST(Cli, AnimationWritesTheRequestedFrames) {
  const std::string dir = test_dir();
  ASSERT_EQ(run("phantom torus --size 16 -o " + dir + "/torus.nrrd").status, 0);
  std::filesystem::remove_all(dir + "/frames");
  ASSERT_EQ(run("animate " + dir + "/torus.nrrd -o " + dir + "/frames/ --frames 7 --size 24x20 -q").status, 0);
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/frames")) n += e.path().extension() == ".png";
  EXPECT_EQ(n, 7);
  EXPECT_EQ(read_image(dir + "/frames/frame_00006.png").width, 24);
  // The comparison sheet: the photograph, the Earth view and three novel views.
  write_png(dir + "/torus_in.png", read_image(dir + "/frames/frame_00000.png"));
  ASSERT_EQ(run("compare " + dir + "/torus_in.png " + dir + "/torus.nrrd -o " + dir + "/sheet.png").status, 0);
  EXPECT_EQ(read_image(dir + "/sheet.png").width, 5 * 16);
}

// A small photograph as an 8-bit sRGB PNG: a nebula (Gaussian, σ 9 px) at
// (70, 40) of a 120 × 90 frame, and a few stars.
void write_photograph(const std::string& path) {
  Image img(120, 90, 3);
  for (int r = 0; r < 90; ++r)
    for (int c = 0; c < 120; ++c) {
      double v = 0.7 * std::exp(-((c - 70.0) * (c - 70.0) + (r - 40.0) * (r - 40.0)) / (2 * 81.0));
      for (auto [x, y] : {std::pair{15.0, 70.0}, {100.0, 12.0}, {30.0, 20.0}})
        v += 0.8 * std::exp(-((c - x) * (c - x) + (r - y) * (r - y)) / 2.4);
      for (int ch = 0; ch < 3; ++ch) img.at(c, r, ch) = linear_to_srgb(float(v));
    }
  write_png(path, img, 8, true);
}

// compare on a FITS photograph in its own units (counts, a sky of 1000,
// the nebula 40 000 high, NaN pixels on it): the displayed errors are taken
// on the photograph stretched to its white, as DS9 shows it, and leave out
// the masked pixels, so they match the same photograph given in [0, 1]
// without masks. The sRGB curve had clipped the counts to white (an error of
// about 0.3), and the masked pixels had counted as 0. A third copy has a
// bloomed star's pixels at 65 535, reconstructed with --saturation: the
// volume records the level, and compare leaves the same pixels out (they
// had counted, and set the display's white).
TEST(Cli, CompareScoresAFitsPhotographInItsOwnUnits) {
  const std::string dir = test_dir();
  Image unit(120, 90, 1), counts(120, 90, 1);
  for (int r = 0; r < 90; ++r)
    for (int c = 0; c < 120; ++c) {
      double v = 0.7 * std::exp(-((c - 70.0) * (c - 70.0) + (r - 40.0) * (r - 40.0)) / (2 * 81.0));
      v *= 1 + 0.3 * std::cos(0.5 * c) * std::sin(0.4 * r);  // texture, so that the fit is not trivial
      unit.at(c, r) = float(v);
      counts.at(c, r) = float(1000 + 40000 * v);
    }
  for (int k = 0; k < 12; ++k) counts.at(64 + k, 36 + (k % 4)) = std::nanf("");
  Image saturated = counts;
  for (int r = 44; r < 48; ++r)
    for (int c = 74; c < 78; ++c) saturated.at(c, r) = 65535;
  write_fits_image(dir + "/unit.fits", unit);
  write_fits_image(dir + "/counts.fits", counts);
  write_fits_image(dir + "/saturated.fits", saturated);
  double error[3], detail[3];
  for (int i = 0; i < 3; ++i) {
    const std::string name = i == 0 ? "unit" : i == 1 ? "counts" : "saturated";
    ASSERT_EQ(run("reconstruct " + dir + "/" + name + ".fits -o " + dir + "/" + name +
                  ".nrrd --symmetry spherical --size 32 --views 8 --iterations 2 -q" +
                  (i == 2 ? " --saturation 60000" : ""))
                  .status,
              0);
    ASSERT_EQ(run("compare " + dir + "/" + name + ".fits " + dir + "/" + name + ".nrrd -o " + dir + "/" + name +
                  "_sheet.png --json " + dir + "/" + name + ".json")
                  .status,
              0);
    std::ifstream in(dir + "/" + name + ".json");
    const nlohmann::json j = nlohmann::json::parse(in);
    error[i] = j.at("earth_displayed_error_input_as_reconstructed").get<double>();
    detail[i] = j.at("detail").get<double>();
  }
  std::printf("input as reconstructed: [0, 1] %.4f, counts %.4f, saturated %.4f; detail %.3f, %.3f, %.3f\n",
              error[0], error[1], error[2], detail[0], detail[1], detail[2]);
  EXPECT_LT(error[0], 0.05);
  EXPECT_NEAR(error[1], error[0], 0.01);
  EXPECT_NEAR(detail[1], detail[0], 0.05);
  EXPECT_NEAR(error[2], error[0], 0.01);
  EXPECT_NEAR(detail[2], detail[0], 0.05);
  EXPECT_EQ(read_volume(dir + "/saturated.nrrd").key("nebula3d_saturation"), "60000");
}

// The Earth view against the input as reconstructed is taken on the render as
// computed. Rounded to 8 bits at the render's own exposure, as a PNG stores
// it, the rounding was most of the figure, and the more so the more of the
// nebula lies far below the render's white: here a faint nebula (2.5 % of
// white) about a bright compact core. Rounded, the two scored 0.0042 and
// 0.0070; as computed, 0.0000 and 0.0001.
TEST(Cli, CompareEarthErrorIsNotThePngRounding) {
  const std::string dir = test_dir();
  double error[2];
  for (int i = 0; i < 2; ++i) {
    Image img(96, 96, 3);
    for (int r = 0; r < 96; ++r)
      for (int c = 0; c < 96; ++c) {
        const double d2 = (c - 48.0) * (c - 48.0) + (r - 47.0) * (r - 47.0);
        double v = std::exp(-d2 / (2 * 100.0)) * (1 + 0.3 * std::cos(0.5 * c) * std::sin(0.4 * r));
        v = i ? 0.025 * v + 0.9 * std::exp(-d2 / (2 * 2.25 * 2.25)) : 0.8 * v;
        for (int ch = 0; ch < 3; ++ch) img.at(c, r, ch) = linear_to_srgb(float(v));
      }
    const std::string name = dir + (i ? "/cored" : "/plain");
    write_png(name + ".png", img, 8, true);
    ASSERT_EQ(run("reconstruct " + name + ".png -o " + name + ".nrrd --symmetry spherical --size 32 --views 8 --iterations 2 -q")
                  .status,
              0);
    ASSERT_EQ(run("compare " + name + ".png " + name + ".nrrd -o " + name + "_sheet.png --json " + name + ".json").status, 0);
    std::ifstream in(name + ".json");
    error[i] = nlohmann::json::parse(in).at("earth_displayed_error_input_as_reconstructed").get<double>();
  }
  std::printf("input as reconstructed: plain %.4f, faint about a core %.4f\n", error[0], error[1]);
  EXPECT_LT(error[0], 0.002);
  EXPECT_LT(error[1], 0.002);
}

std::array<int, 4> box_of(const Volume& v) {
  std::array<int, 4> b{};
  std::istringstream in(v.key("nebula3d_input_box"));
  in >> b[0] >> b[1] >> b[2] >> b[3];
  return b;
}

TEST(Cli, PhotographFramedAndTheBoxRecorded) {
  const std::string dir = test_dir();
  write_photograph(dir + "/photo.png");
  const std::string common = " --symmetry spherical --size 16 --views 4 --iterations 2 -q";
  ASSERT_EQ(run("reconstruct " + dir + "/photo.png -o " + dir + "/auto.nrrd --log-json " + dir + "/auto.json" + common)
                .status,
            0);
  const std::array<int, 4> b = box_of(read_volume(dir + "/auto.nrrd"));
  // Square, about the nebula at (70, 40), smaller than the frame.
  EXPECT_EQ(b[2] - b[0], b[3] - b[1]);
  EXPECT_NEAR(0.5 * (b[0] + b[2]) - 0.5, 70.0, 1.0);
  EXPECT_NEAR(0.5 * (b[1] + b[3]) - 0.5, 40.0, 1.0);
  EXPECT_LT(b[2] - b[0], 90);
  EXPECT_GT(b[2] - b[0], 30);
  std::ifstream log(dir + "/auto.json");
  const nlohmann::json j = nlohmann::json::parse(log);
  EXPECT_EQ(j.at("input_box").get<std::vector<int>>(), std::vector<int>(b.begin(), b.end()));
  EXPECT_EQ(j.at("stars_removed").get<int>(), 3);
  // A given box is kept as it is; --crop none frames the whole image.
  ASSERT_EQ(run("reconstruct " + dir + "/photo.png -o " + dir + "/box.nrrd --crop 10,4,70,64" + common).status, 0);
  EXPECT_EQ(box_of(read_volume(dir + "/box.nrrd")), (std::array<int, 4>{10, 4, 70, 64}));
  ASSERT_EQ(run("reconstruct " + dir + "/photo.png -o " + dir + "/none.nrrd --crop none" + common).status, 0);
  const std::array<int, 4> w = box_of(read_volume(dir + "/none.nrrd"));
  EXPECT_LE(w[0], 0);
  EXPECT_LE(w[1], 0);
  EXPECT_GE(w[2], 120);
  EXPECT_GE(w[3], 90);
  // --size auto (the default): N is the box's side rounded up to 16, logged
  // as "size"; the solve size below it leaves a held level at N. compare
  // reports the detail kept.
  ASSERT_EQ(run("reconstruct " + dir + "/photo.png -o " + dir + "/n.nrrd --log-json " + dir + "/n.json --symmetry "
                "spherical --views 4 --iterations 2 --solve-size 16 -q").status,
            0);
  const Volume nv = read_volume(dir + "/n.nrrd");
  const std::array<int, 4> nb = box_of(nv);
  EXPECT_EQ(nv.geometry.size.x, (nb[2] - nb[0] + 15) / 16 * 16);
  std::ifstream nlog(dir + "/n.json");
  const nlohmann::json nj = nlohmann::json::parse(nlog);
  EXPECT_EQ(nj.at("size").get<int>(), nv.geometry.size.x);
  EXPECT_TRUE(nj.at("levels").back().at("hold").get<bool>());
  ASSERT_EQ(run("compare " + dir + "/photo.png " + dir + "/n.nrrd -o " + dir + "/n_sheet.png --json " + dir + "/n_fig.json").status, 0);
  std::ifstream fig(dir + "/n_fig.json");
  const nlohmann::json figures = nlohmann::json::parse(fig);
  const double detail = figures.at("detail").get<double>();
  EXPECT_GT(detail, 0.05);
  EXPECT_LT(detail, 2.0);
  // The clutter beyond the Earth view's own share outside the disc.
  const double earth_outside = figures.at("earth_outside").get<double>();
  EXPECT_GE(earth_outside, 0.0);
  EXPECT_LT(earth_outside, 1.0);
  double worst_excess = 0;
  for (const auto& view : figures.at("novel_views")) {
    const double clutter = view.at("clutter").get<double>(), excess = view.at("clutter_excess").get<double>();
    EXPECT_NEAR(excess, std::max(0.0, clutter - earth_outside), 1e-12);
    worst_excess = std::max(worst_excess, excess);
  }
  EXPECT_DOUBLE_EQ(figures.at("worst_clutter_excess").get<double>(), worst_excess);
  EXPECT_NE(run("reconstruct " + dir + "/photo.png -o " + dir + "/bad.nrrd --size huge").status, 0);
  EXPECT_NE(run("reconstruct " + dir + "/photo.png -o " + dir + "/bad.nrrd --solve-size 3").status, 0);
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad.nrrd"));
  // Short of memory (a stand-in for a small machine): --size auto steps down by 16 with a
  // message naming the sizes; an explicit --size refuses with the estimate.
  const std::string lean = "NEB_TEST_AVAILABLE_MIB=6 ";
  const auto stepped = run("reconstruct " + dir + "/photo.png -o " + dir +
                               "/lean.nrrd --symmetry spherical --views 4 --iterations 1 --solve-size 16",
                           lean);
  ASSERT_EQ(stepped.status, 0) << stepped.err;
  EXPECT_NE(stepped.err.find("size auto:"), std::string::npos) << stepped.err;
  EXPECT_LT(read_volume(dir + "/lean.nrrd").geometry.size.x, nv.geometry.size.x);
  const auto refused = run("reconstruct " + dir + "/photo.png -o " + dir +
                               "/big.nrrd --symmetry spherical --views 4 --iterations 1 --size 256",
                           lean);
  EXPECT_NE(refused.status, 0);
  EXPECT_NE(refused.err.find("not enough memory"), std::string::npos) << refused.err;
  EXPECT_FALSE(std::filesystem::exists(dir + "/big.nrrd"));
}

// Two nebulae side by side in one frame (the whole image, --crop none): the
// spherical symmetry about their common centre explains little of the
// photograph (|Bx − c|/|c| 0.94 after the inversion, against 0.15 for one
// nebula there alone: the log's `symmetry_fit`), and `reconstruct` says so
// once; the one nebula draws no warning.
TEST(Cli, SaysWhenTheSymmetryExplainsLittle) {
  const std::string dir = test_dir();
  for (const bool pair : {false, true}) {
    Image img(120, 80, 1);
    for (int r = 0; r < 80; ++r)
      for (int c = 0; c < 120; ++c) {
        for (const double x : pair ? std::vector<double>{28, 92} : std::vector<double>{60})
          img.at(c, r) += float(0.6 * std::exp(-((c - x) * (c - x) + (r - 40.0) * (r - 40.0)) / (2 * 36.0)));
      }
    const std::string name = dir + (pair ? "/pair" : "/single");
    write_png(name + ".png", img, 16);
    const Result r = run("reconstruct " + name + ".png --symmetry spherical --crop none --size 32 --iterations 0 -o " + name +
                         ".nrrd --log-json " + name + ".json");
    ASSERT_EQ(r.status, 0) << r.err;
    const std::string said = "warning: the symmetry explains little of this photograph";
    EXPECT_EQ(r.err.find(said) != std::string::npos, pair) << r.err;
    if (pair) {
      EXPECT_EQ(r.err.find(said), r.err.rfind(said)) << "said more than once";
    }
    double fit = -1;
    const nlohmann::json log = nlohmann::json::parse(std::ifstream(name + ".json"));
    for (const auto& entry : log.at("iterations"))
      if (entry.contains("symmetry_fit")) fit = entry.at("symmetry_fit").get<double>();
    EXPECT_NEAR(fit, pair ? 0.94 : 0.15, 0.02) << "the log's symmetry_fit";
  }
}

TEST(Cli, BadInputOneLineErrorNoOutput) {
  const std::string dir = test_dir();
  write_png(dir + "/blob.png", Image(8, 8, 1), 8);
  write_photograph(dir + "/photo.png");
  std::ofstream(dir + "/trunc.png") << "\x89PNG\r\n\x1a\n garbage";
  const std::string out = dir + "/never.nrrd";
  const char* cases[] = {
      "reconstruct /no/such.png -o OUT --symmetry axial",
      "reconstruct DIR/trunc.png -o OUT --symmetry axial",
      "reconstruct DIR/blob.png -o DIR/never.xyz --symmetry axial",
      "reconstruct DIR/blob.png -o OUT --symmetry axial --size 0",
      "reconstruct DIR/blob.png -o OUT --symmetry axial --views 0",
      "reconstruct DIR/blob.png -o OUT --symmetry cylindrical",
      "reconstruct DIR/blob.png -o /no/such/dir/x.nrrd --symmetry axial",
      "reconstruct DIR/blob.png -o OUT --symmetry axial --tau banana",
      "reconstruct DIR/blob.png -o OUT --symmetry axial --streak-guard -2",
      "reconstruct DIR/blob.png -o OUT --symmetry axial --bogus-flag",
      "reconstruct DIR/photo.png -o OUT --symmetry axial --crop 10,10,10,40",
      "reconstruct DIR/photo.png -o OUT --symmetry axial --crop 200,10,300,100",
      "reconstruct DIR/photo.png -o OUT --symmetry axial --crop 1,2,3",
      "reconstruct DIR/photo.png -o OUT --symmetry axial --crop tight",
      "reconstruct DIR/photo.png -o OUT --symmetry axial --crop 0,0,50,50 --centre 20,20",
      "reconstruct DIR/blob.png -o OUT --symmetry axial",
      "render DIR/ball.nrrd -o OUT.png --gamma -1",
      "project DIR/ball.nrrd --views-file /no/views.json --out-dir DIR",
      "render /no/vol.nrrd -o DIR/x.png",
  };
  for (std::string c : cases) {
    for (std::size_t p; (p = c.find("OUT")) != std::string::npos;) c.replace(p, 3, out);
    for (std::size_t p; (p = c.find("DIR")) != std::string::npos;) c.replace(p, 3, dir);
    const Result r = run(c);
    EXPECT_NE(r.status, 0) << c;
    EXPECT_FALSE(r.err.empty()) << c;
    // One error line, the last one (informational lines may precede it).
    std::string last = r.err.substr(0, r.err.size() - 1);
    last = last.substr(last.rfind('\n') == std::string::npos ? 0 : last.rfind('\n') + 1);
    EXPECT_EQ(last.rfind("nebula3d: ", 0), 0u) << c << "\n" << r.err;
    EXPECT_EQ(r.err.back(), '\n');
    std::size_t errors = 0;
    for (std::size_t p = 0; (p = r.err.find("nebula3d: ", p)) != std::string::npos; ++p) ++errors;
    EXPECT_EQ(errors, 1u) << c << "\n" << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << c;
    EXPECT_FALSE(std::filesystem::exists(out + ".png")) << c;
  }
}

TEST(Cli, InfoNamesTheBackends) {
  const std::string out = test_dir() + "/info.txt";
  ASSERT_EQ(std::system((std::string(NEB_EXE) + " info >" + out).c_str()), 0);
  std::ifstream in(out);
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("nebula3d 0."), std::string::npos) << text;
  EXPECT_NE(text.find("cpu: "), std::string::npos) << text;
  EXPECT_NE(text.find(" lanes, "), std::string::npos) << text;
  EXPECT_NE(text.find("cuda: "), std::string::npos) << text;
  EXPECT_NE(text.find("auto: "), std::string::npos) << text;
}

TEST(Cli, CudaBackendWithoutADeviceFailsAndWritesNothing) {
  const std::string info = text_of_info();
  if (info.find("cuda: compiled, ") != std::string::npos && info.find("no device") == std::string::npos)
    GTEST_SKIP() << "a CUDA device is present";
  const std::string dir = test_dir();
  write_blob(dir);
  ASSERT_EQ(run("phantom ball --size 12 -o " + dir + "/cb.nrrd").status, 0);
  std::filesystem::remove(dir + "/cb.png");
  for (const std::string& cmd :
       {"render " + dir + "/cb.nrrd -o " + dir + "/cb.png --backend cuda",
        "reconstruct " + dir + "/blob.png -o " + dir + "/cb.png.nrrd --size 12 --views 4 --backend cuda -q"}) {
    const Result r = run(cmd);
    EXPECT_EQ(r.status, 1) << cmd;
    // A CUDA build without a device, or a build without CUDA (the sanitizer builds).
    EXPECT_TRUE(r.err.find("--backend cuda: no CUDA") != std::string::npos ||
                r.err.find("--backend cuda: this build has no CUDA backend") != std::string::npos)
        << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/cb.png"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/cb.png.nrrd"));
  EXPECT_EQ(run("render " + dir + "/cb.nrrd -o " + dir + "/cb.png --backend auto").status, 0);
  EXPECT_EQ(run("render " + dir + "/cb.nrrd -o " + dir + "/cb.png --backend gpu").status, 1);
}

TEST(Cli, ConvertAndReconstructToRawvolume) {
  const std::string dir = test_dir();
  write_blob(dir);
  ASSERT_EQ(run("phantom marschner-lobb --size 14 -o " + dir + "/cv.nrrd").status, 0);
  ASSERT_EQ(run("convert " + dir + "/cv.nrrd -o " + dir + "/cv.vti").status, 0);
  ASSERT_EQ(run("convert " + dir + "/cv.vti -o " + dir + "/cv.rawvolume").status, 0);
  ASSERT_EQ(run("convert " + dir + "/cv.rawvolume -o " + dir + "/cv2.nrrd").status, 0);
  EXPECT_EQ(read_volume(dir + "/cv2.nrrd").data, read_volume(dir + "/cv.nrrd").data);
  EXPECT_TRUE(std::filesystem::exists(dir + "/cv.dictionary"));
  const Result bad = run("convert " + dir + "/cv.nrrd -o " + dir + "/cv.png");
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("unknown volume extension"), std::string::npos) << bad.err;
  ASSERT_EQ(run("reconstruct " + dir + "/blob.png -o " + dir + "/rv.rawvolume --size 12 --views 4 -q").status, 0);
  const Volume rv = read_volume(dir + "/rv.rawvolume");
  EXPECT_EQ(rv.geometry.size, (Index3{12, 12, 12}));
}

}  // namespace
}  // namespace neb
