add_executable(fringe
  main.cc
  commands.cc
  cli_common.cc
  patterns_command.cc
  simulate_command.cc
  reconstruct_command.cc
  mesh_command.cc
  register_command.cc
  merge_command.cc
  ios_command.cc
  evaluate_command.cc
  acceptance_command.cc
  calibrate_command.cc
  calibrate_gamma_command.cc
  calibrate_reference_plane_command.cc
  demo_command.cc
  methods_command.cc)
target_link_libraries(fringe PRIVATE fringe::jobs CLI11::CLI11 spdlog::spdlog)
install(TARGETS fringe RUNTIME DESTINATION bin)
if(FRINGE_BUILD_TESTS)
  add_test(NAME cli/cli_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:fringe>)
  set_tests_properties(cli/cli_test PROPERTIES TIMEOUT 600)
  add_test(NAME cli/cli_mesh_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_mesh_test.sh $<TARGET_FILE:fringe>)
  set_tests_properties(cli/cli_mesh_test PROPERTIES TIMEOUT 600)
  add_test(NAME cli/cli_multiview_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_multiview_test.sh $<TARGET_FILE:fringe>)
  set_tests_properties(cli/cli_multiview_test PROPERTIES TIMEOUT 900)
  add_test(NAME cli/cli_ios_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_ios_test.sh $<TARGET_FILE:fringe>)
  set_tests_properties(cli/cli_ios_test PROPERTIES TIMEOUT 900)
  add_test(NAME cli/cli_acceptance_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_acceptance_test.sh $<TARGET_FILE:fringe>)
  set_tests_properties(cli/cli_acceptance_test PROPERTIES TIMEOUT 600)
  # The real capture: skipped (exit 77) when it is missing, see cli_real_capture_test.sh.
  add_test(NAME cli/cli_test/real-capture
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_real_capture_test.sh
                   $<TARGET_FILE:fringe> ${FRINGE_SHARED_DATA_DIR})
  set_tests_properties(cli/cli_test/real-capture PROPERTIES
    TIMEOUT 600 LABELS real-capture SKIP_RETURN_CODE 77)
endif()
