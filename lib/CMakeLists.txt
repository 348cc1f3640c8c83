add_library(directlight
  src/alpha_model.cpp
  src/animation.cpp
  src/brdf.cpp
  src/direct_lighting.cpp
  src/display_transform.cpp
  src/image_io.cpp
  src/import_gltf.cpp
  src/import_obj.cpp
  src/light_samplers.cpp
  src/light_tree.cpp
  src/luminaire.cpp
  src/reference_data.cpp
  src/render.cpp
  src/rng.cpp
  src/sampler.cpp
  src/scene.cpp
  src/scene_description.cpp
  src/scene_loader.cpp
  src/sphere_sampling.cpp
  src/temporary_file.cpp
  src/triangle_sampling.cpp
)
add_library(directlight::directlight ALIAS directlight)

# The shipped OCIO config, compiled in: OCIO 2.1 has no built-in configs to fall back on.
set(DL_OCIO_CONFIG ${PROJECT_SOURCE_DIR}/share/ocio/config.ocio)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${DL_OCIO_CONFIG})
file(READ ${DL_OCIO_CONFIG} DL_OCIO_CONFIG_TEXT)
configure_file(src/builtin_ocio_config.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/builtin_ocio_config.h @ONLY)
set_target_properties(directlight PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  CXX_VISIBILITY_PRESET default EXPORT_NAME directlight)
target_compile_features(directlight PUBLIC cxx_std_20)
target_include_directories(directlight
  PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE src ${CMAKE_CURRENT_BINARY_DIR}/generated)
# glm is the only dependency the public headers expose.
target_link_libraries(directlight
  PUBLIC glm::glm
  PRIVATE $<BUILD_INTERFACE:dl_warnings> embree TBB::tbb OpenImageIO::OpenImageIO
          PkgConfig::OpenColorIO nlohmann_json::nlohmann_json tinyobjloader::tinyobjloader
          TinyGLTF::TinyGLTF)

# --- Install: headers, library, CMake package, pkg-config file ---
install(TARGETS directlight EXPORT directlightTargets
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
# The .pc file finds its prefix from its own place, so `cmake --install --prefix` relocates it.
file(RELATIVE_PATH DL_PC_TO_PREFIX ${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
configure_file(${PROJECT_SOURCE_DIR}/cmake/directlight.pc.in
               ${CMAKE_CURRENT_BINARY_DIR}/directlight.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/directlight.pc
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
