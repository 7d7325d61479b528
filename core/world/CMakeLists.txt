# Phase (i): worlds, state sets, the fractal rooms dataset.
dwplan_add_component(dwplan_world
  SOURCES world.cpp world_json.cpp state_set.cpp fractal_world.cpp
  DEPENDS dwplan_kernels Eigen3::Eigen nlohmann_json::nlohmann_json)
