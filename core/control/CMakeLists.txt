# Phase (v): passive transition from a continuous state, receding-horizon control, closed loop.
dwplan_add_component(dwplan_control
  SOURCES passive_transition.cpp receding_horizon.cpp closed_loop.cpp
  DEPENDS dwplan_chain dwplan_world dwplan_kernels Eigen3::Eigen TBB::tbb)
