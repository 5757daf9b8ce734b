fringe_add_module(NAME geometry
  SOURCES camera.cc triangulation.cc
  PUBLIC_DEPS fringe::core Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_calib3d)
fringe_add_test(geometry camera_test opencv_calib3d)
fringe_add_test(geometry triangulation_test)
