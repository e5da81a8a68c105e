// Direct volume rendering of emission volumes (paper §7). The emission-only
// orthographic render is the forward projection itself (same kernel, same
// numbers); the perspective and emission–absorption renders walk each pixel's
// own ray with the projector's ray walk (projectors/ray_walk.h).
#pragma once
#include <string>

#include "nebula3d/geometry/view.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"

namespace neb {

struct Camera {
  double azimuth = 0, elevation = 0, roll = 0;  // degrees, CONTRACT §6
  int width = 0, height = 0;                    // 0: one pixel per voxel
  bool perspective = false;
  double fov_deg = 40;                          // perspective: vertical field of view
  double distance = 3;                          // perspective: camera distance in volume radii
  double zoom = 1;                              // orthographic: >1 magnifies
};

struct RenderOptions {
  Camera camera;
  double absorption = 0;  // emission–absorption: κ, optical depth per unit density and length
};

// The orthographic view of the camera (direction, up and pixel size).
View camera_view(const VolumeGeometry& g, const Camera& c);
// Raw emission image, one channel per volume channel.
Image render(const Volume& v, const RenderOptions& o);

struct ToneMap {
  double exposure = 0;      // stops added to the automatic exposure
  double percentile = 99.5; // automatic exposure maps this percentile of the luminance to 1
  double gamma = 2.2;
  bool log = false;         // logarithmic (asinh-like) stretch instead of gamma
};
// To [0, 1] for PNG output; the same scale for every channel.
Image tone_map(const Image& raw, const ToneMap& t);

}  // namespace neb
