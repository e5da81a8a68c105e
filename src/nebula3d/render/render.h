// Direct volume rendering of emission volumes (paper §7). The emission-only
// orthographic render is the forward projection itself (same kernel, same
// numbers); perspective, fisheye (dome master) and emission–absorption renders
// walk each pixel's own ray with the projector's ray walk
// (projectors/ray_walk.h), so every render uses the exact trilinear integral.
#pragma once
#include <string>

#include "nebula3d/distributed/backend.h"
#include "nebula3d/geometry/grid.h"
#include "nebula3d/geometry/view.h"
#include "nebula3d/core/image.h"
#include "nebula3d/geometry/volume.h"

namespace neb {

enum class Projection { orthographic, perspective, fisheye };

struct Camera {
  double azimuth = 0, elevation = 0, roll = 0;  // degrees, CONTRACT §6
  int width = 0, height = 0;                    // 0: one pixel per voxel
  Projection projection = Projection::orthographic;
  double fov_deg = 40;                          // perspective: vertical field of view
  double distance = 3;                          // perspective/fisheye: eye distance in volume radii (0: centre)
  double zoom = 1;                              // orthographic: >1 magnifies
};

struct RenderOptions {
  Camera camera;
  double absorption = 0;  // emission–absorption: optical depth per unit of integrated emission
};

// The camera's view: direction, up, image size and (orthographic) pixel size.
View camera_view(const VolumeGeometry& g, const Camera& c);
// Raw emission image of the view (one channel per volume channel). For
// perspective and fisheye cameras the eye is `distance` volume radii from the
// centre, against the view direction; a fisheye is a 180° azimuthal-
// equidistant dome master centred on the view direction.
// Renders one volume from many cameras (animations, comparison sheets): the
// padded copies of its channels are made once, not per image.
// The backend (distributed/backend.h) is resolved once: `automatic` takes a
// CUDA device when there is one.
class Renderer {
 public:
  explicit Renderer(const Volume& v, Backend backend = Backend::cpu);
  Image render(const View& view, const RenderOptions& o) const;
  Image render(const RenderOptions& o) const { return render(camera_view(geometry_, o.camera), o); }

 private:
  VolumeGeometry geometry_;
  Backend backend_;
  std::vector<Field> fields_;
};
inline Image render(const Volume& v, const View& view, const RenderOptions& o, Backend b = Backend::cpu) {
  return Renderer(v, b).render(view, o);
}
inline Image render(const Volume& v, const RenderOptions& o, Backend b = Backend::cpu) { return Renderer(v, b).render(o); }

struct ToneMap {
  double exposure = 0;      // stops added to the automatic exposure
  // Automatic exposure maps this percentile of the brightest channel to 1: nearly the
  // brightest pixel, as a photograph is displayed (99.5 clipped a shell's
  // rim and its central star, and the Earth view no longer looked like the
  // photograph: displayed error 0.096 against 0.032 on Abell 39), robust to
  // a few hot pixels.
  double percentile = 99.99;
  double white = 0;         // > 0: use this value as white instead
  double gamma = 0;         // 0: the sRGB curve (CONTRACT §7); > 0: v^(1/gamma) instead
  bool log = false;         // logarithmic stretch instead of either
};
// To [0, 1] for PNG output; the same scale for every channel. Emission is
// linear light, so the default encoding is sRGB: the Earth-view render of a
// reconstruction of an sRGB photograph then shows the photograph's values.
Image tone_map(const Image& raw, const ToneMap& t);
// The white level that tone_map would choose: the percentile of each pixel's
// brightest channel. (The mean of the channels clipped the red channel of
// every red nebula: NGC 6334's Earth view, where red is 2–3× the mean, was
// displayed 0.092 from its input, and 0.0085 with this white.)
double auto_white(const Image& raw, double percentile);
// The percentile of each pixel's mean over its channels (≥ 0): the level the
// photo metrics (photo/photo_metrics.h) measure against, as they were
// defined and recorded before auto_white took the brightest channel.
double luminance_level(const Image& raw, double percentile);

// Animation frames: a turntable of `frames` views about `axis` through the
// centre (starting at the camera), or a fly-by on a straight line past the
// nebula at `distance` radii, looking at the centre.
enum class Path { turntable, flyby };
std::vector<View> animation_views(const VolumeGeometry& g, const Camera& start, Path path, Vec3 axis, int frames,
                                  std::vector<double>* distances = nullptr);

// PSNR (dB) and SSIM (Wang et al. 2004: 11×11 Gaussian window, σ = 1.5,
// K1 = 0.01, K2 = 0.03) of `test` against `reference`, both luminance,
// scaled so that the reference's maximum is 1.
double psnr(const Image& reference, const Image& test);
double ssim(const Image& reference, const Image& test);

// Tiles images of equal height side by side.
Image side_by_side(const std::vector<Image>& tiles);

// The named views of `render --view` and the viewer's buttons: "earth"
// (azimuth 0, elevation 0), "side" (azimuth 90), "top" (elevation 90) and
// "axis", along the volume's recorded symmetry axis a = (−sin θ cos i,
// cos θ cos i, sin i) from nebula3d_axis_angle and nebula3d_inclination_deg
// (elevation asin a_y, azimuth atan2(a_x, a_z)), as the viewer computes it.
// Throws InputError on another name. Test: render_test NamedViews.*.
Camera named_view(const std::string& name, const Volume& v);

// `render --uncertainty` (issue #26): the displayed render `shown` (sRGB,
// 1 or 3 channels) tinted magenta, at its own brightness, where an
// ensemble's std rendered like the emission (std_raw, one channel) is large
// against the rendered luminance (mean_raw): u = std / luminance, no tint at
// 0, full tint from 50 %. A user sees at once what the run inferred rather
// than observed. Test: render_test UncertaintyTint.*.
Image uncertainty_tint(const Image& shown, const Image& mean_raw, const Image& std_raw);

}  // namespace neb
