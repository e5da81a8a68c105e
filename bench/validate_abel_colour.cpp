// Issue #16, colour: the symmetric inversion of each channel against the
// luminance's inversion scaled per channel (by the channel's flux): the Earth
// view's residual ‖M₀x − b‖/‖b‖ of the start, per channel, at 96³.
// Usage: validate_abel_colour PHOTO axial|spherical
#include "nebula3d/photo/prepare.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/symmetry/abel.h"
#include <cmath>
#include <cstdio>
#include <string>
using namespace neb;
double residual(const Field& x, const Image& plane) {
  const int n = plane.width; const VolumeGeometry& g = x.geometry();
  Projector e(g, Box3::whole(g), {earth_view(n, n, 1.0)}); std::vector<float> b(size_t(n)*n); e.forward(x, b.data());
  double num=0, den=0; for (size_t i=0;i<b.size();++i){ num+=(b[i]-plane.data[i])*(b[i]-plane.data[i]); den+=plane.data[i]*plane.data[i]; }
  return std::sqrt(num/den);
}
int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: validate_abel_colour PHOTO axial|spherical\n");
    return 2;
  }
  const bool axial = std::string(argv[2]) == "axial";
  PrepareOptions o; o.size = 96; o.axial = axial; o.auto_axis = axial;
  PreparedImage p = prepare_photograph(read_image(argv[1]), o);
  const int n = 96; VolumeGeometry g{{n,n,n},1.0};
  Image lum = luminance(p.image);
  Field fl(g, Box3::whole(g)); if (axial) axial_inversion(lum, p.axis_angle, fl); else spherical_inversion(lum, fl);
  double lsum = 0; for (float v : lum.data) lsum += v;
  for (int c = 0; c < p.image.channels; ++c) {
    Image pl = p.image.channel(c);
    Field f(g, Box3::whole(g)); if (axial) axial_inversion(pl, p.axis_angle, f); else spherical_inversion(pl, f);
    double s = 0; for (float v : pl.data) s += v;
    Field fs = fl; for (size_t i = 0; i < fs.storage_size(); ++i) fs.data()[i] *= float(s / lsum);
    std::printf("channel %d: per-channel %.4f, luminance scaled %.4f\n", c, residual(f, pl), residual(fs, pl));
  }
}
