// Volume files (CONTRACT §5): NRRD (always), FITS cubes, VTK image data (.vti)
// and OpenVDB (.vdb, when built with OpenVDB). All share the orientation of
// CONTRACT §1: x fastest, voxel (0,0,0) at the world position -(N-1)/2·h.
#pragma once
#include <string>
#include <vector>

#include "nebula3d/geometry/grid.h"
#include "nebula3d/geometry/volume.h"
#include "nebula3d/io/vdb.h"  // openvdb_available()

namespace neb {

struct VolumeWriteOptions {
  std::vector<std::string> fits_cards;  // extra FITS header cards (WCS of the input)
  // Smaller files (--compress): NRRD as gzip (lossless; ParaView, Slicer and
  // teem read it), OpenVDB with half floats (Blender, Houdini); the other
  // formats as they are.
  bool compress = false;
};

// Chooses the format by extension: .nrrd, .fits/.fit, .vti, .vdb, .rawvolume
// (OpenSpace, io/rawvolume.h). Atomic.
void write_volume(const std::string& path, const Volume& v, const VolumeWriteOptions& options = {});
// Reads .nrrd (raw or gzip, little or big endian, common scalar types), FITS
// cubes, .vti (raw appended Float32), .vdb (the "density" grid, or "color"
// for RGB) and .rawvolume. Throws InputError naming the problem.
Volume read_volume(const std::string& path);

// One-line InputError unless write_volume can write `path` in this build
// (called before any work, so that a long run does not fail at its end).
void require_volume_extension(const std::string& path);

// Where `reconstruct --ensemble` writes the std of OUT.EXT: OUT_std.EXT
// beside it (CONTRACT §8); compare and render --uncertainty look there.
std::string ensemble_std_path(const std::string& out);

// The NRRD header (CONTRACT §5) of a volume, blank line included; the raw
// little-endian floats follow it.
std::string nrrd_header(const Volume& v, bool gzip = false);

}  // namespace neb
