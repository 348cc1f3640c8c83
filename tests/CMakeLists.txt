find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# One GoogleTest binary per subject, named after it.
set(DL_TESTS alpha_model_test animation_test bsdf_test direct_lighting_test estimator_test import_test light_sampler_test
  mis_test sampler_test
  luminaire_sampling_test
  render_test scene_loader_test scene_test)
foreach(name IN LISTS DL_TESTS)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cpp)
    add_executable(${name} ${name}.cpp)
    # Tests may reach past the public API into the libraries it hides (reading images back).
    target_link_libraries(${name} PRIVATE directlight::directlight GTest::gtest_main dl_warnings
      OpenImageIO::OpenImageIO TinyGLTF::TinyGLTF tinyobjloader::tinyobjloader)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/lib/src)
    target_compile_definitions(${name} PRIVATE
      DL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
  endif()
endforeach()
# The library's defaults against dlrender's: needs the tool.
if(TARGET dlrender)
  add_executable(defaults_test defaults_test.cpp)
  target_link_libraries(defaults_test PRIVATE directlight::directlight GTest::gtest_main dl_warnings
    OpenImageIO::OpenImageIO)
  target_compile_definitions(defaults_test PRIVATE DL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    DLRENDER="$<TARGET_FILE:dlrender>")
  add_dependencies(defaults_test dlrender)
  gtest_discover_tests(defaults_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endif()
# Tests that take minutes under the sanitizers (10-20x slower there): labelled `slow`, which the
# asan test preset leaves out; every other preset runs them. Discovered tests exist only when
# CTest reads them, so the label is set by a file it reads after the discovered lists.
set(DL_SLOW_TESTS LightSampler.ChoiceFitsThePmf LightTree.EveryLuminaireThatCanContributeHasAPositivePmf
  LightTree.UnionOnManyLuminairesMatchesPerLight)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/slow_tests.cmake
  "set_tests_properties(${DL_SLOW_TESTS} PROPERTIES LABELS slow)\n")
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/slow_tests.cmake)
# Tests of internals the library does not export: their own copy of the sources they test.
target_sources(luminaire_sampling_test PRIVATE
  ${PROJECT_SOURCE_DIR}/lib/src/triangle_sampling.cpp ${PROJECT_SOURCE_DIR}/lib/src/sphere_sampling.cpp)
target_sources(import_test PRIVATE
  ${PROJECT_SOURCE_DIR}/lib/src/import_obj.cpp ${PROJECT_SOURCE_DIR}/lib/src/import_gltf.cpp)

# --- The installed package, used as a user would: find_package and pkg-config ---
set(DL_INSTALL_TREE ${CMAKE_BINARY_DIR}/consumer/install)
set(_dl_consumer_flags "")
if(DL_SANITIZE)
  list(JOIN DL_SANITIZE "," _dl_san)
  set(_dl_consumer_flags "-fsanitize=${_dl_san}")
endif()
add_test(NAME consumer.install
  COMMAND ${CMAKE_COMMAND} --install ${CMAKE_BINARY_DIR} --prefix ${DL_INSTALL_TREE})
set_tests_properties(consumer.install PROPERTIES FIXTURES_SETUP dl_installed)
add_test(NAME consumer.find_package
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test ${CMAKE_CURRENT_SOURCE_DIR}/consumer
    ${CMAKE_BINARY_DIR}/consumer/build --build-generator ${CMAKE_GENERATOR}
    --build-options -DCMAKE_PREFIX_PATH=${DL_INSTALL_TREE} -DCMAKE_BUILD_TYPE=Release
      "-DCMAKE_CXX_FLAGS=${_dl_consumer_flags}"
    --test-command consumer ${CMAKE_CURRENT_SOURCE_DIR}/consumer/scene.json)
set_tests_properties(consumer.find_package PROPERTIES FIXTURES_REQUIRED dl_installed)
# The installed tools start and render with nothing but their RUNPATH (no LD_LIBRARY_PATH).
add_test(NAME consumer.installed_tools
  COMMAND sh -c "env -u LD_LIBRARY_PATH ${DL_INSTALL_TREE}/${CMAKE_INSTALL_BINDIR}/dlrender --version \
    && env -u LD_LIBRARY_PATH ${DL_INSTALL_TREE}/${CMAKE_INSTALL_BINDIR}/dlfit --version \
    && env -u LD_LIBRARY_PATH ${DL_INSTALL_TREE}/${CMAKE_INSTALL_BINDIR}/dlrender \
       ${CMAKE_CURRENT_SOURCE_DIR}/consumer/scene.json --spp 1 --resolution 8x8 -q \
       -o ${CMAKE_BINARY_DIR}/consumer/installed_tools.png")
set_tests_properties(consumer.installed_tools PROPERTIES FIXTURES_REQUIRED dl_installed)
add_test(NAME example.own_loop
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test ${PROJECT_SOURCE_DIR}/examples/own_loop
    ${CMAKE_BINARY_DIR}/examples/own_loop --build-generator ${CMAKE_GENERATOR}
    --build-options -DCMAKE_PREFIX_PATH=${DL_INSTALL_TREE} -DCMAKE_BUILD_TYPE=Release
      "-DCMAKE_CXX_FLAGS=${_dl_consumer_flags}"
    --test-command own_loop ${PROJECT_SOURCE_DIR}/scenes/cornell2.json 8)
set_tests_properties(example.own_loop PROPERTIES FIXTURES_REQUIRED dl_installed)
add_test(NAME consumer.pkg_config
  COMMAND sh -c "${CMAKE_CXX_COMPILER} -std=c++20 ${_dl_consumer_flags} \
    ${CMAKE_CURRENT_SOURCE_DIR}/consumer/pkgconfig_main.cpp -o ${CMAKE_BINARY_DIR}/consumer/pc \
    $(pkg-config --cflags --libs directlight) -Wl,-rpath,${DL_INSTALL_TREE}/${CMAKE_INSTALL_LIBDIR} \
    && ${CMAKE_BINARY_DIR}/consumer/pc")
set_tests_properties(consumer.pkg_config PROPERTIES FIXTURES_REQUIRED dl_installed
  ENVIRONMENT "PKG_CONFIG_PATH=${DL_INSTALL_TREE}/${CMAKE_INSTALL_LIBDIR}/pkgconfig")

# --- Python tests (pytest in the project's .venv): dlrender end to end, the batch package ---
set(DL_PYTHON ${PROJECT_SOURCE_DIR}/.venv/bin/python)
if(EXISTS ${DL_PYTHON})
  add_test(NAME python.pytest
    COMMAND ${DL_PYTHON} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # Labelled `python`, which the asan test preset leaves out: the release suite runs them, they
  # take 5 minutes against the sanitized tools, and their memory-limit test (ulimit -v) cannot
  # run under ASan, whose shadow memory needs terabytes of address space.
  set_tests_properties(python.pytest PROPERTIES TIMEOUT 900 LABELS python
    ENVIRONMENT "DLRENDER=$<TARGET_FILE:dlrender>")
else()
  message(WARNING "No ${DL_PYTHON}: run scripts/install-deps.sh; the Python tests are not registered")
endif()

# --- dlfit: the fit's library (tools/dlfit/fit.h) called directly, and the tool for pytest ---
if(TARGET dlfit_fit)
  add_executable(dlfit_test dlfit_test.cpp)
  target_link_libraries(dlfit_test PRIVATE dlfit_fit GTest::gtest_main dl_warnings)
  gtest_discover_tests(dlfit_test TEST_PREFIX "dlfit." DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endif()
if(TEST python.pytest)
  set_property(TEST python.pytest APPEND PROPERTY ENVIRONMENT "DLFIT=$<TARGET_FILE:dlfit>")
endif()
