#pragma once
#include <string>

#include "nebula3d/io/image.h"

namespace neb {
// Raw float image as OpenEXR (FLOAT channels Y or R, G, B). Atomic.
void write_exr(const std::string& path, const Image& image);
bool openexr_available();
}  // namespace neb
