fringe_add_module(NAME geometry
  SOURCES camera.cc triangulation.cc triangulation_kernels.cc epipolar_domain.cc normals.cc
          reference_plane.cc telecentric.cc
  PUBLIC_DEPS fringe::core Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_calib3d)
fringe_add_test(geometry camera_test opencv_calib3d)
fringe_add_test(geometry triangulation_test)
fringe_add_test(geometry normals_test)
fringe_add_test(geometry reference_plane_test fringe::phase opencv_imgcodecs opencv_imgproc)
fringe_add_test(geometry telecentric_test)
