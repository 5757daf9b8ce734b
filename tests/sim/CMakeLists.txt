fringe_add_e2e_test(sim half_sphere_test fringe::sim fringe::phase fringe::unwrap fringe::geometry
                    fringe::eval fringe::pipeline)
