#pragma once
// The whole public API of dwplan, phase by phase along the pipeline (docs/design.md):
// io and kernels at the bottom, then world → chain → tree → planning → local → control, and the
// quadrotor (Kronecker-structured models) on top. Include a phase header directly to keep builds
// lean.
#include "dwplan/error.hpp"

// io
#include "dwplan/io/atomic_output.hpp"
#include "dwplan/io/matrix_market.hpp"

// kernels
#include "dwplan/kernels/free_space.hpp"
#include "dwplan/kernels/kernel_density.hpp"
#include "dwplan/kernels/neighbour_index.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/kernels/reverse_cuthill_mckee.hpp"
#include "dwplan/kernels/singular_value_count.hpp"
#include "dwplan/kernels/sparse_products.hpp"
#include "dwplan/kernels/sparse_qr.hpp"
#include "dwplan/kernels/state_matrix.hpp"
#include "dwplan/kernels/transition_assembly.hpp"
#include "dwplan/kernels/truncated_gaussian.hpp"

// world
#include "dwplan/world/fractal_world.hpp"
#include "dwplan/world/state_set.hpp"
#include "dwplan/world/world.hpp"

// chain
#include "dwplan/chain/dynamics.hpp"
#include "dwplan/chain/markov_chain.hpp"

// tree
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localization.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/tree/tree_io.hpp"

// planning
#include "dwplan/planning/balanced_solve.hpp"
#include "dwplan/planning/bellman_certificate.hpp"
#include "dwplan/planning/desirability_policy.hpp"
#include "dwplan/planning/galerkin_planner.hpp"
#include "dwplan/planning/linear_operator.hpp"
#include "dwplan/planning/multiscale_planner.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "dwplan/planning/planning_metrics.hpp"
#include "dwplan/planning/task.hpp"

// local
#include "dwplan/local/augmented_wavelets.hpp"
#include "dwplan/local/local_plan_options.hpp"
#include "dwplan/local/local_planner.hpp"
#include "dwplan/local/localized_local_planner.hpp"
#include "dwplan/local/occupancy.hpp"
#include "dwplan/local/stationary_refinement.hpp"
#include "dwplan/local/weighted_value_error.hpp"

// control
#include "dwplan/control/closed_loop.hpp"
#include "dwplan/control/passive_transition.hpp"
#include "dwplan/control/receding_horizon.hpp"

// quadrotor
#include "dwplan/quadrotor/kronecker.hpp"
#include "dwplan/quadrotor/kronecker_completion.hpp"
#include "dwplan/quadrotor/kronecker_galerkin_planner.hpp"
#include "dwplan/quadrotor/kronecker_planner.hpp"
#include "dwplan/quadrotor/quadrotor.hpp"
#include "dwplan/quadrotor/quadrotor_outer_loop.hpp"
#include "dwplan/quadrotor/quadrotor_tasks.hpp"
#include "dwplan/quadrotor/reduced_quadrotor.hpp"
