// OpenVDB output (Blender, Houdini): float grid "density" and, for RGB, a vec3
// grid "color". Available when the build found OpenVDB (NEB_OPENVDB).
#pragma once
#include <string>

namespace neb {
struct Volume;
// half: the grids are saved as 16-bit floats (OpenVDB's saveFloatAsHalf).
void write_vdb(const std::string& path, const Volume& v, bool half = false);
// The grids write_vdb writes: "color" (3 channels, exact) if present, else
// "density"; the size from the file's nebula3d_size metadata, else the active
// voxels' bounding box from index 0.
Volume read_vdb(const std::string& path);
bool openvdb_available();
}  // namespace neb
