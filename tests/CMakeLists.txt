find_package(GTest CONFIG REQUIRED)
include(GoogleTest)

# One GoogleTest binary per subject, named after it.
set(DL_TESTS alpha_model_test animation_test bsdf_test camera_test direct_lighting_test estimator_test
  import_test light_sampler_test mis_test owen_scramble_test sampler_test
  luminaire_sampling_test
  render_test scene_loader_test scene_test tree_importance_test visibility_grid_test)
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
# The parallel light tree's build against the serial one: arenas of 1 and 2 threads.
target_link_libraries(light_sampler_test PRIVATE TBB::tbb)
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
target_sources(tree_importance_test PRIVATE
  ${PROJECT_SOURCE_DIR}/lib/src/tree_importance_sse.cpp ${PROJECT_SOURCE_DIR}/lib/src/tree_importance_avx2.cpp)
target_sources(owen_scramble_test PRIVATE ${PROJECT_SOURCE_DIR}/lib/src/owen_scramble_avx2.cpp)
target_sources(sampler_test PRIVATE ${PROJECT_SOURCE_DIR}/lib/src/sampler.cpp
  ${PROJECT_SOURCE_DIR}/lib/src/cpu_kernels.cpp ${PROJECT_SOURCE_DIR}/lib/src/owen_scramble_avx2.cpp)
set_source_files_properties(${PROJECT_SOURCE_DIR}/lib/src/tree_importance_avx2.cpp
  ${PROJECT_SOURCE_DIR}/lib/src/owen_scramble_avx2.cpp PROPERTIES COMPILE_OPTIONS -mavx2)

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
set_tests_properties(consumer.find_package PROPERTIES FIXTURES_REQUIRED dl_installed
  FIXTURES_SETUP dl_consumer_built)
# The same project's program that links directlight::core alone: it renders, and loads nothing
# of the io layer (OpenImageIO, OpenColorIO, OpenEXR, libdirectlight_io).
add_test(NAME consumer.core_alone
  COMMAND ${CMAKE_COMMAND} -DEXE=${CMAKE_BINARY_DIR}/consumer/build/consumer_core
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_core_alone.cmake)
set_tests_properties(consumer.core_alone PROPERTIES FIXTURES_REQUIRED dl_consumer_built)
# The installed tools start and render with nothing but their RUNPATH (no LD_LIBRARY_PATH).
if(TARGET dlrender)
  add_test(NAME consumer.installed_tools
    COMMAND sh -c "env -u LD_LIBRARY_PATH ${DL_INSTALL_TREE}/${CMAKE_INSTALL_BINDIR}/dlrender --version \
      && env -u LD_LIBRARY_PATH ${DL_INSTALL_TREE}/${CMAKE_INSTALL_BINDIR}/dlfit --version \
      && env -u LD_LIBRARY_PATH ${DL_INSTALL_TREE}/${CMAKE_INSTALL_BINDIR}/dlrender \
         ${CMAKE_CURRENT_SOURCE_DIR}/consumer/scene.json --spp 1 --resolution 8x8 -q \
         -o ${CMAKE_BINARY_DIR}/consumer/installed_tools.png")
  set_tests_properties(consumer.installed_tools PROPERTIES FIXTURES_REQUIRED dl_installed)
endif()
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
# directlight-core.pc alone: no io library on the link line, and none loaded.
add_test(NAME consumer.pkg_config_core
  COMMAND sh -c "${CMAKE_CXX_COMPILER} -std=c++20 ${_dl_consumer_flags} \
    ${CMAKE_CURRENT_SOURCE_DIR}/consumer/core_main.cpp -o ${CMAKE_BINARY_DIR}/consumer/pc_core \
    $(pkg-config --cflags --libs directlight-core) -Wl,-rpath,${DL_INSTALL_TREE}/${CMAKE_INSTALL_LIBDIR} \
    && ! pkg-config --libs directlight-core | grep -q directlight_io \
    && ${CMAKE_COMMAND} -DEXE=${CMAKE_BINARY_DIR}/consumer/pc_core \
       -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_core_alone.cmake")
set_tests_properties(consumer.pkg_config consumer.pkg_config_core PROPERTIES
  FIXTURES_REQUIRED dl_installed
  ENVIRONMENT "PKG_CONFIG_PATH=${DL_INSTALL_TREE}/${CMAKE_INSTALL_LIBDIR}/pkgconfig")

# --- DL_BUILD_TOOLS=OFF: the libraries configure and build without CLI11 and Ceres ---
# A scratch build beside this one (the same depth, so that ccache's relative paths match and its
# compiles are cache hits), with the finding of CLI11 and Ceres disabled.
set(_dl_no_tools ${CMAKE_BINARY_DIR}-without-tools)
set(_dl_launcher "")
if(CMAKE_CXX_COMPILER_LAUNCHER)
  set(_dl_launcher "-DCMAKE_CXX_COMPILER_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}")
endif()
add_test(NAME build.without_tools
  COMMAND sh -c "${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR} -B ${_dl_no_tools} -G '${CMAKE_GENERATOR}' \
      -DCMAKE_BUILD_TYPE=${CMAKE_BUILD_TYPE} '-DDL_SANITIZE=${DL_SANITIZE}' \
      -DDL_WARNINGS_AS_ERRORS=${DL_WARNINGS_AS_ERRORS} -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER} \
      ${_dl_launcher} \
      -DDL_BUILD_TOOLS=OFF -DDL_BUILD_TESTS=OFF -DDL_BUILD_BENCH=OFF \
      -DCMAKE_DISABLE_FIND_PACKAGE_CLI11=ON -DCMAKE_DISABLE_FIND_PACKAGE_Ceres=ON > ${_dl_no_tools}.log \
    && ${CMAKE_COMMAND} --build ${_dl_no_tools} --parallel 1 >> ${_dl_no_tools}.log \
    && test -f ${_dl_no_tools}/lib/libdirectlight_core.so -o -f ${_dl_no_tools}/lib/libdirectlight_core.a \
    && test ! -e ${_dl_no_tools}/tools \
    || { tail -20 ${_dl_no_tools}.log; exit 1; }")
# Labelled `slow`, which the asan suite leaves out: the sanitized libraries again add nothing.
set_tests_properties(build.without_tools PROPERTIES TIMEOUT 600 LABELS slow)

# --- Python tests (pytest in the project's .venv): dlrender end to end, the batch package ---
set(DL_PYTHON ${PROJECT_SOURCE_DIR}/.venv/bin/python)
if(NOT TARGET dlrender)
  # DL_BUILD_TOOLS=OFF: the Python tests run the tools.
elseif(EXISTS ${DL_PYTHON})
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
  # The visibility fit on gathered data of a small scene: the library's renderer too.
  add_executable(visibility_fit_test visibility_fit_test.cpp)
  target_link_libraries(visibility_fit_test PRIVATE dlfit_fit directlight::directlight GTest::gtest_main dl_warnings)
  target_compile_definitions(visibility_fit_test PRIVATE DL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(visibility_fit_test TEST_PREFIX "dlfit." DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endif()
if(TEST python.pytest)
  set_property(TEST python.pytest APPEND PROPERTY ENVIRONMENT "DLFIT=$<TARGET_FILE:dlfit>")
endif()
