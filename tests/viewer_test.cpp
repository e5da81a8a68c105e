// The viewer (viewer/viewer.h): the payload's quantisation, the server's
// rules (loopback only, 404 outside the page and the volume, concurrent
// requests, a bad volume gives one line and no server, SIGTERM stops it), and
// end to end in headless Chromium (software WebGL2): screenshots of the
// exported and of the served page correlate with `nebula3d render` of the
// same cameras, and a preset click changes the view. Without Chromium the
// browser tests skip with a message.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>

#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/viewer/viewer.h"
#include "test_dir.h"

namespace neb {
namespace {

const std::string kExe = NEB_EXE;
using test::test_dir;

// An asymmetric colour volume: three Gaussian blobs of different colours.
Volume test_volume() {
  const int n = 48;
  Volume v;
  v.geometry = {{n, n, n}, 1.0};
  v.channels = 3;
  v.data.assign(std::size_t(n) * n * n * 3, 0.0f);
  const double blobs[3][4] = {{8, 4, 0, 5}, {-6, -8, 5, 4}, {0, 10, -9, 3}};
  const double colour[3][3] = {{1, 0.5, 0.2}, {0.2, 0.6, 1}, {0.4, 1, 0.3}};
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        for (int b = 0; b < 3; ++b) {
          const Vec3 p = v.geometry.voxel_position(i, j, k) - Vec3{blobs[b][0], blobs[b][1], blobs[b][2]};
          const double g = std::exp(-dot(p, p) / (2 * blobs[b][3] * blobs[b][3]));
          for (int c = 0; c < 3; ++c) v.data[((std::size_t(k) * n + j) * n + i) * 3 + c] += float(g * colour[b][c]);
        }
  v.keys = {{"nebula3d_symmetry", "axial"}, {"nebula3d_axis_angle", "30.000"}, {"nebula3d_inclination_deg", "25.000"}};
  return v;
}

std::string chromium() {
  for (const char* c : {"chromium", "chromium-browser", "google-chrome"}) {
    const std::string cmd = std::string("command -v ") + c + " >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return c;
  }
  return "";
}

bool screenshot(const std::string& url, const std::string& png, int size = 192) {
  const std::string cmd = "timeout 120 " + chromium() +
                          " --headless --no-sandbox --use-angle=swiftshader --enable-unsafe-swiftshader --hide-scrollbars"
                          " --window-size=" + std::to_string(size) + "," + std::to_string(size) +
                          " --virtual-time-budget=30000 --screenshot='" + png + "' '" + url + "' >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0 && std::filesystem::exists(png);
}

// A pixel's mean of its channels (stored values).
double mean_of(const Image& im, std::size_t i) {
  double s = 0;
  const int c = std::min(im.channels, 3);
  for (int k = 0; k < c; ++k) s += im.data[i * im.channels + k];
  return s / c;
}

// How magenta a pixel is, (R + B)/2 − G: the uncertainty tint.
double magenta_of(const Image& im, std::size_t i) {
  if (im.channels < 3) return 0;
  const float* p = &im.data[i * im.channels];
  return 0.5 * (p[0] + p[2]) - p[1];
}

// Pearson correlation of two images' luminance (stored values), or of
// another per-pixel value.
double correlation(const std::string& a, const std::string& b, double (*value)(const Image&, std::size_t) = mean_of) {
  const Image x = read_image(a, {true}), y = read_image(b, {true});
  EXPECT_EQ(x.width, y.width);
  EXPECT_EQ(x.height, y.height);
  const std::size_t n = std::size_t(x.width) * x.height;
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  for (std::size_t i = 0; i < n && x.width == y.width && x.height == y.height; ++i) {
    const double p = value(x, i), q = value(y, i);
    sx += p, sy += q, sxx += p * p, syy += q * q, sxy += p * q;
  }
  const double cov = sxy - sx * sy / n, vx = sxx - sx * sx / n, vy = syy - sy * sy / n;
  return cov / std::sqrt(vx * vy);
}

// The ratio of two images' summed luminance (stored values): 1 when the page
// and `render` chose the same white. (A correlation cannot see the white: it
// is blind to a scale.)
double brightness_ratio(const std::string& a, const std::string& b) {
  const Image x = read_image(a, {true}), y = read_image(b, {true});
  double sx = 0, sy = 0;
  for (std::size_t i = 0; i < std::size_t(x.width) * x.height; ++i) sx += mean_of(x, i);
  for (std::size_t i = 0; i < std::size_t(y.width) * y.height; ++i) sy += mean_of(y, i);
  return sy > 0 ? sx / sy : 0.0;
}

std::string render_reference(const std::string& volume, const std::string& png, double az, double el, double roll,
                             int size = 192, const std::string& extra = "") {
  const std::string cmd = "'" + kExe + "' render '" + volume + "' -o '" + png + "' --azimuth " + std::to_string(az) +
                          " --elevation " + std::to_string(el) + " --roll " + std::to_string(roll) + " --size " +
                          std::to_string(size) + "x" + std::to_string(size) + extra + " 2>/dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
  return png;
}

// A running `nebula3d view`: its pid and URL.
struct Server {
  pid_t pid = 0;
  std::string url;
  FILE* out = nullptr;
  int port() const { return std::atoi(url.substr(url.rfind(':') + 1).c_str()); }
  int stop() {  // SIGTERM; the exit status
    kill(pid, SIGTERM);
    const int status = pclose(out);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
};

Server start_server(const std::string& volume, const std::string& err, const std::string& extra = "") {
  Server s;
  const std::string cmd =
      "echo $$; exec '" + kExe + "' view '" + volume + "' --no-browser --port 0" + extra + " 2>'" + err + "'";
  s.out = popen(cmd.c_str(), "r");
  char line[256] = {0};
  if (fgets(line, sizeof line, s.out)) s.pid = std::atoi(line);
  if (fgets(line, sizeof line, s.out)) s.url = line;
  while (!s.url.empty() && (s.url.back() == '\n' || s.url.back() == '\r')) s.url.pop_back();
  return s;
}

// One raw HTTP request over a plain socket to `address`:`port`: the status
// code (0: no connection) and the body.
int http_request(const std::string& address, int port, const std::string& req, std::string* body = nullptr) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(std::uint16_t(port));
  inet_pton(AF_INET, address.c_str(), &a.sin_addr);
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(fd);
    return 0;
  }
  if (write(fd, req.data(), req.size()) != ssize_t(req.size())) {
    close(fd);
    return 0;
  }
  std::string resp;
  char buf[65536];
  for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;) resp.append(buf, std::size_t(n));
  close(fd);
  const auto sp = resp.find(' ');
  if (sp == std::string::npos) return 0;
  if (body) {
    const auto e = resp.find("\r\n\r\n");
    *body = e == std::string::npos ? "" : resp.substr(e + 4);
  }
  return std::atoi(resp.c_str() + sp + 1);
}

int http_get(const std::string& address, int port, const std::string& path, std::string* body = nullptr) {
  return http_request(address, port, "GET " + path + " HTTP/1.0\r\nHost: x\r\n\r\n", body);
}

TEST(Viewer, PayloadQuantisesWithinHalfAStep) {
  const Volume v = test_volume();
  const ViewerPayload p = viewer_payload(v, "t", 16, 0);
  ASSERT_EQ(p.data.size(), v.data.size() * 2);
  for (std::size_t i = 0; i < v.data.size(); i += 97) {
    const int c = int(i % 3);
    const double lo = p.meta["min"][c], hi = p.meta["max"][c];
    const unsigned q = p.data[2 * i] | unsigned(p.data[2 * i + 1]) << 8;
    EXPECT_NEAR(lo + q * (hi - lo) / 65535.0, v.data[i], 0.5001 * (hi - lo) / 65535.0);
  }
  EXPECT_EQ(p.meta["symmetry"], "axial");
  EXPECT_DOUBLE_EQ(p.meta["axis_angle"].get<double>(), 30.0);
  EXPECT_DOUBLE_EQ(p.meta["inclination"].get<double>(), 25.0);
  // Halved until the longest edge fits: 48 → 24 → 12, the voxel 4× larger.
  const ViewerPayload s = viewer_payload(v, "t", 8, 16);
  EXPECT_EQ(s.meta["size"][0], 12);
  EXPECT_DOUBLE_EQ(s.meta["voxel_size"].get<double>(), 4.0);
  EXPECT_EQ(s.meta["downsampled_from"][0], 48);
  EXPECT_EQ(s.data.size(), std::size_t(12 * 12 * 12 * 3));
  EXPECT_EQ(base64("Man", 3), "TWFu");
  EXPECT_EQ(base64("Ma", 2), "TWE=");
  EXPECT_EQ(base64("M", 1), "TQ==");
}

TEST(Viewer, ExportedPageMatchesRenderAtThreeCameras) {
  const std::string dir = test_dir("viewer_export");
  const std::string vol = dir + "/blobs.nrrd", page = dir + "/blobs.html";
  write_volume(vol, test_volume());
  ASSERT_EQ(std::system(("'" + kExe + "' export-html '" + vol + "' -o '" + page + "' 2>/dev/null").c_str()), 0);
  std::ifstream in(page);
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(text.find("window.NEB_EMBED"), std::string::npos);
  EXPECT_EQ(text.find("http://"), std::string::npos) << "the page must need no network";
  if (chromium().empty()) GTEST_SKIP() << "no Chromium (apt-get install chromium): the browser half is skipped";
  const double cams[3][3] = {{0, 0, 0}, {60, 20, 0}, {-35, 50, 15}};
  for (const auto& c : cams) {
    const std::string tag = std::to_string(int(c[0])) + "_" + std::to_string(int(c[1]));
    const std::string shot = dir + "/shot_" + tag + ".png";
    const std::string url = "file://" + page + "#azimuth=" + std::to_string(c[0]) + "&elevation=" +
                            std::to_string(c[1]) + "&roll=" + std::to_string(c[2]) + "&ui=0";
    ASSERT_TRUE(screenshot(url, shot)) << url;
    const std::string ref = render_reference(vol, dir + "/ref_" + tag + ".png", c[0], c[1], c[2]);
    const double r = correlation(shot, ref), b = brightness_ratio(shot, ref);
    std::printf("exported page, camera %s: correlation with render %.4f, brightness ratio %.4f\n", tag.c_str(), r, b);
    EXPECT_GE(r, 0.97) << "camera " << tag;
    // The blobs' brightest channel is 1.7–2× their mean: a page whose white
    // is the mean's (render's until 2026-12-24) is 1.31× as bright, with a
    // correlation still 0.999.
    EXPECT_NEAR(b, 1.0, 0.05) << "camera " << tag;
  }
}

// The uncertainty tint (issue #26): a volume with an ensemble std beside it
// (VOLUME_std.nrrd, here large on one blob only) is shown, with
// #uncertainty=1, tinted magenta where `render --uncertainty` tints it, by the
// exported and by the served page; without the toggle there is no tint.
TEST(Viewer, UncertaintyToggleTintsAsRenderDoes) {
  const std::string dir = test_dir("viewer_uncertainty");
  const std::string vol = dir + "/blobs.nrrd", page = dir + "/blobs.html";
  const Volume v = test_volume();
  Volume sd;
  sd.geometry = v.geometry;
  sd.channels = 1;
  sd.data.assign(v.data.size() / 3, 0.0f);
  for (std::size_t i = 0; i < sd.data.size(); ++i) {
    const Vec3 p = v.geometry.voxel_position(int(i % 48), int(i / 48 % 48), int(i / (48 * 48))) - Vec3{8, 4, 0};
    sd.data[i] = float(0.15 * std::exp(-dot(p, p) / 50.0));  // u ≈ 0.5 on the first blob alone
  }
  write_volume(vol, v);
  write_volume(ensemble_std_path(vol), sd);
  const ViewerPayload p = viewer_payload(v, "t", 16, 16, &sd);
  ASSERT_EQ(p.std_data.size(), std::size_t(12 * 12 * 12 * 2)) << "the std is halved with the volume";
  const double sd_max = p.meta["std"]["max"][0];
  EXPECT_GT(sd_max, 0.5 * 0.15);
  EXPECT_LE(sd_max, 0.15);
  ASSERT_EQ(std::system(("'" + kExe + "' export-html '" + vol + "' -o '" + page + "' 2>/dev/null").c_str()), 0);
  if (chromium().empty()) GTEST_SKIP() << "no Chromium (apt-get install chromium): the browser half is skipped";
  const std::string ref = render_reference(vol, dir + "/ref.png", 60, 20, 0, 192, " --uncertainty");
  const std::string shot = dir + "/shot.png", plain = dir + "/plain.png", served = dir + "/served.png";
  ASSERT_TRUE(screenshot("file://" + page + "#azimuth=60&elevation=20&ui=0&uncertainty=1", shot));
  ASSERT_TRUE(screenshot("file://" + page + "#azimuth=60&elevation=20&ui=0", plain));
  double r_served = 1;
  if (viewer_server_available()) {
    Server s = start_server(vol, dir + "/err.txt");
    std::string body;
    EXPECT_EQ(http_get("127.0.0.1", s.port(), "/std.bin", &body), 200);
    EXPECT_EQ(body.size(), std::size_t(48 * 48 * 48 * 2));
    EXPECT_TRUE(screenshot(s.url + "#azimuth=60&elevation=20&ui=0&uncertainty=1", served));
    EXPECT_EQ(s.stop(), 0);
    r_served = correlation(served, ref, magenta_of);
  }
  const double r_page = correlation(shot, ref, magenta_of), r_lum = correlation(shot, ref);
  const Image tinted = read_image(shot, {true}), untinted = read_image(plain, {true});
  double m_tinted = 0, m_plain = 0;
  for (std::size_t i = 0; i < std::size_t(tinted.width) * tinted.height; ++i) {
    m_tinted += std::max(0.0, magenta_of(tinted, i));
    m_plain += std::max(0.0, magenta_of(untinted, i));
  }
  std::printf("uncertainty tint: magenta correlation with render --uncertainty %.4f (exported), %.4f (served); "
              "luminance %.4f; magenta with and without the toggle %.1f, %.1f\n",
              r_page, r_served, r_lum, m_tinted, m_plain);
  EXPECT_GE(r_page, 0.95);
  EXPECT_GE(r_served, 0.95);
  EXPECT_GE(r_lum, 0.97);
  EXPECT_GT(m_tinted, 3 * m_plain) << "the toggle did not tint";
}

TEST(Viewer, ServedPageMatchesRenderAndAPresetChangesTheView) {
  if (!viewer_server_available()) GTEST_SKIP() << "built without cpp-httplib";
  if (chromium().empty()) GTEST_SKIP() << "no Chromium (apt-get install chromium)";
  const std::string dir = test_dir("viewer_served");
  const std::string vol = dir + "/blobs.nrrd";
  write_volume(vol, test_volume());
  Server s = start_server(vol, dir + "/err.txt");
  ASSERT_EQ(s.url.rfind("http://127.0.0.1:", 0), 0u) << s.url;
  const std::string earth = dir + "/earth.png", side = dir + "/side.png", axis = dir + "/axis.png";
  ASSERT_TRUE(screenshot(s.url + "#ui=0", earth));
  ASSERT_TRUE(screenshot(s.url + "#azimuth=60&elevation=20&ui=0", side));
  // The preset's own click handler: the view along the axis at 30°, inclined 25°.
  ASSERT_TRUE(screenshot(s.url + "#ui=0&click=preset-axis", axis));
  EXPECT_EQ(s.stop(), 0);
  const double r_earth = correlation(earth, render_reference(vol, dir + "/ref_earth.png", 0, 0, 0));
  const double r_side = correlation(side, render_reference(vol, dir + "/ref_side.png", 60, 20, 0));
  // Along a = (−sin 30° cos 25°, cos 30° cos 25°, sin 25°): elevation
  // asin(a_y) = 51.71°, azimuth atan2(a_x, a_z) = −47.00°.
  const double r_axis = correlation(axis, render_reference(vol, dir + "/ref_axis.png", -46.997, 51.710, 0));
  const double r_moved = correlation(axis, earth);
  std::printf("served page: correlation with render %.4f (Earth), %.4f (60, 20), %.4f (axis preset); "
              "axis preset against the Earth view %.4f\n", r_earth, r_side, r_axis, r_moved);
  EXPECT_GE(r_earth, 0.97);
  EXPECT_GE(r_side, 0.97);
  EXPECT_GE(r_axis, 0.97);
  EXPECT_LT(r_moved, 0.9) << "the preset did not change the view";
}

TEST(ViewerServer, LoopbackOnlyNotFoundOutsideAndConcurrent) {
  if (!viewer_server_available()) GTEST_SKIP() << "built without cpp-httplib";
  const std::string dir = test_dir("viewer_server");
  const std::string vol = dir + "/blobs.nrrd";
  write_volume(vol, test_volume());
  Server s = start_server(vol, dir + "/err.txt");
  ASSERT_EQ(s.url.rfind("http://127.0.0.1:", 0), 0u) << s.url;
  const int port = s.port();
  std::string body;
  EXPECT_EQ(http_get("127.0.0.1", port, "/", &body), 200);
  EXPECT_NE(body.find("<canvas"), std::string::npos);
  EXPECT_EQ(http_get("127.0.0.1", port, "/meta.json", &body), 200);
  EXPECT_NE(body.find("\"channels\":3"), std::string::npos);
  for (const char* p : {"/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/blobs.nrrd", "/volume.bin/..", "/nope",
                        "/photo"})
    EXPECT_EQ(http_get("127.0.0.1", port, p), 404) << p;
  // Eight clients at once, each the whole volume.
  std::vector<std::thread> clients;
  std::vector<int> status(8);
  std::vector<std::size_t> sizes(8);
  for (int i = 0; i < 8; ++i)
    clients.emplace_back([&, i] {
      std::string b;
      status[i] = http_get("127.0.0.1", port, "/volume.bin", &b);
      sizes[i] = b.size();
    });
  for (auto& t : clients) t.join();
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(status[i], 200);
    EXPECT_EQ(sizes[i], std::size_t(48 * 48 * 48 * 3 * 2));
  }
  // Not reachable on any other address of this machine.
  ifaddrs* list = nullptr;
  int others = 0;
  if (getifaddrs(&list) == 0) {
    for (ifaddrs* a = list; a; a = a->ifa_next)
      if (a->ifa_addr && a->ifa_addr->sa_family == AF_INET) {
        char ip[INET_ADDRSTRLEN];
        inet_ntop(AF_INET, &reinterpret_cast<sockaddr_in*>(a->ifa_addr)->sin_addr, ip, sizeof ip);
        if (std::string(ip).rfind("127.", 0) == 0) continue;
        ++others;
        EXPECT_EQ(http_get(ip, port, "/"), 0) << "reachable on " << ip;
      }
    freeifaddrs(list);
  }
  if (others == 0) std::printf("note: no non-loopback IPv4 address here to check the binding against\n");
  EXPECT_EQ(s.stop(), 0);  // SIGTERM stops it cleanly
}

// The server's bounds (server_routes.h): oversized requests get a 4xx, and
// more clients than the pool and its queue hold are all served in turn.
TEST(ViewerServer, OversizedRequestsGet4xxAndManyClientsAreServed) {
  if (!viewer_server_available()) GTEST_SKIP() << "built without cpp-httplib";
  const std::string dir = test_dir("viewer_limits");
  const std::string vol = dir + "/blobs.nrrd";
  write_volume(vol, test_volume());
  // --watch: the watcher thread runs beside the pool (ThreadSanitizer sees both).
  Server s = start_server(vol, dir + "/err.txt", " --watch");
  const int port = s.port();
  EXPECT_EQ(http_get("127.0.0.1", port, "/" + std::string(10000, 'a')), 414);
  const std::string body(100000, 'x');
  EXPECT_EQ(http_request("127.0.0.1", port,
                         "POST /meta.json HTTP/1.0\r\nHost: x\r\nContent-Length: 100000\r\n\r\n" + body),
            413);
  EXPECT_EQ(http_request("127.0.0.1", port, "GET / HTTP/1.0\r\nX-Big: " + std::string(10000, 'h') + "\r\n\r\n") / 100,
            4);
  std::vector<std::thread> clients;
  std::vector<int> status(60);
  for (int i = 0; i < 60; ++i)
    clients.emplace_back([&, i] { status[i] = http_get("127.0.0.1", port, "/meta.json"); });
  for (auto& t : clients) t.join();
  for (int i = 0; i < 60; ++i) EXPECT_EQ(status[i], 200) << "client " << i;
  EXPECT_EQ(s.stop(), 0);
}

TEST(ViewerServer, BadVolumeGivesOneLineAndNoServer) {
  if (!viewer_server_available()) GTEST_SKIP() << "built without cpp-httplib";
  const std::string dir = test_dir("viewer_bad");
  {
    std::ofstream(dir + "/corrupt.nrrd") << "NRRD0004\ntype: float\nsizes: 4 4\n\n";
  }
  for (const std::string& v : {dir + "/missing.nrrd", dir + "/corrupt.nrrd"}) {
    Server s = start_server(v, dir + "/err.txt");
    EXPECT_TRUE(s.url.empty()) << "a server started for " << v;
    EXPECT_NE(s.stop(), 0);
    std::ifstream e(dir + "/err.txt");
    std::string first, rest;
    std::getline(e, first);
    EXPECT_FALSE(first.empty());
    EXPECT_FALSE(std::getline(e, rest)) << "more than one line: " << rest;
  }
}

}  // namespace
}  // namespace neb
