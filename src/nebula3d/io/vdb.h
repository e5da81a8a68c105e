// OpenVDB output (Blender, Houdini): float grid "density" and, for RGB, a vec3
// grid "color". Available when the build found OpenVDB (NEB_OPENVDB).
#pragma once
#include <string>

namespace neb {
struct Volume;
void write_vdb(const std::string& path, const Volume& v);
bool openvdb_available();
}  // namespace neb
