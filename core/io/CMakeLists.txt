# Output helpers shared by the command-line tool (atomic files, Matrix Market).
dwplan_add_component(dwplan_io
  SOURCES atomic_output.cpp matrix_market.cpp
  DEPENDS Eigen3::Eigen nlohmann_json::nlohmann_json)
