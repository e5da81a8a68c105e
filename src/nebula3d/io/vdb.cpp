#include "nebula3d/io/vdb.h"

#include "nebula3d/core/error.h"
#include "nebula3d/io/atomic_file.h"
#include "nebula3d/io/volume_io.h"

#ifdef NEB_HAVE_OPENVDB
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#endif

namespace neb {

#ifdef NEB_HAVE_OPENVDB
bool openvdb_available() { return true; }

void write_vdb(const std::string& path, const Volume& v) {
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
  openvdb::GridPtrVec grids{grid};
  if (color) grids.push_back(color);
  write_atomically(path, [&](const std::string& tmp) {
    openvdb::io::File file(tmp);
    file.write(grids);
    file.close();
  });
}
#else
bool openvdb_available() { return false; }
void write_vdb(const std::string& path, const Volume&) {
  fail("cannot write '" + path + "': this build has no OpenVDB (apt-get install libopenvdb-dev, then rebuild)");
}
#endif

}  // namespace neb
