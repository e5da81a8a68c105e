#include "nebula3d/photo/stars.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <queue>
#include <tuple>
#include <utility>

#include <opencv2/imgproc.hpp>

#include "nebula3d/core/statistics.h"
#include "nebula3d/photo/prepare.h"

namespace neb {

namespace {

constexpr double kPi = 3.14159265358979323846;

float bilinear(const cv::Mat& m, double x, double y) {
  x = std::clamp(x, 0.0, m.cols - 1.001);
  y = std::clamp(y, 0.0, m.rows - 1.001);
  const int c = int(x), r = int(y);
  const float fx = float(x - c), fy = float(y - r);
  const float a = m.at<float>(r, c), b = m.at<float>(r, c + 1), d = m.at<float>(r + 1, c), e = m.at<float>(r + 1, c + 1);
  return (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * d + fx * e);
}

// m at 32 points on the ring of radius rho about (x, y).
std::vector<float> ring(const cv::Mat& m, double x, double y, double rho) {
  std::vector<float> v(32);
  for (int k = 0; k < 32; ++k) v[k] = bilinear(m, x + rho * std::cos(2 * kPi * k / 32), y + rho * std::sin(2 * kPi * k / 32));
  return v;
}

float ring_median(const cv::Mat& m, double x, double y, double rho) { return float(median_of(ring(m, x, y, rho))); }

cv::Mat top_hat(const cv::Mat& lum, double fwhm) {
  const int r = std::max(3, int(std::ceil(3 * fwhm)));
  const cv::Mat disc = cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * r + 1, 2 * r + 1});
  cv::Mat t;
  cv::morphologyEx(lum, t, cv::MORPH_TOPHAT, disc);
  return t;
}

// The level of thin elongated structure under each pixel: the largest of
// the openings by line segments of 2r + 1 pixels (r = 3 FWHM, the top-hat's
// radius) at 8 orientations. A star is shorter than the segments in every
// direction, so this is the sky or the smooth nebula about it; a knot on a
// filament or a thin rim keeps the filament's level along it, which the
// top-hat's disc (wider than the rim) does not (test: pipeline_test
// Stars.KnotsOnAThinRingKept).
cv::Mat ridge_level(const cv::Mat& lum, double fwhm) {
  const int r = std::max(3, int(std::ceil(3 * fwhm)));
  cv::Mat best;
  for (int k = 0; k < 8; ++k) {
    cv::Mat line = cv::Mat::zeros(2 * r + 1, 2 * r + 1, CV_8U);
    const double a = kPi * k / 8;
    cv::line(line, {int(std::lround(r - r * std::cos(a))), int(std::lround(r - r * std::sin(a)))},
             {int(std::lround(r + r * std::cos(a))), int(std::lround(r + r * std::sin(a)))}, cv::Scalar(1));
    cv::Mat o;
    cv::morphologyEx(lum, o, cv::MORPH_OPEN, line);
    best = k == 0 ? o : cv::max(best, o);
  }
  return best;
}

// Half-maximum radius of T about a peak in each of 16 directions (walked in
// quarter pixels, at most `limit`).
std::vector<float> half_widths(const cv::Mat& t, int x, int y, double limit) {
  const float half = 0.5f * t.at<float>(y, x);
  std::vector<float> out(16, float(limit));
  for (int d = 0; d < 16; ++d) {
    const double dx = std::cos(2 * kPi * d / 16), dy = std::sin(2 * kPi * d / 16);
    for (double s = 0.25; s <= limit; s += 0.25)
      if (bilinear(t, x + s * dx, y + s * dy) < half) {
        out[d] = float(s);
        break;
      }
  }
  return out;
}

}  // namespace

namespace {

// Noise: the top-hat's RMS about zero after 3σ clipping (stars are sparse;
// the top-hat of noise is skewed, so its MAD would understate it), at least
// one 8-bit step.
double noise_of(const cv::Mat& t) {
  std::vector<float> v(t.begin<float>(), t.end<float>());
  double rms = 0;
  for (int round = 0; round < 5 && !v.empty(); ++round) {
    double s2 = 0;
    for (float x : v) s2 += double(x) * x;
    const double next = std::sqrt(s2 / v.size());
    std::vector<float> kept;
    for (float x : v)
      if (x <= 3 * next) kept.push_back(x);
    rms = next;
    if (kept.size() == v.size()) break;
    v.swap(kept);
  }
  return std::max(1.0 / 255.0, rms);
}

// One detection (detect_stars): the luminance in linear light (L) and as
// displayed (D), the top-hats and noise maps, and the footprints found so
// far. Detection runs on the luminance as displayed (sRGB-encoded, the
// 99.9th percentile white): a processed photograph's noise and its 8-bit
// steps are even there, and a star is what stands out to the eye. Fluxes
// are measured on the linear luminance.
class StarDetector {
 public:
  StarDetector(Image lum, const StarOptions& o, double white)
      : o_(o), lum_(std::move(lum)), shown_(lum_), w_(lum_.width), h_(lum_.height), white_(white) {
    for (float& v : shown_.data) v = linear_to_srgb(v / float(white));
    L_ = cv::Mat(h_, w_, CV_32F, lum_.data.data());
    D_ = cv::Mat(h_, w_, CV_32F, shown_.data.data());
    // Saturation: the linear maximum (8-bit photographs clip stars at 1).
    double lmin = 0;
    cv::minMaxLoc(L_, &lmin, &saturation_);
    // A star's clipped core is a plateau at that maximum, which is the
    // format's white or near it (a processed photograph's stars clip there;
    // stellarium's photographs peak at 0.76–1.0 of white in linear
    // luminance, and those below 0.9 have 3 or more pixels at it, or 20 or
    // more within 2 % of it). Where the maximum is below 0.9, fewer than 3
    // pixels reach it and fewer than 10 come within 2 % of it, nothing
    // clipped (clipped_ false; 9 of stellarium's 555, DSS plates and the
    // SMC's). There the brightest pixel may still be a star's unclipped
    // peak (NGC 6914's), or the nebula's own crest: the saturated tests
    // (within 5 % of the maximum; they skip the PSF's) took the noisy crest
    // of a thin synthetic shell, 5 blobs of its brightest grain, for stars
    // and filled them (its Earth view 0.36 from the photograph, 0.07 with
    // none taken). So in such an image a peak counts as saturated only
    // where it stands alone (stands_alone). Test: Stars.UnclippedCrestIsNotSaturated.
    clipped_ = saturation_ >= 0.9 || cv::countNonZero(L_ >= (1 - 1e-4) * saturation_) >= 3 ||
               cv::countNonZero(L_ >= 0.98 * saturation_) >= 10;
  }

  void run(StarField& field) {
    field_ = &field;
    field.fwhm = fwhm_ = o_.fwhm > 0 ? o_.fwhm : estimate_fwhm();
    noise_maps();
    field.noise = sigma_;
    blobs_n_ = cv::connectedComponentsWithStats(L_ >= 0.95 * saturation_, blobs_, stats_, centres_, 8, CV_32S);
    const double walk_limit = std::max(4.0, 6 * fwhm_);
    for (const auto& [peak, p] : seeds()) {
      if (taken_.at<std::uint8_t>(p.y, p.x)) continue;
      const bool saturated = L_.at<float>(p.y, p.x) >= 0.95 * saturation_ &&
                             (clipped_ || stands_alone(p));
      if (saturated && !star_like_blob(blobs_.at<int>(p.y, p.x), true)) continue;
      double shown = 0;
      if (!point_like(p, saturated, walk_limit, shown)) continue;
      // A saturated star sits at its clipped core's centroid, not at the
      // plateau pixel that sorted first; another at its linear peak (uphill).
      const cv::Point at = saturated ? cv::Point(int(std::lround(centres_.at<double>(blobs_.at<int>(p.y, p.x), 0))),
                                                 int(std::lround(centres_.at<double>(blobs_.at<int>(p.y, p.x), 1))))
                                     : uphill(p);
      add_star(at, peak, shown, saturated);
    }
    // 4. Saturated stars wider than the top-hat's disc have a flat core that
    // the top-hat misses.
    for (int k = 1; k < blobs_n_; ++k) {
      const cv::Point p(int(std::lround(centres_.at<double>(k, 0))), int(std::lround(centres_.at<double>(k, 1))));
      if (star_like_blob(k, false) && !taken_.at<std::uint8_t>(p.y, p.x) && (clipped_ || stands_alone(p)))
        add_star(p, D_.at<float>(p.y, p.x), std::sqrt(stats_.at<int>(k, cv::CC_STAT_AREA) / kPi), true);
    }
    // 5. Bright stars that do not clip. A processed photograph compresses a
    // bright star into a broad, flat core below its white: M17's orange
    // star in stellarium's 1024² image has a core of 0.64–0.88 (linear
    // luminance) where other stars clip at 1, and a half-width of 8 px
    // against a 1.5 px PSF. So it is neither saturated nor PSF-sized, and
    // stayed in the image, where every virtual camera drew it as an arc
    // through the novel views. Such a star is a round blob above half the
    // saturation, wider than a PSF-sized star and not taken by the seeds, of at most
    // 0.3 % of the image, on a surrounding that falls to under 30 % of the
    // blob's level (star_like_blob's tests at that level) nearly all round:
    // a bright knot on a planetary's rim (NGC 2022's, 94 px) has the rim
    // through its ring, whose 90th percentile is then 45 % of the knot's
    // peak, against at most 29 % for the broad stars of the Rosette, IC 434,
    // Sh2-136, M8, M17, NGC 6188, NGC 6888, NGC 6960, NGC 7000 and NGC 7380.
    // Test: Stars.BroadUnclippedCoresAreStars.
    cv::Mat bright, bright_stats, bright_centres;
    const int bright_n = cv::connectedComponentsWithStats(L_ >= 0.5 * saturation_, bright, bright_stats,
                                                          bright_centres, 8, CV_32S);
    // Wider than a PSF-sized star (0.65 FWHM + 0.5 px of radius): the seeds
    // take wider ones only when their half-width at half maximum is at most
    // 1.5 FWHM + 0.5, and a plateau's blob at half the saturation is
    // narrower than that half-width. NGC 281's bright star (plateau 0.64,
    // half-width 3.25 px against a limit of 2.75, blob 21 px) fell between
    // the two and drew arcs through the novel views.
    const double narrow = 0.65 * fwhm_ + 0.5;
    for (int k = 1; k < bright_n; ++k) {
      const int area = bright_stats.at<int>(k, cv::CC_STAT_AREA);
      const cv::Point p(int(std::lround(bright_centres.at<double>(k, 0))), int(std::lround(bright_centres.at<double>(k, 1))));
      if (area <= kPi * narrow * narrow || bright.at<int>(p.y, p.x) != k || taken_.at<std::uint8_t>(p.y, p.x)) continue;
      std::vector<float> around;
      if (!round_blob_on_dark(bright_stats, bright_centres, k, 0.5 * saturation_, false, &around) ||
          percentile_of(around, 90) > 0.4 * L_.at<float>(p.y, p.x))
        continue;
      add_star(p, D_.at<float>(p.y, p.x), std::sqrt(area / kPi), true, median_of(around));
      field.stars.back().broad = true;
    }
  }

 private:
  // An unclipped peak brighter than everything about it: the linear
  // luminance 1.5 FWHM out (2 px at least) under half the peak's over 90 % of
  // the ring. A star's unclipped core is; a noisy crest is not, since the
  // crest crosses the ring and holds about a fifth of it at nearly its level.
  bool stands_alone(cv::Point p) const {
    return percentile_of(ring(L_, p.x, p.y, std::max(2.0, 1.5 * fwhm_)), 90) < 0.5 * L_.at<float>(p.y, p.x);
  }

  // PSF scale: the half-maximum width, in linear light, of the brightest
  // unsaturated peaks on dark sky (chosen by their displayed significance;
  // not on a thin ridge either, whose maxima along it are as wide as the
  // ridge is long: ridge_level).
  double estimate_fwhm() const {
    const cv::Mat t = top_hat(D_, 2.5), tl = top_hat(L_, 2.5), rl = ridge_level(L_, 2.5);
    const double sigma = o_.noise > 0 ? o_.noise : noise_of(t);
    cv::Mat dil;
    cv::dilate(t, dil, cv::Mat());
    std::vector<std::pair<float, cv::Point>> peaks;
    for (int r = 6; r < h_ - 6; ++r)
      for (int c = 6; c < w_ - 6; ++c) {
        const float v = t.at<float>(r, c);
        if (v > 10 * sigma && v >= dil.at<float>(r, c) && L_.at<float>(r, c) < 0.95 * saturation_ &&
            std::max(L_.at<float>(r, c) - tl.at<float>(r, c), rl.at<float>(r, c)) < 0.1 * tl.at<float>(r, c))
          peaks.push_back({v, {c, r}});
      }
    std::sort(peaks.begin(), peaks.end(), [](auto& a, auto& b) { return a.first > b.first; });
    std::vector<float> widths;
    for (std::size_t i = 0; i < peaks.size() && widths.size() < 100; ++i) {
      widths.push_back(float(2 * median_of(half_widths(tl, peaks[i].second.x, peaks[i].second.y, 8))));
    }
    return widths.size() >= 3 ? std::clamp(median_of(widths), 1.2, 8.0) : 2.5;
  }

  // 1. Top-hat at the PSF scale and its noise: the global level, and a map
  // of the local one (the same clipped RMS per tile, interpolated, as Source
  // Extractor's background RMS map), so that a nebula's own texture is not
  // taken for stars.
  void noise_maps() {
    t_ = top_hat(D_, fwhm_);
    t_linear_ = top_hat(L_, fwhm_);
    ridge_ = ridge_level(L_, fwhm_);
    sigma_ = o_.noise > 0 ? o_.noise : noise_of(t_);
    const int tile = std::max(32, int(16 * fwhm_));
    const int tx = std::max(1, w_ / tile), ty = std::max(1, h_ / tile);
    cv::Mat tiles(ty, tx, CV_32F);
    for (int j = 0; j < ty; ++j)
      for (int i = 0; i < tx; ++i) {
        const cv::Rect rect(i * w_ / tx, j * h_ / ty, (i + 1) * w_ / tx - i * w_ / tx, (j + 1) * h_ / ty - j * h_ / ty);
        tiles.at<float>(j, i) = float(std::max(sigma_, noise_of(t_(rect).clone())));
      }
    cv::resize(tiles, local_, cv::Size(w_, h_), 0, 0, cv::INTER_LINEAR);
    taken_ = cv::Mat(h_, w_, CV_8U, cv::Scalar(0));
    // Where a bright star's halo and spikes may lie: top-hat structure over
    // 3σ that is at least half the light (or clipped, a star's core). A halo
    // or a spike on dark sky is nearly all top-hat; a nebula's broad texture
    // is a ripple on its own smooth level.
    halo_ = (t_ > 3 * sigma_) & ((2 * t_linear_ >= L_) | (L_ >= 0.95 * saturation_));
  }

  // The linear luminance's local maximum reached uphill from p (at most
  // 2 FWHM away, else p). The displayed luminance clips at the 99.9th
  // percentile's white, so a bright star's seed is any pixel of its flat
  // top: stars brighter than that white were placed up to a pixel or two off
  // their peaks (keep_mirror_pairs needs where they are; test:
  // Stars.MirrorPairsAreNebula).
  cv::Point uphill(cv::Point p) const {
    const cv::Point start = p;
    const int reach = int(std::ceil(2 * fwhm_));
    for (int step = 0; step <= 4 * reach; ++step) {
      cv::Point best = p;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const cv::Point q(p.x + dx, p.y + dy);
          if (q.x >= 0 && q.y >= 0 && q.x < w_ && q.y < h_ && L_.at<float>(q.y, q.x) > L_.at<float>(best.y, best.x))
            best = q;
        }
      if (best == p) break;
      p = best;
      if (std::abs(p.x - start.x) > reach || std::abs(p.y - start.y) > reach) return start;
    }
    return p;
  }

  // 2. Point-like local maxima, strongest first; plateaus and close pairs keep one.
  std::vector<std::pair<float, cv::Point>> seeds() const {
    cv::Mat dil;
    cv::dilate(t_, dil, cv::Mat());
    std::vector<std::pair<float, cv::Point>> seeds;
    for (int r = 0; r < h_; ++r)
      for (int c = 0; c < w_; ++c) {
        const float v = t_.at<float>(r, c);
        if (v > o_.sigma * local_.at<float>(r, c) && v >= dil.at<float>(r, c)) seeds.push_back({v, {c, r}});
      }
    std::sort(seeds.begin(), seeds.end(), [](auto& a, auto& b) { return a.first > b.first; });
    return seeds;
  }

  // Saturated regions are stars when they are round blobs of at most 0.3 %
  // of the image on a dark surrounding; a clipped nebula core or rim is
  // larger, elongated, or surrounded by bright nebula. A clipped core within
  // a disc of the PSF's FWHM in radius is a few pixels, whose bounding box says
  // little of its shape: NGC 7008's two bright stars beside the nebula
  // clipped 4 pixels in a 4 × 2 box and 15 in 6 × 7, under half the disc
  // test's area, and stayed in the image, where the axial inversion made
  // each a ring about the axis. A seed on such a core (`seed`) is judged by
  // its own shape tests (point_like) instead.
  bool star_like_blob(int k, bool seed) const { return round_blob_on_dark(stats_, centres_, k, saturation_, seed); }

  // The tests of star_like_blob for component k of any map of blobs above
  // `level` (connectedComponentsWithStats' stats and centroids): at most
  // 0.3 % of the image, round unless a seed's few pixels, and on a ring at
  // 2.5 radii + 2 px whose median is at most 30 % of `level`. `around`, if
  // given, receives that ring (when the size tests pass).
  bool round_blob_on_dark(const cv::Mat& stats, const cv::Mat& centres, int k, double level, bool seed,
                          std::vector<float>* around = nullptr) const {
    const int area = stats.at<int>(k, cv::CC_STAT_AREA);
    const int side = std::max(stats.at<int>(k, cv::CC_STAT_WIDTH), stats.at<int>(k, cv::CC_STAT_HEIGHT));
    const bool small = area <= kPi * fwhm_ * fwhm_;
    if (area > 0.003 * w_ * h_ || (!(seed && small) && area < 0.5 * kPi * 0.25 * side * side)) return false;
    std::vector<float> r = ring(L_, centres.at<double>(k, 0), centres.at<double>(k, 1), 2.5 * std::sqrt(area / kPi) + 2);
    const bool dark = float(median_of(r)) <= 0.3 * level;
    if (around) *around = std::move(r);
    return dark;
  }

  // The shape tests of a seed; `shown` gets its displayed half-width.
  bool point_like(cv::Point p, bool saturated, double walk_limit, double& shown) const {
    // The shape tests run in linear light, where an unsaturated star has the
    // PSF's width whatever its brightness (displayed, brighter stars look
    // wider): round (spikes or a close companion may break 6 of 16
    // directions, 8 for saturated stars), PSF-sized, and falling off. A
    // filament or a broad, low-contrast knot is nebula.
    const float linear_peak = t_linear_.at<float>(p.y, p.x);
    const auto hw = half_widths(t_linear_, p.x, p.y, walk_limit);
    const double med_hw = median_of(hw);
    int round = 0;
    for (double x : hw) round += x <= 2 * med_hw + 0.5 && x >= 0.5 * med_hw - 0.5;
    if (round < (saturated ? 8 : 10)) return false;
    // Wider than the PSF (processed photographs widen bright stars) only on
    // dark sky (5× what lies under it), where no nebula's knot is.
    const float under = std::max(L_.at<float>(p.y, p.x) - linear_peak, ridge_.at<float>(p.y, p.x));
    // PSF-sized ones must add a quarter to it: fainter ones on a bright
    // nebula hardly show, and the nebula's own fine knots do not.
    if (!saturated && linear_peak < 0.25 * under) return false;
    if (!saturated && med_hw > 0.65 * fwhm_ + 0.5 && (med_hw > 1.5 * fwhm_ + 0.5 || linear_peak < 5 * under)) return false;
    // Isolated: the top-hat on a ring at 3 half-widths is low all round. A
    // ridge crossing the ring (a filament, a nebula's sharp rim) fills only
    // a minority of it, so the median alone passes a knot on a rim as a star
    // (IC 418 in stellarium's 256² image lost five rim knots to discs of
    // nebula-interior colour). On bright nebula (more than 8 % of white
    // under the peak), where such knots are, 90 % of the ring must be low;
    // on dark sky the median, so that a star beside another still counts.
    const double reach = std::max(2.0, 3 * med_hw);
    const std::vector<float> around = ring(t_linear_, p.x, p.y, reach);
    if ((under > 0.08 * white_ ? percentile_of(around, 90) : median_of(around)) > 0.25 * linear_peak) return false;
    if (!saturated && outshone(p, reach)) return false;
    // Compact as displayed too: a peak of fine structure on a broad bright
    // feature is narrow in linear light and broad once displayed.
    shown = median_of(half_widths(t_, p.x, p.y, walk_limit));
    return saturated || shown <= 2 * fwhm_ + 2;
  }

  // Whether nebula within `reach` of the peak is twice as bright (linear
  // luminance) as the peak itself. A star adds to what lies under it, so it
  // is the brightest thing about it but for other stars (those found
  // already, brighter first, are left out). A bump on the dark fringe just
  // outside a bright rim is not: IC 418's rim ends in stellarium's 256² image
  // had two (linear luminance 0.042 and 0.013, the rim 0.3–1 within 3 px);
  // their footprints took the rim's edge, whose fill spread the rim's colour
  // over the dark sky as two discs in every view (issue #23 item 3).
  // Test: Stars.BumpsBesideABrightEdgeKept.
  bool outshone(cv::Point p, double reach) const {
    const float limit = 2 * L_.at<float>(p.y, p.x);
    const int r = int(std::ceil(reach));
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const int x = p.x + dx, y = p.y + dy;
        if (x < 0 || y < 0 || x >= w_ || y >= h_ || dx * dx + dy * dy > reach * reach) continue;
        if (!taken_.at<std::uint8_t>(y, x) && L_.at<float>(y, x) > limit) return true;
      }
    return false;
  }

  // A bright star's halo and spikes within rr of p (a (2rr+1)² window):
  // the halo pixels (halo_) that a path from the disc of `core` radius
  // reaches without climbing, every pixel on it at most 2σ over the lowest
  // before it (displayed luminance; a priority flood, highest running minimum
  // first). A halo and its spikes fall away from the star all along; a
  // nebula's filaments rise again from the troughs between them. Connected
  // structure alone took NGC 6751's radial filaments (128² image, FWHM
  // 1.5 px, so most of its texture is narrower than the top-hat's disc) for
  // two clipped knots' spikes, and NGC 6905 whole (22 px, on a black sky
  // where all of its top-hat stands over 3σ) for a star's above it.
  // Test: Stars.NebulaBesideASaturatedStarIsNotItsSpikes.
  cv::Mat spikes_from(cv::Point p, double core, int rr) const {
    const int side = 2 * rr + 1;
    cv::Mat reached(side, side, CV_8U, cv::Scalar(0));
    std::priority_queue<std::tuple<float, int, int>> open;  // (running minimum, x, y) in the window
    const auto offer = [&](int wx, int wy, float low) {
      const int x = p.x + wx - rr, y = p.y + wy - rr;
      if ((wx - rr) * (wx - rr) + (wy - rr) * (wy - rr) > rr * rr || x < 0 || y < 0 || x >= w_ || y >= h_) return;
      if (reached.at<std::uint8_t>(wy, wx) || !halo_.at<std::uint8_t>(y, x)) return;
      const float v = D_.at<float>(y, x);
      if (v > low + 2 * sigma_) return;
      reached.at<std::uint8_t>(wy, wx) = 1;
      open.push({std::min(low, v), wx, wy});
    };
    const int c = int(std::ceil(core));
    for (int dy = -c; dy <= c; ++dy)
      for (int dx = -c; dx <= c; ++dx)
        if (dx * dx + dy * dy <= core * core) offer(rr + dx, rr + dy, 1e30f);
    while (!open.empty()) {
      const auto [low, wx, wy] = open.top();
      open.pop();
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) offer(wx + dx, wy + dy, low);
    }
    return reached;
  }

  // 3. Footprint: out to where the displayed profile has come down to the
  // local sky (the ring median far out) within max(2σ, 2 %), or has
  // flattened onto the nebula under the star. Unsaturated stars are
  // PSF-shaped: 2 % of the peak is reached at 2.4 half-widths for a
  // Gaussian, so their footprint stays within 3 displayed half-widths.
  // `under`: the level about a saturated star, where it is not what the
  // top-hat leaves (a broad core is wider than its disc); < 0: that.
  void add_star(cv::Point p, double peak, double core, bool saturated, double under = -1) {
    StarField& field = *field_;
    const double fwhm = fwhm_, sigma = sigma_;
    const int w = w_, h = h_;
    double r_max = saturated ? std::max(6.0, std::min(10 * fwhm + 4 * core, 0.06 * std::max(w, h)))
                             : 3 * core + 1;
    float sky = ring_median(D_, p.x, p.y, r_max);
    const double level = std::max(2 * sigma, 0.02);
    // A saturated star's halo on dark sky falls by a third every 2 px in
    // linear light all the way down (M58's spiked star, 512²: 0.22 at 8 px,
    // 0.021 at 20, 0.0065 at 30 over a sky of 0.0045). As displayed it is
    // clipped at the white out to 5 px and then falls by under 15 % per
    // 1.5 px (the sRGB curve flattens it), so the displayed test stopped at
    // 6.6 px and left a disc 40 px across, a shell in every novel view.
    // There the profile must look flat in linear light too
    // (Stars.HaloOfABrightStarOnDarkSkyGoesDownToTheSky, docs/gallery.md
    // "A bright star's halo on dark sky").
    // A star's halo is round; a galaxy's core (the Mice's, an elliptical's in
    // the Virgo cluster) and a reflection nebula about its star (NGC 6726)
    // also fall all the way in linear light, but unevenly about the peak:
    // the halo is followed while the faintest of its ring's eight 45°
    // sectors (their medians, so that spikes do not count) keeps half the
    // brightest's excess over the sky, less the faintest step seen (the
    // displayed `level` over the sky, in linear light: where the halo is
    // that faint, noise and faint stars decide the sectors). Stars' halos
    // keep 0.5–0.9 out to 20 px; those three fall below it within 4–12 px.
    // Where the ring stops being round beyond the point at which the
    // displayed test alone would have stopped, the footprint ends there.
    float sky_linear = ring_median(L_, p.x, p.y, r_max);
    // Whether the linear ring v (32 samples) is round about a sky of
    // `shown` as displayed and `linear` in linear light.
    const auto round = [&](const std::vector<float>& v, float shown, float linear) {
      const float slack = float(white_) * (srgb_to_linear(float(shown + level)) - srgb_to_linear(shown));
      float lo = 1e30f, hi = -1e30f;
      for (int k = 0; k < 32; k += 4) {
        std::array<float, 4> sector{v[k], v[k + 1], v[k + 2], v[k + 3]};
        std::sort(sector.begin(), sector.end());
        const float m = 0.5f * (sector[1] + sector[2]) - linear;
        lo = std::min(lo, m);
        hi = std::max(hi, m);
      }
      return hi > 0 && lo >= 0.5f * hi - slack;
    };
    // A halo wider than the cap: in a small image the cap (0.06 of the side)
    // may still lie on the halo of the field's brightest star. NGC 3077's
    // (256²) is clipped out to 8 px and reaches the sky only at 35 px; the
    // ring at the cap, 15 px, was at 0.13 of the saturation, so the halo
    // beyond it stayed about a fill disc at the halo's level there, a grey
    // disc in the Earth view and a smear in every novel one. The walk goes on
    // to a ring three times as far (at most 0.15 of the side) where that ring
    // is dark sky and the profile out to it is a star's halo: falling by
    // half from half the cap to the cap, and from the cap to midway by 4×
    // and by e for every 0.8 core radii (NGC 3077's star: 26× over 11.5 px
    // with an 8 px core), and round at the cap. The clipped cores of
    // elliptical galaxies fall as far but more slowly (NGC 1407, 3923, 6868:
    // 7–10× over 11.5–23 px, e-folds of 0.9–1.4 core radii), and so do the
    // rings of small stars on nebulae, which the midway ring also finds
    // lower than the far one (Barnard 72, 207, NGC 2244). Test:
    // Stars.HaloWiderThanTheCapGoesDownToTheSky.
    if (saturated && under < 0 && sky_linear >= 0.05 * saturation_) {
      const double r_far = std::min(3 * r_max, 0.15 * std::max(w, h));
      const float far_linear = ring_median(L_, p.x, p.y, r_far);
      const float inner_linear = ring_median(L_, p.x, p.y, 0.5 * r_max);
      const float mid_linear = ring_median(L_, p.x, p.y, 0.5 * (r_max + r_far));
      if (r_far > r_max && far_linear < 0.05 * saturation_ &&
          inner_linear - far_linear > 2 * (sky_linear - far_linear) && mid_linear >= far_linear &&
          sky_linear - far_linear >
              (mid_linear - far_linear) * std::max(4.0, std::exp(0.5 * (r_far - r_max) / (0.8 * core)))) {
        const float far = ring_median(D_, p.x, p.y, r_far);
        if (round(ring(L_, p.x, p.y, r_max), far, far_linear)) {
          r_max = r_far;
          sky = far;
          sky_linear = far_linear;
        }
      }
    }
    bool halo_on_dark = saturated && under < 0 && sky_linear < 0.05 * saturation_;
    double radius = r_max;
    bool faded = false, past_flat = false;  // the halo followed down to dark sky; past the displayed stop
    for (double rho = std::max(1.0, core); rho <= r_max; rho += 0.5) {
      // A star's profile falls faster and faster; the nebula's slope under
      // it falls by a small fraction over 1.5 pixels.
      const float here = ring_median(D_, p.x, p.y, rho), next = ring_median(D_, p.x, p.y, rho + 1.5);
      if (here - sky < level) {
        radius = rho;
        faded = faded || halo_on_dark;
        break;
      }
      bool flat = here - next < std::max(0.5 * sigma, 0.15 * (here - sky));
      // The linear ring, while the halo is followed on dark sky.
      const std::vector<float> linear = halo_on_dark ? ring(L_, p.x, p.y, rho) : std::vector<float>();
      const float here_linear = halo_on_dark ? float(median_of(linear)) : 0.0f;
      if (halo_on_dark && !round(linear, sky, sky_linear)) {
        // A halo that has faded to under 0.05 of the saturation (the Coma
        // cluster's star: 0.017 at 22 px) ends on dark sky; a galaxy's core
        // or a reflection nebula is still bright there (0.18–0.40).
        halo_on_dark = false;
        faded = here_linear - sky_linear < 0.05 * saturation_;
        if (past_flat) {
          radius = rho;
          break;
        }
      }
      past_flat = past_flat || (rho >= 1.5 * core && flat);
      if (halo_on_dark) {
        const float next_linear = ring_median(L_, p.x, p.y, rho + 1.5);
        flat = flat && (here - next < 0.5 * sigma || here_linear - next_linear < 0.15 * (here_linear - sky_linear));
      }
      if (rho >= 1.5 * core && flat) {
        radius = rho;
        break;
      }
    }
    // A halo followed down to dark sky whose rim is still a displayed step
    // over the ring three footprint radii out (within 3 caps and 0.15 of
    // the side), where the sky is dark (under 0.5 % of the saturation in
    // linear light): the Antennae's field star (512²) stops at 19 px, where
    // its ring is 0.08 as displayed, and reaches the sky only at 45 px.
    // Beyond the footprint it is taken off by subtract_halos. The far rings
    // of the Antennae's, M58's and the Cat's Eye's stars are at 0.0001,
    // 0.0014 and 0.0026; on nebulae and in dense star fields (IC 10, the
    // Pleiades, Sh2-263, RCW 49) at 0.007–0.05, where a ring's fall is the
    // field's as much as the star's, and the fills came out darker than
    // what is about them.
    double halo = 0;
    if (faded) {
      const double r_far = std::min({3 * r_max, 0.15 * std::max(w, h), 3 * (radius + 1)});
      if (r_far > radius + 3 && ring_median(L_, p.x, p.y, r_far) < 0.005 * saturation_ &&
          ring_median(D_, p.x, p.y, radius) - ring_median(D_, p.x, p.y, r_far) >= level)
        halo = r_far;
    }
    radius += 1;
    if (!saturated && outshone(p, radius)) return;
    Star s;
    s.x = p.x;
    s.y = p.y;
    s.peak = peak;
    s.radius = radius;
    s.halo = halo;
    // Diffraction spikes: halo structure within 4 radii of a saturated star
    // on dark sky (on a nebula that structure is the nebula's), reached
    // from the core without climbing (spikes_from). About a broad core the
    // level is its ring's median, 2.5 radii out, where its halo still adds
    // (Sh2-136's spiked star: 0.058 of the saturation). Elsewhere it is the
    // opening at the peak, what the top-hat leaves; a halo wider than the
    // top-hat's disc leaves itself there (M58's star: 0.3 of the
    // saturation), so a halo followed down to a dark sky is on dark sky too.
    const bool dark = under < 0 ? L_.at<float>(p.y, p.x) - t_linear_.at<float>(p.y, p.x) < 0.05 * saturation_ ||
                                      faded
                                : under < 0.1 * saturation_;
    const bool spikes = saturated && dark;
    const double reach = spikes ? 4 * radius : radius;
    const int rr = int(std::ceil(reach));
    const cv::Mat spike = spikes ? spikes_from(p, radius, rr) : cv::Mat();
    for (int dy = -rr; dy <= rr; ++dy)
      for (int dx = -rr; dx <= rr; ++dx) {
        const int x = p.x + dx, y = p.y + dy;
        if (x < 0 || y < 0 || x >= w || y >= h) continue;
        const bool in_disc = dx * dx + dy * dy <= radius * radius;
        const bool in_spike = spikes && spike.at<std::uint8_t>(dy + rr, dx + rr);
        if (in_disc || in_spike) {
          int& m = field.owner[std::size_t(y) * w + x];
          if (!m) {
            s.flux += t_linear_.at<float>(y, x);
            m = int(field.stars.size()) + 1;
          }
          taken_.at<std::uint8_t>(y, x) = 1;
        }
      }
    field.stars.push_back(s);
  }

  const StarOptions& o_;
  Image lum_, shown_;  // before the Mats that wrap their pixels
  const int w_, h_;
  const double white_;
  cv::Mat L_, D_;
  double saturation_ = 0, fwhm_ = 0, sigma_ = 0;
  // Whether the maximum is a clip (a saturated star's core), see above.
  bool clipped_ = true;
  cv::Mat t_, t_linear_, ridge_, local_, taken_, halo_, blobs_, stats_, centres_;
  int blobs_n_ = 0;
  StarField* field_ = nullptr;
};

// Whether (x, y) is within `radius` of the star or inside its footprint
// (keep_stars_near's test).
bool near_point(const Star& s, double x, double y, double radius) {
  const double d = std::hypot(s.x - x, s.y - y);
  return d <= radius || d <= s.radius;
}

// Keeps the stars for which keep(star) holds, renumbering the footprints.
template <class Keep>
void keep_stars_if(StarField& field, Keep keep) {
  std::vector<int> renumber(field.stars.size() + 1, 0);
  std::vector<Star> kept;
  for (std::size_t i = 0; i < field.stars.size(); ++i)
    if (keep(field.stars[i])) {
      kept.push_back(field.stars[i]);
      renumber[i + 1] = int(kept.size());
    }
  for (int& o : field.owner) o = renumber[o];
  field.stars.swap(kept);
}

// Whether a detection's light above its surroundings is line emission
// rather than a star's continuum (issue #23 item 1): its excess per channel
// over the median of a ring just outside its footprint, over its core and
// at its brightest pixel.
// A star is broadband: from the hottest to a reddened giant (R > G > B,
// G/B ≥ 2), its green excess is never small beside both of the others. An
// Hα + [N II] knot is red with G ≈ B (NGC 7009's ansae: 0.78 / 0.18 / 0.14).
// [O III] knots (green–blue, little red) are not told apart: processed
// photographs render many stars cyan (NGC 2346's field stars are 0.0 /
// 0.05 / 0.06), and kept, such stars drew lines through the novel views.
// The test needs an excess of 0.04 (linear, white 1) in some channel, where
// the colours are well above an 8-bit photograph's steps.
bool line_dominated(const Image& img, const Star& s) {
  const double core = std::max(1.5, 0.5 * s.radius), outside = s.radius + 1;
  // The brightest pixel within 1 px of the peak (summed channels).
  const auto total = [&](int x, int y) { return img.at(x, y, 0) + img.at(x, y, 1) + img.at(x, y, 2); };
  int px = int(s.x), py = int(s.y);
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx) {
      const int x = int(s.x) + dx, y = int(s.y) + dy;
      if (x >= 0 && y >= 0 && x < img.width && y < img.height && total(x, y) > total(px, py)) {
        px = x;
        py = y;
      }
    }
  double excess[3], at_peak[3];
  for (int c = 0; c < 3; ++c) {
    double sum = 0;
    int n = 0;
    const int r = int(std::ceil(core));
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        const int x = int(s.x) + dx, y = int(s.y) + dy;
        if (x < 0 || y < 0 || x >= img.width || y >= img.height || dx * dx + dy * dy > core * core) continue;
        sum += img.at(x, y, c);
        ++n;
      }
    std::vector<float> around(32);
    for (int k = 0; k < 32; ++k) {
      const int x = std::clamp(int(std::lround(s.x + outside * std::cos(2 * kPi * k / 32))), 0, img.width - 1);
      const int y = std::clamp(int(std::lround(s.y + outside * std::sin(2 * kPi * k / 32))), 0, img.height - 1);
      around[std::size_t(k)] = img.at(x, y, c);
    }
    const double sky = median_of(around);
    excess[c] = std::max(0.0, (n ? sum / n : 0.0) - sky);
    at_peak[c] = std::max(0.0, img.at(px, py, c) - sky);
  }
  const double r = excess[0], g = excess[1], b = excess[2];
  if (std::max({r, g, b}) < 0.04) return false;
  // The brightest pixel must not be broadband either (green at least half
  // of red): a bright star on red nebula has red wings (the PSF is wider in
  // red, and the ring's red median falls short of the nebula under it), so
  // the core's mean can pass as Hα while its clipped peak is white (NGC
  // 6894's field: 0.21 / 0.07 / 0.03 over the core, 0.94 / 1.00 / 0.72 at
  // the peak; kept, it drew a line through every novel view). Knots' peaks
  // keep their red: NGC 6302's and M27's have green at 0.16–0.45 of red.
  // Test: Stars.EmissionKnotsKeptByTheirColour.
  return r >= 3 * std::max(g, b) && g <= 2 * b + 0.01 && at_peak[1] < 0.5 * at_peak[0];
}

}  // namespace

std::vector<std::uint8_t> spike_mask(const Image& img, const Star& star, double fwhm) {
  std::vector<std::uint8_t> mask(std::size_t(img.width) * img.height, 0);
  Image lum = luminance(img);
  cv::Mat L(lum.height, lum.width, CV_32F, lum.data.data());
  const double white = percentile_of(lum.data, 99.9);
  // Only a bright star diffracts visibly.
  if (!(white > 0) || L.at<float>(int(star.y), int(star.x)) < 0.5 * white) return mask;
  // The arms are as narrow as the point-spread function: the top-hat at its
  // scale keeps them and drops the nebula's broader structure under them.
  const cv::Mat t = top_hat(L, std::max(1.5, fwhm));
  const double sigma = noise_of(t);
  // The core: out to where the ring median falls to half the centre's value
  // (the footprint reaches further, over the halo, and holds the spikes'
  // roots).
  const float centre = bilinear(L, star.x, star.y);
  double core = 1;
  while (core < star.radius && ring_median(L, star.x, star.y, core) >= 0.5 * centre) core += 0.5;
  core += 1;
  const double r0 = core + 1, r1 = r0 + std::max(6.0, 6 * fwhm);
  // The angular profile just outside the core: per half-degree, the median
  // of the top-hat over [r0, r1] along that direction.
  const int m = 720;
  std::vector<float> profile(m);
  for (int k = 0; k < m; ++k) {
    const double phi = 2 * kPi * k / m;
    std::vector<float> along;
    for (double rho = r0; rho <= r1; rho += 1)
      along.push_back(bilinear(t, star.x + rho * std::cos(phi), star.y - rho * std::sin(phi)));
    profile[std::size_t(k)] = float(median_of(along));
  }
  const double level = median_of(profile);
  const double spread = mad_sigma_of(profile, level);
  const double threshold = std::max(level + 8 * spread, 3 * sigma);
  const auto at = [&](int k) { return profile[std::size_t(((k % m) + m) % m)]; };
  std::vector<int> peaks;
  for (int k = 0; k < m; ++k)
    if (at(k) >= threshold && at(k) >= at(k - 1) && at(k) > at(k + 1)) peaks.push_back(k);
  const auto peak_near = [&](int k, int tolerance) {
    for (int p : peaks) {
      const int d = std::abs(((p - k) % m + m + m / 2) % m - m / 2);
      if (d <= tolerance) return true;
    }
    return false;
  };
  // Diffraction by a four-vane spider: two opposite pairs, perpendicular
  // (within 3°). A nebula's own radial features do not form that cross.
  std::vector<int> arms;
  for (int p : peaks)
    if (peak_near(p + m / 2, 6) && peak_near(p + m / 4, 6) && peak_near(p - m / 4, 6)) arms.push_back(p);
  if (arms.size() < 4) return mask;
  const double width = std::max(2.0, fwhm + 0.5);  // the arms' wings too
  for (int p : arms) {
    const double phi = 2 * kPi * p / m, dx = std::cos(phi), dy = -std::sin(phi);
    // Out along the arm while its crest (the top-hat's largest value within
    // a pixel across), averaged over 5 px along it, stands 2σ over the
    // top-hat's noise: faint outer arms are below σ pixel by pixel.
    std::vector<float> crest;
    for (double rho = r0; rho < 0.5 * std::max(img.width, img.height); rho += 1) {
      float here = 0;
      for (double off : {-1.0, 0.0, 1.0})
        here = std::max(here, bilinear(t, star.x + rho * dx + off * dy, star.y + rho * dy - off * dx));
      crest.push_back(here);
    }
    double end = r0;
    for (std::size_t i = 0; i + 5 <= crest.size(); ++i) {
      double mean = 0;
      for (std::size_t j = i; j < i + 5; ++j) mean += crest[j] / 5;
      if (mean < 2 * sigma) break;
      end = r0 + double(i) + 4;
    }
    const int reach = int(std::ceil(end + width));
    for (int y = std::max(0, int(star.y) - reach); y <= std::min(img.height - 1, int(star.y) + reach); ++y)
      for (int x = std::max(0, int(star.x) - reach); x <= std::min(img.width - 1, int(star.x) + reach); ++x) {
        const double ox = x - star.x, oy = y - star.y, along = ox * dx + oy * dy;
        const double across = std::abs(ox * dy - oy * dx);
        if (along >= core && along <= end + 1 && across <= width) mask[std::size_t(y) * img.width + x] = 1;
      }
  }
  return mask;
}

StarField detect_stars(const Image& img, const StarOptions& o) {
  Image lum = luminance(img);
  StarField field;
  field.width = lum.width;
  field.height = lum.height;
  field.owner.assign(std::size_t(lum.width) * lum.height, 0);
  if (lum.width < 8 || lum.height < 8) return field;
  const double p999 = percentile_of(lum.data, 99.9);
  const double white = p999 > 0 ? p999 : *std::max_element(lum.data.begin(), lum.data.end());
  if (!(white > 0)) return field;
  StarDetector(std::move(lum), o, white).run(field);
  if (img.channels == 3) keep_stars_if(field, [&](const Star& s) { return !line_dominated(img, s); });
  // A broad bright core that holds a large part of the nebula's light is the
  // nebula's own: the Cat's Eye's centre (644 px, ring 0.015 of white) and
  // IC 4593's pass every test of step 5, and hold 59 % and 56 % of their
  // regions' light. A broad star on a nebula holds little of it (0.1–12 % on
  // the Rosette, IC 434 and Sh2-136: Alnitak 10 %, a star lighting its
  // reflection nebula 12 %). The region is found on the image without the
  // other stars, and a broad star's light is what its fill takes away.
  if (std::any_of(field.stars.begin(), field.stars.end(), [](const Star& s) { return s.broad; })) {
    StarField others = field, broad = field;
    keep_stars_if(others, [](const Star& s) { return !s.broad; });
    keep_stars_if(broad, [](const Star& s) { return s.broad; });
    Image starless = img;
    inpaint(starless, others.mask(), true);
    const NebulaRegion region = find_nebula(starless);
    Image filled = starless;
    inpaint(filled, broad.mask(), true);
    const Image with = luminance(starless), without = luminance(filled);
    std::vector<double> light(broad.stars.size(), 0.0);
    for (std::size_t i = 0; i < broad.owner.size(); ++i)
      if (broad.owner[i]) light[std::size_t(broad.owner[i] - 1)] += std::max(0.0f, with.data[i] - without.data[i]);
    std::size_t k = 0;
    keep_stars_if(field, [&](const Star& s) {
      if (!s.broad) return true;
      const double own = light[k++];
      const bool inside = region.mask[std::size_t(std::lround(s.y)) * img.width + std::size_t(std::lround(s.x))];
      return !inside || own <= 0.25 * region.flux;
    });
  }
  return field;
}

std::vector<std::uint8_t> StarField::mask() const {
  std::vector<std::uint8_t> m(owner.size());
  for (std::size_t i = 0; i < m.size(); ++i) m[i] = owner[i] != 0;
  return m;
}

void keep_stars_near(StarField& field, double x, double y, double radius) {
  keep_stars_if(field, [&](const Star& s) { return !near_point(s, x, y, radius); });
}

namespace {

// What a star fill replaces: the footprints and 2 px about them (a star's
// last wing). inpaint fills it, and match_texture gives it its grain.
cv::Mat fill_region(const cv::Mat& footprints) {
  cv::Mat grown;
  cv::dilate(footprints, grown, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
  return grown;
}

// The bound of a fill held under the photograph: its largest value within
// 1 px (3 × 3, per channel), so that the noise's low pixels do not pull the
// fill down.
Image fill_ceiling(const Image& photo) {
  Image ceiling = photo;
  cv::Mat all(photo.height, photo.width, CV_32FC(photo.channels), ceiling.data.data());
  cv::dilate(all, all, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3)));
  return ceiling;
}

}  // namespace

void inpaint(Image& img, const std::vector<std::uint8_t>& mask, bool under_the_image) {
  cv::Mat m(img.height, img.width, CV_8U, const_cast<std::uint8_t*>(mask.data()));
  if (cv::countNonZero(m) == 0) return;
  // The bound: the photograph's largest value within 1 px (3 × 3), so that
  // its noise's low pixels do not pull the fill down: held under the pixels
  // themselves, 11 % of the gallery's 3046 fills were more than 1σ darker
  // or lighter than the ring about them (bench/fill_check), against 0.4 %
  // unbounded and 0.2 % with this.
  const Image ceiling = under_the_image ? fill_ceiling(img) : Image();
  const cv::Mat grown = fill_region(m);
  // Multi-scale normalized convolution (Knutsson & Westin 1993): a hole's
  // pixel takes the Gaussian-weighted mean of the valid pixels around it, at
  // the finest scale whose window holds enough of them (a quarter of its
  // weight). Scales of 1.5 to 6 px are blurred directly, coarser ones on an
  // area-shrunk copy, so the cost stays a few passes over the image however
  // large or crowded the holes (cv::inpaint took 13 s per channel for the
  // 220 000 masked pixels of a globular cluster).
  cv::Mat valid(img.height, img.width, CV_32F);  // 1 outside the holes
  for (int r = 0; r < img.height; ++r)
    for (int c = 0; c < img.width; ++c) valid.at<float>(r, c) = grown.at<std::uint8_t>(r, c) ? 0.0f : 1.0f;
  const std::vector<double> scales = {1.5, 3, 6, 12, 24, 48, 96, 192};
  auto blurred = [&](const cv::Mat& src, double sigma) {
    cv::Mat out;
    if (sigma <= 6) {
      cv::GaussianBlur(src, out, cv::Size(0, 0), sigma);
      return out;
    }
    const double shrink = sigma / 3;
    cv::Mat small;
    cv::resize(src, small, cv::Size(std::max(1, int(src.cols / shrink)), std::max(1, int(src.rows / shrink))), 0, 0,
               cv::INTER_AREA);
    cv::GaussianBlur(small, small, cv::Size(0, 0), 3);
    cv::resize(small, out, src.size(), 0, 0, cv::INTER_LINEAR);
    return out;
  };
  // The valid pixels' weight at each scale, made when a channel first
  // needs it (most holes are filled at the finest scales).
  std::vector<cv::Mat> weight(scales.size());
  // The holes' pixels per 4-connected part (the stencil below couples
  // only 4-neighbours, so the parts relax independently), each by the
  // parity of row + column.
  cv::Mat part;
  const int parts = cv::connectedComponents(grown, part, 4, CV_32S);
  std::vector<std::array<std::vector<std::size_t>, 2>> holes(std::size_t(std::max(0, parts - 1)));
  std::vector<std::size_t> hole_pixels;  // all of them, in row order
  for (int r = 0; r < img.height; ++r)
    for (int c = 0; c < img.width; ++c)
      if (const int k = part.at<int>(r, c); k > 0) {
        hole_pixels.push_back(std::size_t(r) * img.width + c);
        holes[std::size_t(k - 1)][(r + c) & 1].push_back(hole_pixels.back());
      }
  for (int ch = 0; ch < img.channels; ++ch) {
    Image plane = img.channel(ch);
    cv::Mat p(img.height, img.width, CV_32F, plane.data.data());
    const cv::Mat pv = p.mul(valid);
    std::vector<std::size_t> pending = hole_pixels;  // not yet filled
    for (std::size_t l = 0; l < scales.size() && !pending.empty(); ++l) {
      if (weight[l].empty()) weight[l] = blurred(valid, scales[l]);
      const cv::Mat num = blurred(pv, scales[l]);
      const bool last = l + 1 == scales.size();
      std::size_t kept = 0;
      for (std::size_t q : pending) {
        const int r = int(q / std::size_t(img.width)), c = int(q % std::size_t(img.width));
        const float wgt = weight[l].at<float>(r, c);
        if (wgt >= 0.25f || (last && wgt > 0))
          img.at(c, r, ch) = std::max(0.0f, num.at<float>(r, c) / wgt);
        else if (last)
          img.at(c, r, ch) = 0;
        else
          pending[kept++] = q;
      }
      pending.resize(kept);
    }
    // Then relaxed to the harmonic fill (Laplace's equation inside the holes,
    // the image about them the boundary; SOR, ω 1.9, up to 300 sweeps from the
    // scales' mean). A large hole, or a crowd of stars, then follows its own
    // rim: the mean of a window as wide as the hole may hold a bright shell
    // tens of pixels away, and showed as a lighter or darker patch (issue #23
    // item 3; docs/gallery.md, "Fills").
    // Red–black ordering (a hole pixel's 4 neighbours have the other colour),
    // so that the order within a half-sweep does not matter. Each part
    // stops on its own once none of its pixels moves by 1e-6 (of a unit
    // white): small holes settle in tens of sweeps, and no longer sweep on
    // while the largest does (a 2048² galaxy cluster's 44 000 footprints
    // took 21 s of its 29 s preparation so). Large parts run their
    // half-sweeps in parallel, the others run in parallel with each other.
    // Under the image: a star only adds light, so what lies under it is no
    // brighter than the photograph there. Where a footprint reaches across
    // a nebula's edge, the harmonic fill averages the two sides and lays the
    // bright side's light over the dark sky, a lighter disc in every view
    // (IC 418's rim ends, IC 4593's rim; docs/gallery.md, "Fills under the
    // photograph"). Each update is then held at or below the photograph
    // (its largest value within 1 px): projected SOR for the obstacle
    // problem (Cryer 1971). Its solution is subharmonic, so it has no
    // maximum inside the hole. Clipping the harmonic fill afterwards instead
    // keeps the star's own wings wherever they fall below the fill, a smaller
    // bump that compare counted as a point source 29 times in the renders of
    // 32 photographs (5 with this, 4 before).
    // Tests: Stars.FillAcrossAnEdgeStaysUnderThePhotograph, Stars.EachFillSettlesOnItsOwn.
    auto update = [&](std::size_t q) {
      const int r = int(q / std::size_t(img.width)), c = int(q % std::size_t(img.width));
      float sum = 0;
      int count = 0;
      for (const auto& [dr, dc] : {std::pair{-1, 0}, std::pair{1, 0}, std::pair{0, -1}, std::pair{0, 1}})
        if (r + dr >= 0 && r + dr < img.height && c + dc >= 0 && c + dc < img.width) {
          sum += img.at(c + dc, r + dr, ch);
          ++count;
        }
      float& v = img.at(c, r, ch);
      float next = std::max(0.0f, v + 1.9f * (sum / float(count) - v));
      if (under_the_image) next = std::min(next, ceiling.at(c, r, ch));
      const float moved = std::abs(next - v);
      v = next;
      return moved;
    };
    auto relax = [&](const std::array<std::vector<std::size_t>, 2>& hole, bool parallel) {
      for (int sweep = 0; sweep < 300; ++sweep) {
        float moved = 0;
        for (const std::vector<std::size_t>& colour : hole) {
          if (!parallel) {
            for (std::size_t q : colour) moved = std::max(moved, update(q));
            continue;
          }
          const std::int64_t count_of = std::int64_t(colour.size());
#pragma omp parallel for schedule(static) reduction(max : moved)
          for (std::int64_t h = 0; h < count_of; ++h) moved = std::max(moved, update(colour[std::size_t(h)]));
        }
        if (moved < 1e-6f) break;
      }
    };
    const auto large = [](const std::array<std::vector<std::size_t>, 2>& hole) {
      return hole[0].size() + hole[1].size() >= 4096;
    };
    for (const auto& hole : holes)
      if (large(hole)) relax(hole, true);
    const std::int64_t n_holes = std::int64_t(holes.size());
#pragma omp parallel for schedule(dynamic, 8)
    for (std::int64_t k = 0; k < n_holes; ++k)
      if (!large(holes[std::size_t(k)])) relax(holes[std::size_t(k)], false);
  }
}

void match_texture(Image& filled, const Image& photo, const std::vector<std::uint8_t>& mask) {
  const int w = filled.width, h = filled.height, nc = filled.channels;
  cv::Mat m(h, w, CV_8U, const_cast<std::uint8_t*>(mask.data()));
  if (cv::countNonZero(m) == 0) return;
  const cv::Mat grown = fill_region(m);  // what inpaint filled
  cv::Mat wings;                         // and 3 px more
  cv::dilate(grown, wings, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(7, 7)));
  // The texture is taken only clear of the fills and of the stars' last
  // wings about them (which are the stars' colour, not the nebula's).
  cv::Mat clear(h, w, CV_32F);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) clear.at<float>(r, c) = wings.at<std::uint8_t>(r, c) ? 0.0f : 1.0f;
  // The fine texture per channel: the image less its 2 px blur (the scale
  // of a faint star and of the grain, what the harmonic fill lacks). The
  // blur is taken over the filled image, whose fills continue their
  // surroundings smoothly, so that a gradient's blur is the gradient beside
  // a hole too (a normalized convolution of the untouched pixels alone is
  // one-sided there, and took the gradient for grain).
  constexpr double kScale = 2;
  std::vector<cv::Mat> fine(static_cast<std::size_t>(nc));
  for (int ch = 0; ch < nc; ++ch) {
    Image plane = filled.channel(ch);
    const cv::Mat p(h, w, CV_32F, plane.data.data());
    cv::Mat blur;
    cv::GaussianBlur(p, blur, cv::Size(0, 0), kScale);
    fine[std::size_t(ch)] = (p - blur).mul(clear);
  }
  const Image ceiling = fill_ceiling(photo);  // the bound of inpaint(…, under_the_image)
  cv::Mat part;
  const int parts = cv::connectedComponents(grown, part, 8, CV_32S);
  std::vector<std::vector<int>> holes(std::size_t(std::max(0, parts - 1)));
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      if (const int k = part.at<int>(r, c); k > 0) holes[std::size_t(k - 1)].push_back(r * w + c);
  // A texture's spread per channel: its RMS about its mean.
  struct Spread {
    std::vector<double> s, ss;
    double n = 0;
    explicit Spread(int channels) : s(std::size_t(channels)), ss(std::size_t(channels)) {}
    void add(const std::vector<cv::Mat>& f, int r, int c) {
      for (std::size_t ch = 0; ch < f.size(); ++ch) {
        const double v = f[ch].at<float>(r, c);
        s[ch] += v, ss[ch] += v * v;
      }
      n += 1;
    }
    double rms(std::size_t ch) const { return n < 8 ? 0.0 : std::sqrt(std::max(0.0, ss[ch] / n - (s[ch] / n) * (s[ch] / n))); }
  };
  const std::int64_t n_holes = std::int64_t(holes.size());
#pragma omp parallel for schedule(dynamic, 4)
  for (std::int64_t k = 0; k < n_holes; ++k) {
    const std::vector<int>& hole = holes[std::size_t(k)];
    int r0 = h, r1 = -1, c0 = w, c1 = -1;
    for (int q : hole) {
      r0 = std::min(r0, q / w), r1 = std::max(r1, q / w);
      c0 = std::min(c0, q % w), c1 = std::max(c1, q % w);
    }
    // The texture about the hole: the clear pixels within 8 px of its box.
    // Its spread asked of the source, per channel, is the RMS but at most
    // three robust σ (the MAD's): a kept star's core or a bright edge
    // beside a hole (the spikes of a central star are filled beside its
    // core) would otherwise ask for a patch as wild as itself.
    Spread about(nc);
    std::vector<std::vector<float>> about_values(static_cast<std::size_t>(nc + 1));  // per channel, then their mean
    for (int r = std::max(0, r0 - 8); r <= std::min(h - 1, r1 + 8); ++r)
      for (int c = std::max(0, c0 - 8); c <= std::min(w - 1, c1 + 8); ++c)
        if (clear.at<float>(r, c) > 0) {
          about.add(fine, r, c);
          float m = 0;
          for (int ch = 0; ch < nc; ++ch) {
            about_values[std::size_t(ch)].push_back(fine[std::size_t(ch)].at<float>(r, c));
            m += about_values[std::size_t(ch)].back() / float(nc);
          }
          about_values.back().push_back(m);
        }
    const auto robust_sd = [](std::vector<float> v) { return v.size() < 8 ? 0.0 : mad_sigma_of(v, median_of(v)); };
    std::vector<double> want(static_cast<std::size_t>(nc));
    bool grainy = false;
    for (int ch = 0; ch < nc; ++ch) {
      want[std::size_t(ch)] = std::min(about.rms(std::size_t(ch)), 3 * robust_sd(about_values[std::size_t(ch)]));
      grainy |= want[std::size_t(ch)] > 0;
    }
    if (!grainy) continue;
    // A source pixel standing more than 3 robust σ out is a faint star's
    // peak or a knot's, and is brought down to 3σ, so that the fills do not
    // hold point sources of their own.
    const float bump = float(3 * robust_sd(std::move(about_values.back())));
    // The source: the hole's shape moved to a nearby clear place, with each
    // channel's spread nearest the hole's surroundings' (so that a patch
    // holding an edge or another colour's grain is not taken).
    const int span = std::max(r1 - r0, c1 - c0) + 1;
    const int edge = std::min({6, h / 8, w / 8});  // the blur's reach into the image's border
    int best_dr = 0, best_dc = 0;
    double best = 1e300, best_gain = 0;
    for (double reach : {1.0, 1.5, 2.0, 3.0, 4.0}) {
      const double dist = reach * (span + 8);
      for (int a = 0; a < 16; ++a) {
        const int dr = int(std::lround(dist * std::sin(a * kPi / 8))), dc = int(std::lround(dist * std::cos(a * kPi / 8)));
        if (r0 + dr < edge || r1 + dr >= h - edge || c0 + dc < edge || c1 + dc >= w - edge) continue;
        Spread source(nc);
        std::size_t blocked = 0;  // source pixels near fills (no texture there)
        for (int q : hole) {
          const int r = q / w + dr, c = q % w + dc;
          if (clear.at<float>(r, c) == 0) {
            if (++blocked * 3 > hole.size()) break;
          } else {
            source.add(fine, r, c);
          }
        }
        if (blocked * 3 > hole.size()) continue;
        double cost = 0.05 * reach + 2.0 * double(blocked) / double(hole.size()), gain = 1;
        for (int ch = 0; ch < nc && cost < 1e300; ++ch) {
          const double asked = want[std::size_t(ch)], have = source.rms(std::size_t(ch));
          if (asked > 0 && have > 0) {
            cost += std::abs(std::log(have / asked)) / nc;
            gain = std::min(gain, asked / have);
          } else if (asked != have) {
            cost = 1e300;
          }
        }
        if (cost < best) best = cost, best_dr = dr, best_dc = dc, best_gain = gain;
      }
    }
    if (best >= 1e300) continue;
    std::vector<float> add(static_cast<std::size_t>(nc));
    for (int q : hole) {
      const int r = q / w, c = q % w;
      // One factor for all channels, the largest that keeps every channel's
      // dip within half its fill's level and its rise within the level and
      // under the ceiling. Clipping each channel on its own coloured the
      // grain (a channel's dip held at 0 on dark sky while another rose);
      // dips to black showed as dark specks on NGC 2346's lobes; and on
      // dark sky, where the fill is near black, a speck of grain is what the
      // eye (and compare's star count, on the displayed values) takes for a
      // faint star that was left (4 of NGC 2346's 163 without the bound).
      float keep = float(best_gain), mean = 0;
      for (int ch = 0; ch < nc; ++ch) mean += fine[std::size_t(ch)].at<float>(r + best_dr, c + best_dc) / float(nc);
      if (keep * std::abs(mean) > bump) keep = bump / std::abs(mean);
      for (int ch = 0; ch < nc; ++ch) {
        const float v = filled.at(c, r, ch), t = fine[std::size_t(ch)].at<float>(r + best_dr, c + best_dc);
        add[std::size_t(ch)] = t;
        const float room = t < 0 ? 0.5f * v : std::min(v, ceiling.at(c, r, ch) - v);
        if (std::abs(t) * keep > room) keep = std::max(0.0f, room / std::abs(t));
      }
      for (int ch = 0; ch < nc; ++ch)
        filled.at(c, r, ch) = std::clamp(filled.at(c, r, ch) + keep * add[std::size_t(ch)], 0.0f, ceiling.at(c, r, ch));
    }
  }
}

int keep_mirror_pairs(StarField& field, const Image& img, double cx, double cy, std::optional<double> axis_angle) {
  const double area = double(field.width) * field.height;
  // The reflections that map the nebula onto itself, in (column, row)
  // coordinates about the centre: through the centre; axial, also across the
  // axis (−sin θ, cos θ) (x right, y up; rows run down) and across the
  // equator.
  std::vector<std::array<double, 4>> maps = {{-1, 0, 0, -1}};
  if (axis_angle) {
    const double t = *axis_angle * kPi / 180, ax = -std::sin(t), ay = -std::cos(t);
    maps.push_back({2 * ax * ax - 1, 2 * ax * ay, 2 * ax * ay, 2 * ay * ay - 1});    // across the axis
    maps.push_back({1 - 2 * ax * ax, -2 * ax * ay, -2 * ax * ay, 1 - 2 * ay * ay});  // across the equator
  }
  const auto mirror = [&](const std::array<double, 4>& m, double x, double y) {
    return std::pair{cx + m[0] * (x - cx) + m[1] * (y - cy), cy + m[2] * (x - cx) + m[3] * (y - cy)};
  };
  const double tol0 = std::max(1.0, 0.4 * field.fwhm);
  const auto similar = [](const Star& a, const Star& b) { return b.flux >= 0.5 * a.flux && b.flux <= 2 * a.flux; };
  // A twin that is not a detection (noise took it below the detector's
  // tests): no footprint at the mirror point, and the linear top-hat about
  // the detection, of radius 1.5 FWHM (2 px at least), against the same at
  // its mirror image (bilinear), correlated at 0.8 or more (Pearson) with a
  // peak within a factor 2. The top-hat is made about each of the two points
  // alone, on a window that holds its opening's reach (twice the disc's
  // radius) beyond the patch, so that it is the whole image's there.
  const int patch = std::max(2, int(std::ceil(1.5 * field.fwhm)));
  const int window = 2 * std::max(3, int(std::ceil(3 * field.fwhm))) + patch + 2;
  const auto top_hat_about = [&](double x, double y) {
    const cv::Rect roi = cv::Rect(int(std::floor(x)) - window, int(std::floor(y)) - window, 2 * window + 2, 2 * window + 2) &
                         cv::Rect(0, 0, img.width, img.height);
    cv::Mat lum(roi.height, roi.width, CV_32F);
    for (int r = 0; r < roi.height; ++r)
      for (int c = 0; c < roi.width; ++c)
        lum.at<float>(r, c) = luminance_of(&img.data[(std::size_t(roi.y + r) * img.width + std::size_t(roi.x + c)) * img.channels], img.channels);
    return std::pair{top_hat(lum, field.fwhm), roi.tl()};
  };
  using Window = std::pair<cv::Mat, cv::Point>;  // a top-hat window and its top-left pixel
  const auto twin_in_image = [&](const Star& a, const Window& own, const std::array<double, 4>& m, double px,
                                 double py) {
    // A detection there, too faint to be similar, is a star: two stars
    // about the centre correlate as well as two knots (Medusa's field).
    const long ox = std::lround(px), oy = std::lround(py);
    if (ox < 0 || oy < 0 || ox >= field.width || oy >= field.height ||
        field.owner[std::size_t(oy) * std::size_t(field.width) + std::size_t(ox)] != 0)
      return false;
    const auto& [ta, at] = own;
    const auto [tm, mt] = top_hat_about(px, py);
    const int r = patch;
    std::vector<double> u, v;
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx) {
        if (dx * dx + dy * dy > r * r) continue;
        const double qx = a.x + dx, qy = a.y + dy;
        const auto [mx, my] = mirror(m, qx, qy);
        if (qx < 0 || qy < 0 || qx >= img.width || qy >= img.height || mx < 0 || my < 0 || mx > img.width - 1 ||
            my > img.height - 1)
          return false;
        u.push_back(ta.at<float>(int(qy) - at.y, int(qx) - at.x));
        v.push_back(bilinear(tm, mx - mt.x, my - mt.y));
      }
    const double pu = *std::max_element(u.begin(), u.end()), pv = *std::max_element(v.begin(), v.end());
    if (!(pu > 0) || pv < 0.5 * pu || pv > 2 * pu) return false;
    double mu = 0, mv = 0;
    for (std::size_t k = 0; k < u.size(); ++k) mu += u[k], mv += v[k];
    mu /= double(u.size());
    mv /= double(v.size());
    double suv = 0, suu = 0, svv = 0;
    for (std::size_t k = 0; k < u.size(); ++k) {
      suv += (u[k] - mu) * (v[k] - mv);
      suu += (u[k] - mu) * (u[k] - mu);
      svv += (v[k] - mv) * (v[k] - mv);
    }
    return suu > 0 && svv > 0 && suv >= 0.8 * std::sqrt(suu * svv);
  };
  std::vector<double> fluxes;  // sorted, to count those as bright as one
  for (const Star& s : field.stars) fluxes.push_back(s.flux);
  std::sort(fluxes.begin(), fluxes.end());
  std::vector<char> paired(field.stars.size(), 0);
  for (std::size_t i = 0; i < field.stars.size(); ++i) {
    const Star& a = field.stars[i];
    if (!(a.flux > 0)) continue;
    const double tol = tol0 + 0.005 * std::hypot(a.x - cx, a.y - cy);
    // n detections scattered at random over the image make about
    // n² π tol² (reflections) / area such pairs by chance; n counts those as
    // bright as this one (within a factor 2). The field's N detections hold
    // about N / n such classes of brightness, each tested, so the pairs that
    // chance makes over the whole field number about n N π tol² (reflections)
    // / area, and a pair is taken only where that is under 1/20. Counted per
    // class alone (n² …), a dense field kept chance pairs: Barnard's Loop's
    // tile 2 (636 detections) kept its brightest star and a star of half its
    // flux, 1.2 px from its mirror point about the centre, whose shell drew
    // a bright ring through every novel view; 13 more star fields and
    // galaxies among the 555 photographs kept 1–2 such pairs. NGC 6891's
    // knots and the Red Rectangle's keep theirs (at most 0.026).
    // Test: Stars.ChancePairsInADenseFieldAreStars.
    const auto n = double(std::upper_bound(fluxes.begin(), fluxes.end(), 2 * a.flux) -
                          std::lower_bound(fluxes.begin(), fluxes.end(), 0.5 * a.flux));
    if (n * double(field.stars.size()) * kPi * tol * tol * double(maps.size()) / area > 0.05) continue;
    std::optional<Window> own;  // the detection's top-hat window, made once for all the reflections
    for (const auto& m : maps) {
      const auto [px, py] = mirror(m, a.x, a.y);
      for (std::size_t j = 0; j < field.stars.size(); ++j) {
        const Star& b = field.stars[j];
        if (j == i || !similar(a, b) || std::hypot(b.x - px, b.y - py) > tol) continue;
        if (std::hypot(b.x - a.x, b.y - a.y) < 3 * field.fwhm) continue;  // a close pair across the axis
        paired[i] = paired[j] = 1;
      }
      if (paired[i] || std::hypot(px - a.x, py - a.y) < 3 * field.fwhm) continue;
      if (!own) own = top_hat_about(a.x, a.y);
      if (twin_in_image(a, *own, m, px, py)) paired[i] = 1;
    }
  }
  std::size_t k = 0;
  const int before = int(field.stars.size());
  keep_stars_if(field, [&](const Star&) { return !paired[k++]; });
  return before - int(field.stars.size());
}

std::vector<std::uint8_t> keep_central_star(StarField& field, const Image& img, double x, double y) {
  const double radius = std::max(4.0, 3 * field.fwhm);
  const Star* central = nullptr;
  for (const Star& s : field.stars)
    if (near_point(s, x, y, radius) && (!central || s.peak > central->peak)) central = &s;
  const std::vector<std::uint8_t> spikes =
      central ? spike_mask(img, *central, field.fwhm) : std::vector<std::uint8_t>(field.owner.size(), 0);
  keep_stars_near(field, x, y, radius);
  std::vector<std::uint8_t> mask = field.mask();
  for (std::size_t i = 0; i < mask.size(); ++i) mask[i] |= spikes[i];
  return mask;
}

// See stars.h. The profile is taken in rings 1 px wide (clear of every
// footprint) and linearly interpolated between their centres.
void subtract_halos(Image& img, const StarField& field) {
  const int w = img.width, h = img.height, nc = img.channels;
  for (const Star& s : field.stars) {
    if (s.halo <= s.radius) continue;
    const double r0 = s.radius, r1 = s.halo;
    const int bins = int(std::ceil(r1 - r0)), reach = int(std::ceil(r1 + 3));
    // The clear pixels of each 1 px ring, 45° sector and channel; bin `bins` is the sky, r1 to r1 + 3.
    constexpr int kSectors = 8;
    const auto slot = [&](int b, int k, int c) { return (std::size_t(b) * kSectors + k) * nc + c; };
    std::vector<std::vector<float>> rings(std::size_t(bins + 1) * kSectors * nc);
    // f(x, y, ρ) for the pixels at ρ < r1 + 3.
    const auto each = [&](auto&& f) {
      for (int y = std::max(0, int(s.y) - reach); y <= std::min(h - 1, int(s.y) + reach); ++y)
        for (int x = std::max(0, int(s.x) - reach); x <= std::min(w - 1, int(s.x) + reach); ++x) {
          const double d = std::hypot(x - s.x, y - s.y);
          if (d < r1 + 3) f(x, y, d);
        }
    };
    each([&](int x, int y, double d) {
      if (d < r0) return;
      if (field.owner[std::size_t(y) * w + x]) return;
      const int b = d >= r1 ? bins : std::min(bins - 1, int(d - r0));
      const int k = std::min(kSectors - 1, int((std::atan2(y - s.y, x - s.x) + kPi) / (2 * kPi) * kSectors));
      for (int c = 0; c < nc; ++c) rings[slot(b, k, c)].push_back(img.at(x, y, c));
    });
    std::vector<float> halo(std::size_t(bins + 1) * nc, 0.0f);  // bin `bins`: 0
    std::vector<float> sky(nc), floor(nc);
    for (int c = 0; c < nc; ++c) {
      // The ring means, of 8 sector medians (so that a neighbour's wing or
      // a knot in one sector moves it by an eighth at most).
      std::vector<float> mean(std::size_t(bins + 1), 0.0f);
      for (int b = 0; b <= bins; ++b) {
        int n = 0;
        for (int k = 0; k < kSectors; ++k) {
          const auto& v = rings[slot(b, k, c)];
          if (v.empty()) continue;
          mean[b] += float(median_of(v));
          ++n;
        }
        mean[b] = n == kSectors ? mean[b] / n : 1e30f;
      }
      sky[c] = *std::min_element(mean.begin() + bins / 2, mean.end());
      // Never under the sky less its spread (the far ring's robust σ):
      // where the ring mean is lifted by nebula in a few sectors, the
      // darker ones would otherwise go black (a dark lane beside a star of
      // the Pleiades).
      std::vector<float> far;
      for (int k = 0; k < kSectors; ++k) far.insert(far.end(), rings[slot(bins, k, c)].begin(), rings[slot(bins, k, c)].end());
      floor[c] = sky[c] - float(mad_sigma_of(far, median_of(far)));
      float running = 1e30f;
      for (int b = 0; b < bins; ++b) {
        if (mean[b] < 1e29f && sky[c] < 1e29f) running = std::min(running, std::max(0.0f, mean[b] - sky[c]));
        halo[std::size_t(b) * nc + c] = running < 1e29f ? running : 0.0f;
      }
    }
    const auto excess = [&](int b) { return luminance_of(&halo[std::size_t(b) * nc], nc); };
    double inside = 0, outside = 0;
    each([&](int x, int y, double d) {
      if (d < r0) {
        inside += luminance_of(&img.at(x, y), nc) - luminance_of(sky.data(), nc);
      } else if (d < r1) {
        outside += excess(std::min(bins - 1, int(d - r0)));
      }
    });
    if (!(excess(0) > 0 && excess(0) >= 4 * excess(bins / 2) && outside < 0.2 * inside)) continue;
    each([&](int x, int y, double d) {
      if (d < r0 || d >= r1) return;
      const double t = std::max(0.0, d - r0 - 0.5);
      const int b = std::min(bins - 1, int(t));
      const float f = float(t - b);
      for (int c = 0; c < nc; ++c) {
        float& v = img.at(x, y, c);
        v = std::max(v - ((1 - f) * halo[std::size_t(b) * nc + c] + f * halo[std::size_t(b + 1) * nc + c]),
                     std::min(v, floor[c]));
      }
    });
  }
}

int remove_stars(Image& img, const StarOptions& options, std::optional<std::pair<double, double>> keep_centre) {
  StarField field = detect_stars(img, options);
  const std::vector<std::uint8_t> mask =
      keep_centre ? keep_central_star(field, img, keep_centre->first, keep_centre->second) : field.mask();
  Image filled = img;
  subtract_halos(filled, field);
  inpaint(filled, mask, true);
  match_texture(filled, img, mask);
  img = std::move(filled);
  return int(field.stars.size());
}

}  // namespace neb
