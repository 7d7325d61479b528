# Section VI-B: Kronecker-structured operators and planning, the quadrotor's reduced and 12-D
# models, its outer loop and tasks.
dwplan_add_component(dwplan_quadrotor
  SOURCES kronecker_operator.cpp kronecker_planner.cpp kronecker_completion.cpp
          kronecker_galerkin_planner.cpp
          reduced_quadrotor.cpp quadrotor.cpp quadrotor_outer_loop.cpp quadrotor_tasks.cpp
  DEPENDS dwplan_planning dwplan_tree dwplan_chain dwplan_control)
