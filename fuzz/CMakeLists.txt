# libFuzzer targets for every reader of input files (README, "Fuzzing and sanitizers"). Built
# with -DDL_FUZZ=ON by clang (the `fuzz` preset), whose DL_SANITIZE instruments the library with
# fuzzer-no-link, address and undefined; the targets link libFuzzer's main.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "DL_FUZZ needs clang (libFuzzer); use the `fuzz` preset (clang++-16)")
endif()

# Seeds: what the repository has (scenes/), and, for inputs it has none of, small files made
# for the purpose in seeds/. regressions/<target>/ holds every input that once failed.
set(DL_FUZZ_SEEDS_OBJ ${CMAKE_CURRENT_BINARY_DIR}/seeds/fuzz_obj)
set(seeds_fuzz_scene_json "${PROJECT_SOURCE_DIR}/scenes;${CMAKE_CURRENT_SOURCE_DIR}/seeds/fuzz_scene_json")
set(seeds_fuzz_obj "${DL_FUZZ_SEEDS_OBJ};${CMAKE_CURRENT_SOURCE_DIR}/seeds/fuzz_obj")
set(seeds_fuzz_gltf ${CMAKE_CURRENT_SOURCE_DIR}/seeds/fuzz_gltf)
set(seeds_fuzz_dlref ${CMAKE_CURRENT_SOURCE_DIR}/seeds/fuzz_dlref)
set(seeds_fuzz_params ${CMAKE_CURRENT_SOURCE_DIR}/seeds/fuzz_params)

# The OBJ target reads "OBJ %%FILE%% MTL" (fuzz_support.h): the repository's OBJ files with
# their MTL appended, naming it as the target writes it.
file(MAKE_DIRECTORY ${DL_FUZZ_SEEDS_OBJ})
file(GLOB_RECURSE _dl_objs ${PROJECT_SOURCE_DIR}/scenes/*.obj)
foreach(obj IN LISTS _dl_objs)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${obj})
  file(READ ${obj} _dl_obj_text)
  string(REGEX MATCH "mtllib[ \t]+([^\r\n]+)" _dl_mtllib "${_dl_obj_text}")
  set(_dl_mtl "${CMAKE_MATCH_1}")
  string(REGEX REPLACE "mtllib[ \t]+[^\r\n]+" "mtllib scene.mtl" _dl_obj_text "${_dl_obj_text}")
  get_filename_component(_dl_name ${obj} NAME_WE)
  set(_dl_seed "${_dl_obj_text}")
  if(_dl_mtl)
    get_filename_component(_dl_dir ${obj} DIRECTORY)
    file(READ ${_dl_dir}/${_dl_mtl} _dl_mtl_text)
    set(_dl_seed "${_dl_obj_text}\n%%FILE%%\n${_dl_mtl_text}")
  endif()
  file(WRITE ${DL_FUZZ_SEEDS_OBJ}/${_dl_name}.txt "${_dl_seed}")
endforeach()

set(DL_FUZZ_TARGETS fuzz_scene_json fuzz_obj fuzz_gltf fuzz_dlref fuzz_params)
foreach(name IN LISTS DL_FUZZ_TARGETS)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE directlight::directlight dl_warnings)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  # scripts/fuzz.sh reads the seed folders from here.
  string(REPLACE ";" "\n" _dl_seed_lines "${seeds_${name}}")
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/${name}.seeds "${_dl_seed_lines}\n")
  # Replay, no fuzzing: every seed and regression input run once (CI runs these).
  add_test(NAME fuzz.${name}.replay
    COMMAND ${CMAKE_COMMAND} -DTARGET=$<TARGET_FILE:${name}>
      "-DINPUTS=${seeds_${name}};${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}"
      -P ${CMAKE_CURRENT_SOURCE_DIR}/replay.cmake)
  set_tests_properties(fuzz.${name}.replay PROPERTIES TIMEOUT 600 LABELS fuzz)
endforeach()
