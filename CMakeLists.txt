cmake_minimum_required(VERSION 3.25)
project(directlight VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Shirley & Wang direct lighting by Monte Carlo integration")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(DL_TOP_LEVEL OFF)
if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(DL_TOP_LEVEL ON)
endif()

option(BUILD_SHARED_LIBS "Build libdirectlight as a shared library" ON)
option(DL_BUILD_TESTS "Build the tests" ${DL_TOP_LEVEL})
option(DL_BUILD_BENCH "Build the benchmarks" ${DL_TOP_LEVEL})
# dlrender and dlfit; OFF builds the libraries (and the tests that need no tool) without CLI11
# and Ceres.
option(DL_BUILD_TOOLS "Build the command-line tools dlrender and dlfit" ON)
# Warnings are errors in CI (which sets CI=true) and for anyone who asks.
if(DEFINED ENV{CI})
  set(_dl_werror ON)
else()
  set(_dl_werror OFF)
endif()
option(DL_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" ${_dl_werror})
set(DL_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address;undefined")
option(DL_FUZZ "Build the libFuzzer targets in fuzz/ (clang; the fuzz preset)" OFF)

# --- Dependencies (Debian 12 packages; scripts/install-deps.sh installs them) ---
find_package(glm CONFIG REQUIRED)
find_package(embree 3 CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(OpenImageIO CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)  # EXR files without loading OpenImageIO (exr_image.h)
# Debian 12's OpenImageIO package lists /usr/include/opencv4 among its include directories
# although OpenCV is not one of its dependencies; drop include directories that do not exist.
get_target_property(_dl_oiio_inc OpenImageIO::OpenImageIO INTERFACE_INCLUDE_DIRECTORIES)
list(FILTER _dl_oiio_inc EXCLUDE REGEX "opencv4")
set_target_properties(OpenImageIO::OpenImageIO PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_dl_oiio_inc}")
# Debian 12's OpenColorIOConfig.cmake sits in /usr/share/cmake and computes its prefix as "/",
# so its target points at /include: take OCIO from its pkg-config file instead.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OpenColorIO REQUIRED IMPORTED_TARGET OpenColorIO>=2.1)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(tinyobjloader CONFIG REQUIRED)
find_package(TinyGLTF CONFIG REQUIRED)
if(DL_BUILD_TOOLS)
  find_package(CLI11 CONFIG REQUIRED)
  # dlfit: the alpha fit (Debian 12: libceres-dev 2.1, which ships a CMake config).
  find_package(Ceres REQUIRED)
endif()

# --- Build flags shared by every target of the project (never exported) ---
add_library(dl_warnings INTERFACE)
target_compile_options(dl_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
  -Woverloaded-virtual -Wdouble-promotion -Wimplicit-fallthrough
  # GCC 12 reports -Wrestrict false positives inside libstdc++'s std::string (GCC bug 105329);
  # clang (the fuzz preset) has no such warning and refuses to name it.
  $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>
  $<$<BOOL:${DL_WARNINGS_AS_ERRORS}>:-Werror>)
if(DL_SANITIZE)
  list(JOIN DL_SANITIZE "," _dl_san)
  # The sanitizers' instrumentation makes GCC 12's -Wmaybe-uninitialized report libstdc++
  # internals (std::optional of a shared_ptr holder, std::regex) that are initialized.
  target_compile_options(dl_warnings INTERFACE -fsanitize=${_dl_san} -fno-omit-frame-pointer
                         -fno-sanitize-recover=all $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  target_link_options(dl_warnings INTERFACE -fsanitize=${_dl_san})
endif()

add_subdirectory(lib)
if(DL_BUILD_TOOLS)
  add_subdirectory(tools)
endif()

if(DL_TOP_LEVEL AND DL_BUILD_TOOLS)
  include(cmake/render_examples.cmake)
endif()
if(DL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(DL_FUZZ)
  enable_testing()
  add_subdirectory(fuzz)
endif()
if(DL_BUILD_BENCH)
  find_package(benchmark CONFIG)
  if(benchmark_FOUND AND EXISTS ${PROJECT_SOURCE_DIR}/bench/CMakeLists.txt)
    add_subdirectory(bench)
  endif()
endif()
