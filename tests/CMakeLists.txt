# End-to-end tests: one folder per topic, each with its own CMakeLists.txt using
# fringe_add_e2e_test. A topic joins the build once its folder has a CMakeLists.txt.
file(GLOB topics LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(topic ${topics})
  if(IS_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/${topic}" AND
     EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${topic}/CMakeLists.txt")
    add_subdirectory(${topic})
  endif()
endforeach()
