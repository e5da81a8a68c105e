// OpenSpace's volume format, as its RenderableTimeVaryingVolume reads it
// (OpenSpace modules/volume: rawvolumereader.inl, rawvolumemetadata.cpp,
// renderabletimevaryingvolume.cpp): NAME.rawvolume holds the raw
// little-endian float32 samples, x fastest, and NAME.dictionary beside it a
// Lua table, `return { Dimensions = {…}, LowerDomainBound = {…},
// UpperDomainBound = {…}, MinValue = …, MaxValue = …, Time = "…",
// GridType = "Cartesian" }`. OpenSpace finds the .dictionary files of a
// SourceDirectory and reads NAME.rawvolume for each. The domain is the
// volume's cells, ±N·h/2 about the centre, so texel centres fall on the voxel
// centres of CONTRACT §1. The format is scalar: a colour volume is written as
// its luminance (Rec. 709), which is what a transfer function maps.
// Test: tests/io_test.cpp (round trip, dictionary contents).
#pragma once
#include <string>

namespace neb {
struct Volume;
// Both files, each atomically. `time`: ISO 8601 without the zone, the
// timestep's time in OpenSpace.
void write_rawvolume(const std::string& path, const Volume& v, const std::string& time = "2000-01-01T12:00:00.000");
// Reads NAME.rawvolume with the NAME.dictionary beside it.
Volume read_rawvolume(const std::string& path);
// NAME.dictionary for NAME.rawvolume.
std::string rawvolume_dictionary_path(const std::string& path);
}  // namespace neb
