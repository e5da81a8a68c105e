"""The Python module's build for pip: CMake builds the pybind11 target
nebula3d_python (src/CMakeLists.txt) and setuptools installs the one .so.

    python3 -m pip install --no-build-isolation .

NEB_BUILD_DIR reuses a configured CMake build folder (scripts/test passes
build/); otherwise the module is built in build-python/ (about 5 minutes on
2 cores, once). Everything comes from Debian's packages (scripts/deps), so
it works offline.
"""
import os
import pathlib
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = pathlib.Path(__file__).parent.resolve()


class CMakeExtension(Extension):
    def __init__(self, name):
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        build = pathlib.Path(os.environ.get("NEB_BUILD_DIR") or ROOT / "build-python").resolve()
        if not (build / "CMakeCache.txt").exists():
            subprocess.check_call(["cmake", "-S", str(ROOT), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                                   "-DNEB_PYTHON=ON", "-DPython3_EXECUTABLE=" + sys.executable])
        jobs = str(os.cpu_count() or 2)
        subprocess.check_call(["cmake", "--build", str(build), "--target", "nebula3d_python", "-j", jobs])
        suffix = self.get_ext_filename(ext.name)[len(ext.name):]  # e.g. .cpython-311-x86_64-linux-gnu.so
        built = build / "python" / ("nebula3d" + suffix)
        if not built.exists():
            sys.exit(f"setup.py: CMake did not build {built} (is pybind11-dev installed? scripts/deps)")
        dest = pathlib.Path(self.get_ext_fullpath(ext.name))
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, dest)


setup(
    ext_modules=[CMakeExtension("nebula3d")],
    cmdclass={"build_ext": CMakeBuild},
    # setuptools' scratch goes beside CMake's build/, not into it.
    options={"build": {"build_base": "build-setuptools"}, "egg_info": {"egg_base": "build-setuptools"}},
    zip_safe=False,
)
