# The compiled physics core of drill_env: the extension module drill_env._core (C++17,
# nanobind).  scikit-build-core runs this file during `pip install` (pyproject.toml,
# [tool.scikit-build]); the C++ sources live in cpp/ (include/drill_core: the physics,
# header-only; bindings: the Python module).
cmake_minimum_required(VERSION 3.18...3.31)
project(${SKBUILD_PROJECT_NAME} VERSION ${SKBUILD_PROJECT_VERSION} LANGUAGES NONE)

# A clear message when no C++ compiler is found, instead of CMake's generic one.
include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  message(FATAL_ERROR
    "drill_env builds a C++17 extension (drill_env._core) and no C++ compiler was found.\n"
    "Install one and run pip again:\n"
    "  Debian/Ubuntu: apt-get install g++      Fedora: dnf install gcc-c++\n"
    "  macOS: xcode-select --install           Windows: Visual Studio Build Tools (C++ workload)\n"
    "or point the CXX environment variable at a compiler.")
endif()
enable_language(CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# NOMINSIZE: optimise for speed (nanobind's default is -Os); NB_STATIC: libnanobind linked in.
nanobind_add_module(_core NB_STATIC NOMINSIZE cpp/bindings/core.cpp)
target_include_directories(_core PRIVATE cpp/include)

# Strict IEEE arithmetic, as the Numba ufuncs it must reproduce bit for bit: no fast-math
# (none of these compilers turns it on by default) and no contraction of a * b + c into a
# fused multiply-add (GCC's default for C++ is -ffp-contract=fast and Clang's "on": both
# contract wherever the target has FMA, e.g. aarch64 Linux and arm64 macOS; MSVC's
# /fp:precise does not contract since Visual Studio 2022).
if(MSVC)
  target_compile_options(_core PRIVATE /fp:precise)
else()
  target_compile_options(_core PRIVATE -ffp-contract=off -fno-fast-math)
endif()

install(TARGETS _core LIBRARY DESTINATION drill_env)
