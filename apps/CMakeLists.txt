add_executable(dwplan_cli dwplan_main.cpp cli_common.cpp world_source.cpp chain_source.cpp
  chain_command.cpp tree_command.cpp plan_command.cpp task_file.cpp)
set_target_properties(dwplan_cli PROPERTIES OUTPUT_NAME dwplan)
target_link_libraries(dwplan_cli PRIVATE dwplan CLI11::CLI11 dwplan_build_flags)
install(TARGETS dwplan_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
