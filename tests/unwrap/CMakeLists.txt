fringe_add_e2e_test(unwrap single_frequency_marker_test
  fringe::sim fringe::phase fringe::unwrap fringe::geometry fringe::eval)
