# Runs a libFuzzer target once over every file under INPUTS (folders, ;-separated), without
# fuzzing: given files rather than folders, libFuzzer executes each and stops at the first that
# crashes, leaks, trips a sanitizer or exceeds the time or memory limit.
#   cmake -DTARGET=fuzz_obj -DINPUTS="seeds;regressions/fuzz_obj" -P replay.cmake
set(files "")
foreach(dir IN LISTS INPUTS)
  file(GLOB_RECURSE found LIST_DIRECTORIES false ${dir}/*)
  list(APPEND files ${found})
endforeach()
list(FILTER files EXCLUDE REGEX "/README\\.md$")
list(LENGTH files count)
if(count EQUAL 0)
  message(FATAL_ERROR "no inputs under ${INPUTS}")
endif()
message(STATUS "replaying ${count} inputs")
execute_process(COMMAND ${TARGET} -timeout=10 -rss_limit_mb=2048 ${files} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${TARGET} failed (${rc}) on one of the inputs above")
endif()
