# The VDI/VDE 2634-2 acceptance test on the virtual scanner: measuring volume, protocol
# positions, figures from measured points alone, pass/fail against MPEs; the Part 3 entry
# point on merged views. Above the engine, the simulator and eval; no Open3D.
fringe_add_module(NAME acceptance
  SOURCES volume.cc protocol.cc figures.cc acceptance.cc
  PUBLIC_DEPS fringe::sim fringe::pipeline fringe::eval fringe::pattern fringe::core
              Eigen3::Eigen opencv_core nlohmann_json::nlohmann_json)
fringe_add_test(acceptance volume_test)
fringe_add_test(acceptance protocol_test)
fringe_add_test(acceptance figures_test)
fringe_add_test(acceptance acceptance_test)
