# Modules in dependency order: core -> pattern, geometry -> phase, unwrap -> decode -> io -> sim,
# calib, eval -> pipeline (the engine) -> mesh -> register -> merge, ios -> jobs. A module joins
# the build once its folder has a CMakeLists.txt.
foreach(module core pattern geometry phase unwrap decode io sim calib eval pipeline acceptance mesh register merge ios jobs)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt")
    add_subdirectory(${module})
  endif()
endforeach()
