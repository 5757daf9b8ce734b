# Build helpers shared by every module. One module = one library target `fringe_<name>`
# with the alias `fringe::<name>`; its link list is the module dependency graph.

add_library(fringe_compile_options INTERFACE)
target_compile_options(fringe_compile_options INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wno-unused-parameter>
  $<$<AND:$<CXX_COMPILER_ID:GNU,Clang>,$<CONFIG:Release>>:-O3>)
if(FRINGE_NATIVE)
  # 512-bit vectors where the CPU has them (GCC prefers 256 by default): the per-pixel
  # kernels are compute-bound once their rows stay in cache, and run ~15 % faster on AVX-512.
  target_compile_options(fringe_compile_options INTERFACE
    $<$<CXX_COMPILER_ID:GNU,Clang>:-march=native -mprefer-vector-width=512>)
endif()
install(TARGETS fringe_compile_options EXPORT fringeTargets)

# fringe_add_module(NAME <name> SOURCES <.cc...> [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
function(fringe_add_module)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  set(target fringe_${ARG_NAME})
  add_library(${target} ${ARG_SOURCES})
  add_library(fringe::${ARG_NAME} ALIAS ${target})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>
    $<INSTALL_INTERFACE:include>)
  target_link_libraries(${target}
    PUBLIC ${ARG_PUBLIC_DEPS} fringe_compile_options
    PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${ARG_NAME}
                                             POSITION_INDEPENDENT_CODE ON)
  install(TARGETS ${target} EXPORT fringeTargets
          ARCHIVE DESTINATION lib LIBRARY DESTINATION lib)
  # The public headers are those at the module's top level; subfolders (one file per method,
  # e.g. phase/methods/, unwrap/spatial/) hold implementation only. Internal headers,
  # reference paths and test utilities stay out.
  file(GLOB headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.h)
  list(FILTER headers EXCLUDE REGEX "(_test[^/]*|_internal|_reference|/test_util)\\.h$")
  install(FILES ${headers} DESTINATION include/fringe/${ARG_NAME})
endfunction()

# fringe_register_gtest(<ctest name> <target> <source> <timeout s>): registers a GoogleTest
# binary with CTest. When its source reads a real capture (FRINGE_REQUIRE_SHARED_CAPTURE, in
# suites named *RealCapture*), those suites run as an entry of their own,
# `<ctest name>/real-capture`, which CTest reports as skipped when the capture is missing
# (GoogleTest prints "[  SKIPPED ]"); the plain entry runs everything else.
function(fringe_register_gtest ctest_name target source timeout)
  file(STRINGS ${source} uses_capture REGEX "FRINGE_REQUIRE_SHARED_CAPTURE\\(")
  if(uses_capture)
    add_test(NAME ${ctest_name} COMMAND ${target} --gtest_filter=-*RealCapture*)
    add_test(NAME ${ctest_name}/real-capture COMMAND ${target} --gtest_filter=*RealCapture*)
    set_tests_properties(${ctest_name}/real-capture PROPERTIES
      TIMEOUT ${timeout} LABELS real-capture SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  else()
    add_test(NAME ${ctest_name} COMMAND ${target})
  endif()
  set_tests_properties(${ctest_name} PROPERTIES TIMEOUT ${timeout})
endfunction()

# fringe_add_test(<module> <name> [extra libraries...]): builds <name>.cc of the current
# folder into a GoogleTest binary registered with CTest as `<module>/<name>`.
function(fringe_add_test module name)
  if(NOT FRINGE_BUILD_TESTS)
    return()
  endif()
  set(target fringe_${module}_${name})
  add_executable(${target} ${name}.cc)
  target_link_libraries(${target} PRIVATE fringe::${module} ${ARGN} GTest::gtest GTest::gmock
                                          GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    FRINGE_SHARED_DATA_DIR="${FRINGE_SHARED_DATA_DIR}")
  fringe_register_gtest(${module}/${name} ${target} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cc 600)
endfunction()

# fringe_add_benchmark(<name> <source> <libraries...>): a Google Benchmark binary in bench/.
function(fringe_add_benchmark name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${ARGN} benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE
    FRINGE_SHARED_DATA_DIR="${FRINGE_SHARED_DATA_DIR}")
endfunction()

# fringe_add_e2e_test(<topic> <name> <libraries...>): an end-to-end GoogleTest binary in
# tests/<topic>/ that exercises several modules together (simulator → reconstruction →
# evaluation), registered with CTest as `e2e/<topic>/<name>`.
function(fringe_add_e2e_test topic name)
  if(NOT FRINGE_BUILD_TESTS)
    return()
  endif()
  set(target fringe_e2e_${topic}_${name})
  add_executable(${target} ${name}.cc)
  target_link_libraries(${target} PRIVATE ${ARGN} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    FRINGE_SHARED_DATA_DIR="${FRINGE_SHARED_DATA_DIR}")
  fringe_register_gtest(e2e/${topic}/${name} ${target} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.cc 900)
endfunction()
