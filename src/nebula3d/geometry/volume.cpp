#include "nebula3d/geometry/volume.h"

namespace neb {

std::vector<float> Volume::channel(int c) const {
  std::vector<float> out(data.size() / channels);
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = data[i * channels + c];
  return out;
}

std::string Volume::key(const std::string& name) const {
  for (const auto& [k, v] : keys)
    if (k == name) return v;
  return "";
}

void Volume::set_channel(int c, const std::vector<float>& values) {
  if (data.size() != values.size() * channels) data.assign(values.size() * channels, 0.0f);
  for (std::size_t i = 0; i < values.size(); ++i) data[i * channels + c] = values[i];
}

}  // namespace neb
