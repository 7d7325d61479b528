# Figures, the fractal command's configuration and progress display: a library so that the
# figures test links the same code as the tool.
pkg_check_modules(FONTCONFIG REQUIRED IMPORTED_TARGET fontconfig)  # comes with libcairo2-dev
add_library(dwplan_apps_figures STATIC plot/color.cpp plot/image_format.cpp plot/figure.cpp
  plot/figure_output.cpp plot/validation.cpp plot/axes.cpp plot/text.cpp plot/color_bar.cpp
  plot/layer_drawing.cpp plot/legend.cpp plot/panel_layout.cpp fractal_figures.cpp
  fractal_config.cpp progress.cpp quadrotor_figures.cpp)
target_include_directories(dwplan_apps_figures PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dwplan_apps_figures
  PUBLIC dwplan_world dwplan_io CLI11::CLI11 nlohmann_json::nlohmann_json PkgConfig::CAIRO
         PkgConfig::FONTCONFIG
  PRIVATE dwplan_build_flags)

add_executable(dwplan_cli dwplan_main.cpp cli_common.cpp world_source.cpp chain_source.cpp
  chain_command.cpp tree_command.cpp plan_command.cpp galerkin_plan.cpp solve_command.cpp problem_options.cpp
  balanced_reference.cpp value_output.cpp task_file.cpp memory_estimate.cpp fractal_command.cpp
  fractal_model_stages.cpp fractal_reference_stage.cpp fractal_global_plan.cpp fractal_local_stage.cpp
  fractal_closed_loop.cpp fractal_figure_stage.cpp fractal_summary.cpp quadrotor_command.cpp)
set_target_properties(dwplan_cli PROPERTIES OUTPUT_NAME dwplan)
target_link_libraries(dwplan_cli PRIVATE dwplan dwplan_apps_figures CLI11::CLI11 dwplan_build_flags)
install(TARGETS dwplan_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
