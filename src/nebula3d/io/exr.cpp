// OpenEXR output of raw float images (renders), for compositing tools. EXR's
// y axis points down, so row 0 is the top row as in memory. Built when CMake
// finds OpenEXR (NEB_OPENEXR); otherwise asking for .exr is a clear error.
#include "nebula3d/io/exr.h"

#include "nebula3d/core/error.h"
#include "nebula3d/io/atomic_file.h"

#ifdef NEB_HAVE_OPENEXR
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfOutputFile.h>
#endif

namespace neb {

#ifdef NEB_HAVE_OPENEXR
bool openexr_available() { return true; }

void write_exr(const std::string& path, const Image& image) {
  require(image.channels == 1 || image.channels == 3, "EXR output needs 1 or 3 channels");
  write_atomically(path, [&](const std::string& tmp) {
    try {
      Imf::Header header(image.width, image.height);
      const char* names[3] = {"R", "G", "B"};
      const int n = image.channels;
      for (int c = 0; c < n; ++c) header.channels().insert(n == 1 ? "Y" : names[c], Imf::Channel(Imf::FLOAT));
      Imf::OutputFile file(tmp.c_str(), header);
      Imf::FrameBuffer fb;
      const std::size_t xs = sizeof(float) * n, ys = xs * image.width;
      for (int c = 0; c < n; ++c)
        fb.insert(n == 1 ? "Y" : names[c],
                  Imf::Slice(Imf::FLOAT, (char*)(image.data.data() + c), xs, ys));
      file.setFrameBuffer(fb);
      file.writePixels(image.height);
    } catch (const std::exception& e) {
      fail("cannot write '" + path + "': " + e.what());
    }
  });
}
#else
bool openexr_available() { return false; }
void write_exr(const std::string& path, const Image&) {
  fail("cannot write '" + path + "': this build has no OpenEXR (apt-get install libopenexr-dev, then rebuild)");
}
#endif

}  // namespace neb
