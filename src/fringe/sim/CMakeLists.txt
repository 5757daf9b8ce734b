fringe_add_module(NAME sim
  SOURCES dental_arch.cc intraoral.cc mesh.cc multiview.cc
          scene.cc scene_catalogue.cc scene_json.cc scene_raycast.cc
          tracer.cc
          simulator.cc simulator_shade.cc simulator_subsurface.cc simulator_trace.cc
  PUBLIC_DEPS fringe::core fringe::pattern fringe::geometry fringe::io Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_imgcodecs nlohmann_json::nlohmann_json embree assimp::assimp TBB::tbb)
fringe_add_test(sim scene_test)
fringe_add_test(sim simulator_test)
fringe_add_test(sim mesh_test)
fringe_add_test(sim physics_test)
fringe_add_test(sim simulator_subsurface_test)
fringe_add_test(sim multiview_test)
fringe_add_test(sim intraoral_test)
fringe_add_test(sim dental_arch_test)
