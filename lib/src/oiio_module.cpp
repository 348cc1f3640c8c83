// Finding and loading the OpenImageIO module (oiio_image.h).

#include "oiio_image.h"

#include <directlight/error.h>

#ifndef DL_OIIO_LINKED
#include <dlfcn.h>

#include <filesystem>
#include <mutex>
#endif

namespace dl::detail {

#ifdef DL_OIIO_LINKED

const OiioModule& oiio_module() {
  static const OiioModule linked{&dl_oiio_encode, &dl_oiio_is_complete};
  return linked;
}

#else

namespace {

// The module sits in `directlight/` beside the library that holds this function, in the build
// tree and once installed alike.
std::filesystem::path module_file() {
  Dl_info info{};
  if (!dladdr(reinterpret_cast<const void*>(&module_file), &info) || !info.dli_fname)
    throw Error("cannot find libdirectlight's own file to load its OpenImageIO module");
  return std::filesystem::path(info.dli_fname).parent_path() / "directlight" / "libdirectlight_oiio.so";
}

OiioModule load() {
  const std::filesystem::path file = module_file();
  // Never closed: the module lives as long as the process.
  void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (!handle)
    throw Error("cannot load libdirectlight's OpenImageIO module for display images: " +
                std::string(dlerror()));
  OiioModule m{};
  m.encode = reinterpret_cast<decltype(m.encode)>(dlsym(handle, "dl_oiio_encode"));
  m.is_complete = reinterpret_cast<decltype(m.is_complete)>(dlsym(handle, "dl_oiio_is_complete"));
  if (!m.encode || !m.is_complete) throw Error(file.string() + ": not libdirectlight's OpenImageIO module");
  return m;
}

}  // namespace

const OiioModule& oiio_module() {
  // Loaded once; a failure is reported again on the next call rather than remembered.
  static std::mutex mutex;
  static OiioModule module{};
  std::lock_guard lock(mutex);
  if (!module.encode) module = load();
  return module;
}

#endif

}  // namespace dl::detail
