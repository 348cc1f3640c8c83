add_executable(dlrender dlrender/main.cpp dlrender/frame_range.cpp)
target_link_libraries(dlrender PRIVATE directlight::directlight CLI11::CLI11 nlohmann_json::nlohmann_json
                      dl_warnings)
target_include_directories(dlrender PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # command_line.h
install(TARGETS dlrender RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# dlfit: the fit in a static library that the tool and tests/dlfit_test.cpp both link.
add_library(dlfit_fit STATIC dlfit/fit.cpp dlfit/visibility_fit.cpp)
target_include_directories(dlfit_fit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/dlfit)
target_link_libraries(dlfit_fit PUBLIC directlight::core PRIVATE Ceres::ceres dl_warnings)
add_executable(dlfit dlfit/main.cpp)
target_link_libraries(dlfit PRIVATE dlfit_fit CLI11::CLI11 nlohmann_json::nlohmann_json dl_warnings)
target_include_directories(dlfit PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})  # command_line.h
install(TARGETS dlfit RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Installed tools find the installed library beside them (PREFIX/bin -> PREFIX/lib), so that
# `cmake --install` gives a dlrender that starts without LD_LIBRARY_PATH; the build tree keeps
# its own RUNPATH to the build's library.
set_target_properties(dlrender dlfit PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
