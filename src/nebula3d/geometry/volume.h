// A sampled volume on a grid (CONTRACT §1): the reconstruction's output and
// the renderer's input. A plain type; io/volume_io.h reads and writes it.
#pragma once
#include <string>
#include <utility>
#include <vector>

#include "nebula3d/geometry/grid.h"

namespace neb {

struct Volume {
  VolumeGeometry geometry;
  int channels = 1;         // 1, or 3 for RGB
  std::vector<float> data;  // channel fastest, then x, y, z
  // Provenance, e.g. {"nebula3d_input_box", "x0 y0 x1 y1"} (CONTRACT §7):
  // NRRD key:=value lines, read back from NRRD; FITS HIERARCH cards.
  std::vector<std::pair<std::string, std::string>> keys;
  std::string key(const std::string& name) const;  // "" when absent

  std::vector<float> channel(int c) const;
  void set_channel(int c, const std::vector<float>& values);
};

}  // namespace neb
