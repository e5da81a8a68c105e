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
//
// OpenVDB 10 (Debian 12) overflows a heap buffer on some corrupt files
// (io::bloscFromStream and zipFromStream copy a chunk size taken from the
// file before checking it; tests/fuzz/upstream/README.md), and the process
// then aborts. So read_vdb reads in a child process (fork) that streams the
// volume back through a pipe: a file that crashes OpenVDB costs the child,
// and the caller gets one InputError line. Test: tests/io_test.cpp
// (VolumeIO.VdbThatCrashesOpenVdbIsOneLine).
Volume read_vdb(const std::string& path);
// The same read in this process (the fuzz harness, where the sanitizers see
// OpenVDB's faults; and read_vdb when no child can be started).
Volume read_vdb_in_process(const std::string& path);
bool openvdb_available();
}  // namespace neb
