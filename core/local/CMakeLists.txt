# Phase (iv): local planning (Algorithm 3) and its variants.
dwplan_add_component(dwplan_local
  SOURCES local_planner.cpp
  DEPENDS dwplan_planning dwplan_tree)
