#include "nebula3d/io/vdb.h"

#include <cmath>

#include "nebula3d/core/error.h"
#include "nebula3d/core/memory.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/volume_io.h"

#ifdef NEB_HAVE_OPENVDB
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#endif

namespace neb {

#ifdef NEB_HAVE_OPENVDB
bool openvdb_available() { return true; }

void write_vdb(const std::string& path, const Volume& v, bool half) {
  openvdb::initialize();
  const auto& s = v.geometry.size;
  const double h = v.geometry.voxel_size;
  const Vec3 o = v.geometry.voxel_position(0, 0, 0);
  // Index (i,j,k) ↦ world o + h·(i,j,k), the orientation of CONTRACT §1.
  auto transform = openvdb::math::Transform::createLinearTransform(h);
  transform->postTranslate(openvdb::Vec3d(o.x, o.y, o.z));
  const std::size_t n = std::size_t(v.geometry.voxel_count());
  std::vector<float> density(n);
  for (std::size_t i = 0; i < n; ++i) {
    float sum = 0;
    for (int c = 0; c < v.channels; ++c) sum += v.data[i * v.channels + c];
    density[i] = sum / float(v.channels);
  }
  auto idx = [&](int i, int j, int k) { return (std::size_t(k) * s.y + j) * s.x + i; };
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
  grid->setName("density");
  grid->setTransform(transform);
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  auto acc = grid->getAccessor();
  openvdb::Vec3SGrid::Ptr color;
  if (v.channels == 3) {
    color = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.0f));
    color->setName("color");
    color->setTransform(transform->copy());
  }
  for (int k = 0; k < s.z; ++k)
    for (int j = 0; j < s.y; ++j)
      for (int i = 0; i < s.x; ++i) {
        const std::size_t q = idx(i, j, k);
        if (density[q] == 0.0f) continue;
        acc.setValue(openvdb::Coord(i, j, k), density[q]);
        if (color)
          color->tree().setValue(openvdb::Coord(i, j, k),
                                 openvdb::Vec3s(v.data[3 * q], v.data[3 * q + 1], v.data[3 * q + 2]));
      }
  // The dense extent (a sparse grid does not keep its empty border) and the
  // provenance keys, so that the file reads back as it was.
  grid->insertMeta("nebula3d_size", openvdb::Vec3IMetadata(openvdb::Vec3i(s.x, s.y, s.z)));
  for (const auto& [k, value] : v.keys) grid->insertMeta(k, openvdb::StringMetadata(value));
  grid->setSaveFloatAsHalf(half);
  if (color) color->setSaveFloatAsHalf(half);
  openvdb::GridPtrVec grids{grid};
  if (color) grids.push_back(color);
  write_atomically(path, [&](const std::string& tmp) {
    openvdb::io::File file(tmp);
    file.write(grids);
    file.close();
  });
}
Volume read_vdb(const std::string& path) {
  openvdb::initialize();
  openvdb::GridPtrVecPtr grids;
  try {
    openvdb::io::File file(path);
    // No delayed loading: the whole file is read now, and OpenVDB 10's
    // delayed-load path asserts (aborts) on a corrupt leaf mask that the
    // plain path reports as an exception (found by fuzzing).
    file.open(/*delayLoad=*/false);
    grids = file.getGrids();
    file.close();
  } catch (const std::exception& e) {
    fail("cannot read '" + path + "' as OpenVDB: " + e.what());
  }
  openvdb::FloatGrid::Ptr density;
  openvdb::Vec3SGrid::Ptr color;
  for (const auto& g : *grids) {
    if (g->getName() == "density") density = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
    if (g->getName() == "color") color = openvdb::gridPtrCast<openvdb::Vec3SGrid>(g);
  }
  require(density != nullptr, "'" + path + "' has no float grid named 'density'");
  Volume v;
  v.channels = color ? 3 : 1;
  const openvdb::Vec3d h = density->transform().voxelSize();
  require(h[0] > 0 && std::abs(h[0] - h[1]) < 1e-9 * h[0] && std::abs(h[1] - h[2]) < 1e-9 * h[0],
          "'" + path + "': nebula3d reads cubic voxels only");
  Index3 n;
  if (const auto m = density->getMetadata<openvdb::Vec3IMetadata>("nebula3d_size")) {
    n = {m->value()[0], m->value()[1], m->value()[2]};
  } else {
    const openvdb::CoordBBox b = density->evalActiveVoxelBoundingBox();
    require(b.min().x() >= 0 && b.min().y() >= 0 && b.min().z() >= 0, "'" + path + "': negative voxel indices");
    require(b.max().x() < 65536 && b.max().y() < 65536 && b.max().z() < 65536,
            "'" + path + "': volume sizes must be at most 65536");
    n = {b.max().x() + 1, b.max().y() + 1, b.max().z() + 1};
  }
  require(n.x > 0 && n.y > 0 && n.z > 0, "'" + path + "' holds no voxels");
  require(n.x <= 65536 && n.y <= 65536 && n.z <= 65536, "'" + path + "': volume sizes must be at most 65536");
  require(std::isfinite(h[0]), "'" + path + "': the voxel size must be finite");
  v.geometry = {n, h[0]};
  checked_bytes(std::uint64_t(v.geometry.voxel_count()) * v.channels, sizeof(float), "reading '" + path + "'");
  for (auto it = density->beginMeta(); it != density->endMeta(); ++it)
    if (it->second->typeName() == openvdb::StringMetadata::staticTypeName()) v.keys.emplace_back(it->first, it->second->str());
  v.data.assign(std::size_t(v.geometry.voxel_count()) * v.channels, 0.0f);
  auto dacc = density->getConstAccessor();
  for (int k = 0; k < n.z; ++k)
    for (int j = 0; j < n.y; ++j)
      for (int i = 0; i < n.x; ++i) {
        const std::size_t q = (std::size_t(k) * n.y + j) * n.x + i;
        const openvdb::Coord c(i, j, k);
        if (color) {
          const openvdb::Vec3s rgb = color->tree().getValue(c);
          for (int ch = 0; ch < 3; ++ch) v.data[3 * q + ch] = rgb[ch];
        } else {
          v.data[q] = dacc.getValue(c);
        }
      }
  return v;
}
#else
bool openvdb_available() { return false; }
Volume read_vdb(const std::string& path) {
  fail("cannot read '" + path + "': this build has no OpenVDB (apt-get install libopenvdb-dev, then rebuild)");
}
void write_vdb(const std::string& path, const Volume&, bool) {
  fail("cannot write '" + path + "': this build has no OpenVDB (apt-get install libopenvdb-dev, then rebuild)");
}
#endif

}  // namespace neb
