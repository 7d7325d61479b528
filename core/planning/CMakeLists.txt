# Phase (iii): the LMDP task, full-resolution Perron solvers, accuracy metrics, global planning
# (Algorithm 2), the optimal policy from a desirability.
dwplan_add_component(dwplan_planning
  SOURCES task.cpp linear_operator.cpp perron_common.cpp power_iteration.cpp arnoldi_solvers.cpp
          lanczos_solver.cpp shift_invert_solver.cpp planning_metrics.cpp multiscale_planner.cpp
          desirability_policy.cpp bellman_certificate.cpp balanced_solve.cpp
          galerkin_operators.cpp galerkin_pencil.cpp galerkin_planner.cpp galerkin_balancing.cpp
          goal_eigenvalue.cpp mmatrix_solver.cpp goal_ball_solve.cpp
  DEPENDS dwplan_tree dwplan_chain Eigen3::Eigen TBB::tbb Spectra::Spectra SuiteSparse::UMFPACK
          PkgConfig::ARPACK)
