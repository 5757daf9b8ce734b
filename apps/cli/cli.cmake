add_executable(fringe main.cc)
target_link_libraries(fringe PRIVATE fringe::pipeline CLI11::CLI11 spdlog::spdlog)
install(TARGETS fringe RUNTIME DESTINATION bin)
if(FRINGE_BUILD_TESTS)
  add_test(NAME cli/cli_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:fringe>
                   ${FRINGE_SHARED_DATA_DIR})
  set_tests_properties(cli/cli_test PROPERTIES TIMEOUT 600)
endif()
