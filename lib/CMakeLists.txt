# Two libraries, so that a renderer that builds its scenes in code links no image or scene-file
# library: directlight::core (scene, lights, estimators, render, reference data; Embree, TBB,
# GLM) and directlight::io on top of it (scene files, images, colour; OpenImageIO, OpenColorIO,
# OpenEXR, tinygltf, tinyobjloader). directlight::directlight is both, for existing users.
add_library(directlight_core
  src/alpha_model.cpp
  src/animation.cpp
  src/bsdf.cpp
  src/cpu_kernels.cpp
  src/direct_lighting.cpp
  src/light_samplers.cpp
  src/light_tree.cpp
  src/luminaire.cpp
  src/owen_scramble_avx2.cpp
  src/reference_data.cpp
  src/reference_gathering.cpp
  src/render.cpp
  src/render_settings.cpp
  src/rng.cpp
  src/sampler.cpp
  src/scene.cpp
  src/scene_description.cpp
  src/sphere_sampling.cpp
  src/temporary_file.cpp
  src/triangle_sampling.cpp
  src/tree_importance_avx2.cpp
  src/tree_importance_sse.cpp
)
# The AVX2 kernels: the light tree's (tree_importance.h) and the Sobol sampler's scramble
# (owen_scramble.h), each called only where the CPU has AVX2.
set_source_files_properties(src/tree_importance_avx2.cpp src/owen_scramble_avx2.cpp PROPERTIES COMPILE_OPTIONS -mavx2)
add_library(directlight::core ALIAS directlight_core)
add_library(directlight_io
  src/display_transform.cpp
  src/exr_image.cpp
  src/image_io.cpp
  src/import_gltf.cpp
  src/import_obj.cpp
  src/oiio_module.cpp
  src/scene_loader.cpp
)
add_library(directlight::io ALIAS directlight_io)
add_library(directlight INTERFACE)
add_library(directlight::directlight ALIAS directlight)
target_link_libraries(directlight INTERFACE directlight_core directlight_io)

# The shipped OCIO config, compiled in: OCIO 2.1 has no built-in configs to fall back on.
set(DL_OCIO_CONFIG ${PROJECT_SOURCE_DIR}/share/ocio/config.ocio)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${DL_OCIO_CONFIG})
file(READ ${DL_OCIO_CONFIG} DL_OCIO_CONFIG_TEXT)
configure_file(src/builtin_ocio_config.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/builtin_ocio_config.h @ONLY)
foreach(part IN ITEMS core io)
  set_target_properties(directlight_${part} PROPERTIES
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
    # Only what DL_API marks (directlight/export.h) is exported.
    CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON EXPORT_NAME ${part})
  target_compile_features(directlight_${part} PUBLIC cxx_std_20)
  target_include_directories(directlight_${part}
    PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE src)
  # Load only what is used: no NEEDED entry for a library none of our code calls.
  target_link_options(directlight_${part} PRIVATE LINKER:--as-needed)
  # The library's calls to its own exported functions bind to them, not through the PLT to
  # whatever another library might interpose (which it may not): the compiler may then inline
  # them (Sampler::dimension_seed into get2d) and the linker calls them directly. And no errno
  # from math: a sqrt is one instruction, without a branch to libm for negative arguments.
  # 1.6-2 % fewer instructions per sample (cornell2, sunroom), the same images.
  target_compile_options(directlight_${part} PRIVATE -fno-semantic-interposition -fno-math-errno)
  target_link_options(directlight_${part} PRIVATE LINKER:-Bsymbolic-functions)
endforeach()
# glm is the only dependency the public headers expose. nlohmann-json is header-only
# (input_checks.h's parser, and alpha_model.cpp's params.json): nothing of it is linked.
target_link_libraries(directlight_core
  PUBLIC glm::glm
  PRIVATE $<BUILD_INTERFACE:dl_warnings> embree TBB::tbb $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
target_include_directories(directlight_io PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(directlight_io
  PUBLIC directlight_core
  PRIVATE $<BUILD_INTERFACE:dl_warnings> OpenEXR::OpenEXR OpenImageIO::OpenImageIO_Util
          PkgConfig::OpenColorIO nlohmann_json::nlohmann_json tinyobjloader::tinyobjloader
          TinyGLTF::TinyGLTF ${CMAKE_DL_LIBS})
# An installed libdirectlight_io finds libdirectlight_core beside it: an executable's RUNPATH
# covers its own NEEDED entries only, not those of the libraries it loads.
set_target_properties(directlight_io PROPERTIES INSTALL_RPATH "$ORIGIN")

# Display images (.png, .jpg, .tif) go through OpenImageIO, whose plugins' 260 libraries take
# 0.4 s to load: a shared libdirectlight loads it from a module of its own on the first display
# image (src/oiio_image.h); a static one links it in.
if(BUILD_SHARED_LIBS)
  add_library(directlight_oiio MODULE src/oiio_image.cpp)
  set_target_properties(directlight_oiio PROPERTIES
    LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/directlight CXX_VISIBILITY_PRESET hidden)
  target_include_directories(directlight_oiio PRIVATE include src)
  target_link_libraries(directlight_oiio PRIVATE dl_warnings glm::glm OpenImageIO::OpenImageIO)
  target_link_options(directlight_oiio PRIVATE LINKER:--as-needed)
  add_dependencies(directlight_io directlight_oiio)  # whatever runs the library can write images
  install(TARGETS directlight_oiio LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/directlight)
else()
  target_sources(directlight_io PRIVATE src/oiio_image.cpp)
  target_compile_definitions(directlight_io PRIVATE DL_OIIO_LINKED)
  target_link_libraries(directlight_io PRIVATE OpenImageIO::OpenImageIO)
endif()

# --- Install: headers, libraries, CMake package, pkg-config files ---
install(TARGETS directlight_core directlight_io directlight EXPORT directlightTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/directlight DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${DL_OCIO_CONFIG} DESTINATION ${CMAKE_INSTALL_DATADIR}/directlight/ocio)
set(DL_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/directlight)
install(EXPORT directlightTargets NAMESPACE directlight:: DESTINATION ${DL_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/directlightConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/directlightConfig.cmake INSTALL_DESTINATION ${DL_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/directlightConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/directlightConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/directlightConfigVersion.cmake
        DESTINATION ${DL_CMAKE_DIR})
# One .pc file per target: directlight-core, directlight-io and directlight (both). Each finds
# its prefix from its own place, so `cmake --install --prefix` relocates it.
file(RELATIVE_PATH DL_PC_TO_PREFIX ${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
foreach(pc IN ITEMS directlight-core directlight-io directlight)
  configure_file(${PROJECT_SOURCE_DIR}/cmake/${pc}.pc.in ${CMAKE_CURRENT_BINARY_DIR}/${pc}.pc @ONLY)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/${pc}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endforeach()
