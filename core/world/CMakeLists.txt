# Phase (i): worlds, state sets, the fractal rooms dataset.
dwplan_add_component(dwplan_world
  SOURCES world.cpp world_grid.cpp world_point_queries.cpp world_segment.cpp
          free_state_sampler.cpp world_json.cpp state_set.cpp fractal_world.cpp
  DEPENDS dwplan_kernels Eigen3::Eigen nlohmann_json::nlohmann_json)
