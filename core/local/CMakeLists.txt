# Phase (iv): local planning (Algorithm 3) and its variants.
dwplan_add_component(dwplan_local
  SOURCES local_plan_options.cpp occupancy.cpp augmented_wavelets.cpp stationary_refinement.cpp
          bellman_region.cpp local_planner.cpp weighted_value_error.cpp
          localized_local_occupancy.cpp localized_local_planner.cpp bellman_region_refiner.cpp
  DEPENDS dwplan_planning dwplan_tree)
