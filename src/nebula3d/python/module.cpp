// The Python module `nebula3d` (issue #15): numpy arrays in and out of the
// library. Volumes are float32 [z, y, x] (x fastest, as on disk), or
// [z, y, x, 3] for colour; images [row from the top, column] or [row,
// column, 3]. Arrays of other dtypes are converted, non-contiguous ones
// copied; wrong ranks, empty arrays and NaN raise ValueError. The GIL is
// released while the library computes. reconstruct and Reconstruction set
// the library's option table (schedule/options.h, from which the CLI binds
// its flags), so every `nebula3d reconstruct` option is a keyword.
// Test: python/test_nebula3d.py (pytest, run by scripts/test).
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <filesystem>
#include <mutex>
#include <optional>
#include <sstream>

#include "nebula3d/core/error.h"
#include "nebula3d/core/progress.h"
#include "nebula3d/distributed/backend.h"
#include "nebula3d/projectors/projector.h"
#include "nebula3d/io/image.h"
#include "nebula3d/io/volume_io.h"
#include "nebula3d/photo/compare.h"
#include "nebula3d/schedule/ensemble.h"
#include "nebula3d/schedule/reconstruction.h"
#include "nebula3d/render/render.h"
#include "nebula3d/symmetry/cameras.h"

namespace py = pybind11;
using namespace neb;

namespace {

using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

// A float32, C-contiguous copy or view of obj, of one of the given ranks,
// non-empty and (unless masked_ok: NaN and ±inf are masked pixels, as in a
// FITS file) finite; ValueError otherwise.
FloatArray checked(const py::handle& obj, const std::string& what, std::initializer_list<int> ranks,
                   bool masked_ok = false) {
  FloatArray a = FloatArray::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw py::value_error(what + ": expected a numeric array, got " + std::string(py::str(py::type::of(obj))));
  }
  bool rank_ok = false;
  for (int r : ranks) rank_ok |= a.ndim() == r;
  if (!rank_ok) {
    std::string allowed;
    for (int r : ranks) allowed += (allowed.empty() ? "" : " or ") + std::to_string(r);
    throw py::value_error(what + ": expected " + allowed + " dimensions, got " + std::to_string(a.ndim()));
  }
  if (a.size() == 0) throw py::value_error(what + " is empty");
  const float* p = a.data();
  for (py::ssize_t i = 0; i < a.size() && !masked_ok; ++i)
    if (!std::isfinite(p[i])) throw py::value_error(what + " contains NaN or infinity (at flat index " + std::to_string(i) + ")");
  return a;
}

Image to_image(const py::handle& obj, const std::string& what = "image", bool masked_ok = false) {
  const FloatArray a = checked(obj, what, {2, 3}, masked_ok);
  const int channels = a.ndim() == 3 ? int(a.shape(2)) : 1;
  if (channels != 1 && channels != 3)
    throw py::value_error(what + ": the last axis must hold 1 or 3 channels, not " + std::to_string(channels));
  Image img(int(a.shape(1)), int(a.shape(0)), channels);
  std::copy_n(a.data(), a.size(), img.data.data());
  return img;
}

py::array_t<float> from_image(const Image& img) {
  std::vector<py::ssize_t> shape = {img.height, img.width};
  if (img.channels > 1) shape.push_back(img.channels);
  py::array_t<float> out(shape);
  std::copy(img.data.begin(), img.data.end(), out.mutable_data());
  return out;
}

Volume to_volume(const py::handle& obj, double voxel_size) {
  const FloatArray a = checked(obj, "volume", {3, 4});
  if (!(voxel_size > 0) || !std::isfinite(voxel_size)) throw py::value_error("voxel_size must be positive");
  Volume v;
  v.channels = a.ndim() == 4 ? int(a.shape(3)) : 1;
  if (v.channels != 1 && v.channels != 3)
    throw py::value_error("volume: the last axis must hold 1 or 3 channels, not " + std::to_string(v.channels));
  v.geometry = {{int(a.shape(2)), int(a.shape(1)), int(a.shape(0))}, voxel_size};
  v.data.assign(a.data(), a.data() + a.size());
  return v;
}

py::array_t<float> from_volume(const Volume& v) {
  const auto& s = v.geometry.size;
  std::vector<py::ssize_t> shape = {s.z, s.y, s.x};
  if (v.channels > 1) shape.push_back(v.channels);
  py::array_t<float> out(shape);
  std::copy(v.data.begin(), v.data.end(), out.mutable_data());
  return out;
}

py::dict view_to_dict(const View& v) {
  py::dict d;
  d["direction"] = std::vector<double>{v.direction.x, v.direction.y, v.direction.z};
  d["up"] = std::vector<double>{v.up.x, v.up.y, v.up.z};
  d["width"] = v.width;
  d["height"] = v.height;
  d["pixel_size"] = v.pixel_size;
  d["offset"] = std::vector<double>{v.offset.x, v.offset.y, v.offset.z};
  d["constraint"] = v.constraint;
  if (!v.image.empty()) d["image"] = v.image;
  return d;
}

View view_from_dict(const py::dict& d) {
  View v;
  auto vec = [&](const char* key, Vec3& out) {
    if (!d.contains(key)) return;
    const auto x = d[key].cast<std::vector<double>>();
    if (x.size() != 3) throw py::value_error(std::string("view '") + key + "' must have 3 numbers");
    out = {x[0], x[1], x[2]};
  };
  vec("direction", v.direction);
  vec("up", v.up);
  vec("offset", v.offset);
  if (d.contains("width")) v.width = d["width"].cast<int>();
  if (d.contains("height")) v.height = d["height"].cast<int>();
  if (d.contains("pixel_size")) v.pixel_size = d["pixel_size"].cast<double>();
  if (d.contains("constraint")) v.constraint = d["constraint"].cast<bool>();
  if (d.contains("image")) v.image = d["image"].cast<std::string>();
  validate_view(v, "view");  // InputError: ValueError (the module's translator)
  return v;
}

std::vector<View> views_from(const py::list& views) {
  if (views.empty()) throw py::value_error("views is empty");
  std::vector<View> out;
  for (const auto& v : views) out.push_back(view_from_dict(v.cast<py::dict>()));
  return out;
}

// Keywords as the library's options (schedule/options.h, the table the CLI
// binds its flags from): booleans as true/false, sequences comma-joined, the
// rest as their text; None keeps the default. Quiet unless quiet=False.
ReconstructionOptions options_from(const py::kwargs& kw) {
  ReconstructionOptions o;
  o.quiet = true;
  for (const auto& [k, v] : kw) {
    const std::string key = py::str(k);
    if (key == "image" || key == "output" || key == "config")
      throw py::value_error("reconstruct takes the image as its first argument and returns the volume: no " + key + "=");
    if (v.is_none()) continue;
    std::string text;
    if (py::isinstance<py::bool_>(v)) {
      text = v.cast<bool>() ? "true" : "false";
    } else if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
      for (const auto& x : v) {
        if (!text.empty()) text += ',';
        text += std::string(py::str(x));
      }
    } else {
      text = py::str(v);
    }
    set_option(o, key, text);  // InputError: ValueError
  }
  return o;
}

// reconstruct's image: a path (str or os.PathLike), an astropy HDU (its data
// with rows turned top first, a colour cube's planes last, NaN and ±inf
// masked as in a FITS file, and its header's cards, whose WCS the record
// keeps), or an array.
struct ImageArgument {
  std::string path;
  PhotoInMemory photo;
};
ImageArgument image_argument(const py::object& image) {
  ImageArgument a;
  if (py::isinstance<py::str>(image) || py::hasattr(image, "__fspath__")) {
    a.path = py::str(py::module_::import("os").attr("fspath")(image));
  } else if (py::hasattr(image, "header") && py::hasattr(image, "data")) {
    const py::module_ np = py::module_::import("numpy");
    py::object data = np.attr("asarray")(image.attr("data"), "float32");
    if (data.attr("ndim").cast<int>() == 3 && data.attr("shape")[py::int_(0)].cast<int>() == 3)
      data = np.attr("moveaxis")(data, 0, -1);
    Image img = to_image(np.attr("flipud")(data), "the HDU's data", true);
    mask_non_finite(img);
    a.photo.pixels = std::make_shared<const Image>(std::move(img));
    for (const auto& card : image.attr("header").attr("cards"))
      a.photo.header_cards.push_back(py::str(card.attr("image")));
  } else {
    a.photo.pixels = std::make_shared<const Image>(to_image(image));
  }
  return a;
}

// Runs work() without the GIL, with progress(what, done, total) called as
// it goes; its errors become ValueError (bad input) or RuntimeError.
void run_released(const std::function<void()>& work, const py::object& progress) {
  bool failed_callback = false;  // the observer runs on this thread (it is per thread)
  std::string callback_error;
  if (!progress.is_none()) {
    set_progress_observer([&](const std::string& what, int done, int total) {
      if (failed_callback) return;
      py::gil_scoped_acquire gil;
      try {
        progress(what, done, total);
      } catch (py::error_already_set& e) {
        callback_error = e.what();
        failed_callback = true;
      }
    });
  }
  std::string error;
  bool input_error = false;
  {
    py::gil_scoped_release release;
    try {
      work();
    } catch (const InputError& e) {
      error = e.what();
      input_error = true;
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  set_progress_observer({});
  if (!error.empty()) {
    if (input_error) throw py::value_error(error);
    throw std::runtime_error(error);
  }
  if (failed_callback) throw std::runtime_error("the progress callback raised: " + callback_error);
}

// A volume's header keys and voxel size, as read_volume(with_metadata=True) gives them.
py::dict volume_metadata(const Volume& v) {
  py::dict meta;
  meta["voxel_size"] = v.geometry.voxel_size;
  py::dict keys;
  for (const auto& [k, value] : v.keys) keys[py::str(k)] = value;
  meta["keys"] = keys;
  return meta;
}


// The result record of a reconstruction: the volume's header keys and
// voxel size, N, the input box, axis and centre parsed from the keys, the
// levels run, the Earth-view residual per channel, the timers, and the
// input's WCS cards resampled to the volume (FITS or HDU input; [] if none).
py::dict reconstruction_record(const ReconstructionOutput& r, const Volume& v) {
  py::dict meta = volume_metadata(v);
  meta["size"] = v.geometry.size.x;
  const auto numbers = [&](const char* key) {
    std::vector<double> out;
    std::istringstream in(v.key(key));
    for (double x; in >> x;) out.push_back(x);
    return out;
  };
  if (!v.key("nebula3d_input_box").empty()) {
    std::vector<long> box;
    for (double x : numbers("nebula3d_input_box")) box.push_back(std::lround(x));
    meta["input_box"] = box;
    meta["centre"] = py::tuple(py::cast(numbers("nebula3d_centre")));
    meta["axis_angle"] = std::atof(v.key("nebula3d_axis_angle").c_str());
    meta["symmetry"] = v.key("nebula3d_symmetry");
  }
  meta["levels"] = r.part.level_sizes;
  meta["residuals"] = r.part.residuals;
  meta["timers"] = py::dict(py::arg("prepare") = r.prepare_seconds, py::arg("solve") = r.part.solver_seconds);
  meta["wcs"] = r.fits_cards;
  return meta;
}

// nebula3d.Reconstruction: a run stepped from Python, level by level.
class PyReconstruction {
 public:
  PyReconstruction(const py::object& image, py::object progress, const py::kwargs& kw)
      : PyReconstruction(options_from(kw), image_argument(image), std::move(progress)) {}
  PyReconstruction(ReconstructionOptions o, const ImageArgument& a, py::object progress)
      : progress_(std::move(progress)) {
    if (o.ensemble > 0) throw py::value_error("Reconstruction steps one run: use reconstruct(..., ensemble=K)");
    o.image = a.path;
    run_released([&] { rec_ = std::make_unique<Reconstruction>(o, Comm::world(), a.photo); }, progress_);
  }
  int steps() const { return rec_->run().steps(); }
  int steps_done() const { return rec_->run().steps_done(); }
  bool done() const { return result_ || rec_->run().done(); }
  py::dict step() {
    StepReport r;
    busy([&] { r = rec_->run().step(); });
    return py::dict(py::arg("channel") = r.channel, py::arg("stage") = r.stage, py::arg("level_size") = r.level_size,
                    py::arg("iterations") = r.iterations, py::arg("constraint_residual") = r.constraint_residual,
                    py::arg("seconds") = r.seconds);
  }
  py::array_t<float> iterate() {
    if (result_) return from_volume(result_->second);
    Volume v;
    busy([&] { v = rec_->run().iterate(); });
    return from_volume(v);
  }
  py::tuple finish() {
    if (!result_) {
      busy([&] {
        ReconstructionOutput out = rec_->finish();
        Volume v = std::move(out.part).to_volume();  // the record needs the part's residuals, not its data
        result_.emplace(std::move(out), std::move(v));
      });
    }
    return py::make_tuple(from_volume(result_->second), reconstruction_record(result_->first, result_->second));
  }

 private:
  // One step at a time: the GIL is released while it runs.
  void busy(const std::function<void()>& work) {
    std::unique_lock lock(busy_, std::try_to_lock);
    if (!lock) throw std::runtime_error("this Reconstruction is running in another thread");
    run_released(work, progress_);
  }
  py::object progress_;
  std::unique_ptr<Reconstruction> rec_;
  std::optional<std::pair<ReconstructionOutput, Volume>> result_;
  std::mutex busy_;
};
}  // namespace

PYBIND11_MODULE(nebula3d, m) {
  m.doc() = "nebula3d: 3D emission volumes of nebulae from a single image (compressed sensing tomography)";
  m.attr("__version__") = NEB_VERSION;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  m.def(
      "read_image",
      [](const std::string& path, bool linear) { return from_image(read_image(path, {linear})); }, py::arg("path"),
      py::arg("linear") = false,
      "A PNG/JPEG/TIFF/FITS image as float32 [row, column] or [row, column, 3], rows from the top; 8/16-bit values "
      "decoded from sRGB unless linear.");
  m.def(
      "write_image",
      [](const std::string& path, const py::object& image) {
        const Image img = to_image(image);
        if (is_fits_path(path))
          write_fits_image(path, img);
        else if (lower_extension(path) == ".png")
          write_png(path, img, 16);
        else
          throw py::value_error("write_image writes .fits or .png, not '" + path + "'");
      },
      py::arg("path"), py::arg("image"), "FITS (raw floats) or 16-bit PNG (values in [0, 1]).");
  m.def(
      "read_volume",
      [](const std::string& path, bool with_metadata) -> py::object {
        const Volume v = read_volume(path);
        if (!with_metadata) return from_volume(v);
        return py::make_tuple(from_volume(v), volume_metadata(v));
      },
      py::arg("path"), py::arg("with_metadata") = false,
      "A volume (.nrrd .fits .vti .vdb .rawvolume) as float32 [z, y, x] (or [z, y, x, 3]); with_metadata: "
      "(array, {'voxel_size', 'keys'}).");
  m.def(
      "write_volume",
      [](const std::string& path, const py::object& volume, double voxel_size) {
        const Volume v = to_volume(volume, voxel_size);
        require_volume_extension(path);
        py::gil_scoped_release release;
        write_volume(path, v);
      },
      py::arg("path"), py::arg("volume"), py::arg("voxel_size") = 1.0, "Writes by extension, atomically.");
  m.def(
      "symmetry_views",
      [](const std::string& symmetry, int views, int size, double axis_angle, const std::string& distribution,
         double jitter, std::uint64_t seed) {
        CameraSetup c;
        c.symmetry = parse_symmetry(symmetry);
        c.distribution = parse_distribution(distribution);
        if (views < 1 || size < 1) throw py::value_error("views and size must be positive");
        c.views = views;
        c.width = c.height = size;
        c.axis_angle_deg = axis_angle;
        c.jitter = jitter >= 0 ? jitter : (c.symmetry == Symmetry::axial ? 4.0 : 0.0);
        c.seed = seed;
        py::list out;
        for (const View& v : make_symmetry_views(c)) out.append(view_to_dict(v));
        return out;
      },
      py::arg("symmetry") = "axial", py::arg("views") = 128, py::arg("size") = 128, py::arg("axis_angle") = 0.0,
      py::arg("distribution") = "random", py::arg("jitter") = -1.0, py::arg("seed") = 1,
      "The virtual cameras of `nebula3d reconstruct` (the first is the Earth view), as dicts.");
  m.def(
      "read_views",
      [](const std::string& path) {
        const ViewSet set = read_views_file(path);
        py::list views;
        for (const View& v : set.views) views.append(view_to_dict(v));
        py::dict volume;
        volume["size"] = std::vector<int>{set.volume.size.x, set.volume.size.y, set.volume.size.z};
        volume["voxel_size"] = set.volume.voxel_size;
        return py::make_tuple(volume, views);
      },
      py::arg("path"), "A views file (CONTRACT §4): ({'size', 'voxel_size'}, [view dicts]).");
  m.def(
      "project",
      [](const py::object& volume, const py::list& views, double voxel_size, const std::string& backend) {
        const Volume v = to_volume(volume, voxel_size);
        const std::vector<View> vs = views_from(views);
        const Backend b = choose_backend(backend);
        std::vector<Image> images;
        {
          py::gil_scoped_release release;
          images = project_volume(v, vs, b);
        }
        py::list out;
        for (const Image& img : images) out.append(from_image(img));
        return out;
      },
      py::arg("volume"), py::arg("views"), py::arg("voxel_size") = 1.0, py::arg("backend") = "auto",
      "Exact line integrals of the trilinear volume: one image per view (as `nebula3d project`).");
  m.def(
      "backproject",
      [](const py::list& images, const py::list& views, std::vector<int> shape, double voxel_size,
         const std::string& backend) {
        const std::vector<View> vs = views_from(views);
        if (images.size() != vs.size()) throw py::value_error("give one image per view");
        if (shape.size() != 3 || shape[0] < 1 || shape[1] < 1 || shape[2] < 1)
          throw py::value_error("shape must be (nz, ny, nx), positive");
        if (!(voxel_size > 0)) throw py::value_error("voxel_size must be positive");
        const VolumeGeometry g{{shape[2], shape[1], shape[0]}, voxel_size};
        const Projector layout(g, Box3::whole(g), vs);
        std::vector<float> flat(std::size_t(layout.range_size()));
        for (std::size_t k = 0; k < vs.size(); ++k) {
          const Image img = to_image(images[k], "images[" + std::to_string(k) + "]");
          if (img.width != vs[k].width || img.height != vs[k].height || img.channels != 1)
            throw py::value_error("images[" + std::to_string(k) + "] must be a " + std::to_string(vs[k].height) + "x" +
                                  std::to_string(vs[k].width) + " single-channel image, as its view says");
          std::copy(img.data.begin(), img.data.end(), flat.begin() + layout.image_offset(int(k)));
        }
        const Backend b = choose_backend(backend);
        Volume out;
        out.geometry = g;
        {
          py::gil_scoped_release release;
          const auto a = make_brick_operator(g, Box3::whole(g), vs, b);
          Field x = a->make_domain();
          a->adjoint(flat.data(), x);
          out.data = x.to_dense();
        }
        return from_volume(out);
      },
      py::arg("images"), py::arg("views"), py::arg("shape"), py::arg("voxel_size") = 1.0, py::arg("backend") = "auto",
      "The exact transpose of project: a [z, y, x] volume.");
  m.def(
      "render",
      [](const py::object& volume, double voxel_size, double azimuth, double elevation, double roll,
         const py::object& size, bool perspective, bool fisheye, double fov, double distance, double zoom,
         double absorption, const std::string& backend) {
        const Volume v = to_volume(volume, voxel_size);
        RenderOptions o;
        o.camera.azimuth = azimuth;
        o.camera.elevation = elevation;
        o.camera.roll = roll;
        if (!size.is_none()) {
          const auto wh = size.cast<std::vector<int>>();
          if (wh.size() != 2 || wh[0] < 1 || wh[1] < 1) throw py::value_error("size must be (width, height), positive");
          o.camera.width = wh[0];
          o.camera.height = wh[1];
        }
        if (perspective && fisheye) throw py::value_error("give perspective or fisheye, not both");
        o.camera.projection = perspective ? Projection::perspective : fisheye ? Projection::fisheye : Projection::orthographic;
        o.camera.fov_deg = fov;
        o.camera.distance = distance;
        if (!(zoom > 0)) throw py::value_error("zoom must be positive");
        o.camera.zoom = zoom;
        o.absorption = absorption;
        const Backend b = choose_backend(backend);
        Image raw;
        {
          py::gil_scoped_release release;
          raw = render(v, o, b);
        }
        return from_image(raw);
      },
      py::arg("volume"), py::arg("voxel_size") = 1.0, py::arg("azimuth") = 0.0, py::arg("elevation") = 0.0,
      py::arg("roll") = 0.0, py::arg("size") = py::none(), py::arg("perspective") = false, py::arg("fisheye") = false,
      py::arg("fov") = 40.0, py::arg("distance") = 3.0, py::arg("zoom") = 1.0, py::arg("absorption") = 0.0,
      py::arg("backend") = "auto",
      "The raw float render that `nebula3d render ... -o X.fits` writes (the options of `nebula3d render`).");
  m.def(
      "tone_map",
      [](const py::object& image, double exposure, double percentile, double gamma, bool log) {
        ToneMap t;
        t.exposure = exposure;
        t.percentile = percentile;
        t.gamma = gamma;
        t.log = log;
        return from_image(tone_map(to_image(image), t));
      },
      py::arg("image"), py::arg("exposure") = 0.0, py::arg("percentile") = 99.99, py::arg("gamma") = 0.0,
      py::arg("log") = false,
      "render's PNG display mapping: to [0, 1] (white: the percentile of each pixel's brightest channel), sRGB unless gamma or log.");
  m.def(
      "reconstruct",
      [](const py::object& image, const py::object& progress, bool with_metadata, const py::kwargs& kw) -> py::object {
        ReconstructionOptions o = options_from(kw);
        const ImageArgument a = image_argument(image);
        if (o.ensemble == 0) {
          py::tuple out = PyReconstruction(o, a, progress).finish();
          return with_metadata ? py::object(out) : py::object(out[0]);
        }
        // --ensemble K: the mean, and in the record the luminance's std.
        o.image = a.path;
        EnsembleOutput e;
        run_released([&] { e = reconstruct_ensemble(o, Comm::world(), a.photo); }, progress);
        const Volume mean = std::move(e.mean.part).to_volume();
        if (!with_metadata) return from_volume(mean);
        py::dict meta = reconstruction_record(e.mean, mean);
        meta["std"] = from_volume(std::move(e.std).to_volume());
        meta["ensemble_varied"] = e.varied;
        return py::make_tuple(from_volume(mean), meta);
      },
      py::arg("image"), py::kw_only(), py::arg("progress") = py::none(), py::arg("with_metadata") = false,
      "`nebula3d reconstruct` in memory (no file is written) on a numpy image, a path or an astropy HDU: every CLI "
      "option as a keyword (views=64, axis_angle='auto', keep_stars=True, ...). progress(what, done, total) is "
      "called as it goes. Returns the volume [z, y, x] (or [z, y, x, 3]); with_metadata: (volume, record), the "
      "record a dict: voxel_size, keys (the NRRD header's), size, input_box, centre, axis_angle, symmetry, levels, "
      "residuals, timers, wcs.");
  py::class_<PyReconstruction>(m, "Reconstruction",
                               "A reconstruction stepped level by level: Reconstruction(image, progress=None, "
                               "**options) prepares it (the options of reconstruct); step() runs one level of one "
                               "channel, coarse to fine, or the hold at N; iterate() is the channel's volume so far; "
                               "finish() runs the rest and returns (volume, record).")
      .def(py::init<const py::object&, py::object, const py::kwargs&>(), py::arg("image"), py::kw_only(),
           py::arg("progress") = py::none())
      .def_property_readonly("steps", &PyReconstruction::steps, "steps in all (channels x (levels + the hold))")
      .def_property_readonly("steps_done", &PyReconstruction::steps_done)
      .def_property_readonly("done", &PyReconstruction::done)
      .def("step", &PyReconstruction::step,
           "Runs the next step; returns {channel, stage, level_size, iterations, constraint_residual, seconds}.")
      .def("iterate", &PyReconstruction::iterate,
           "The volume of the channel in progress on its current level's grid, or of the last channel finished.")
      .def("finish", &PyReconstruction::finish, "Runs the steps left; returns (volume, record) as "
                                                "reconstruct(..., with_metadata=True) does.");
  m.def(
      "compare",
      [](const std::string& image, const std::string& volume, bool no_background, bool linear,
         const std::string& backend, int tile, bool sheet) {
        const Volume v = read_volume(volume);
        const CompareOptions o{no_background, linear, choose_backend(backend), tile};
        Comparison c;
        {
          py::gil_scoped_release release;
          c = compare_with_photograph(image, v, volume, o);
        }
        py::dict out = py::module_::import("json").attr("loads")(c.to_json().dump());
        if (sheet) out["sheet"] = from_image(c.sheet);
        return out;
      },
      py::arg("image"), py::arg("volume"), py::kw_only(), py::arg("no_background") = false, py::arg("linear") = false,
      py::arg("backend") = "auto", py::arg("tile") = 0, py::arg("sheet") = false,
      "`nebula3d compare`'s figures for a photograph and its reconstruction (paths; the volume's recorded "
      "preparation is replayed), as the dict `--json` writes; sheet=True adds the sheet (sRGB float image).");
  m.def(
      "info", [] {
        std::string s;
        for (const std::string& l : backend_report()) s += l + "\n";
        return s;
      },
      "The backends and devices, as `nebula3d info` lists them.");
}
