#pragma once
// The 12-D quadrotor of paper Section VI-B (eq. dyn_quad_full; Michael, Mellinger, Lindsey and
// Kumar, "The GRASP multiple micro-UAV testbed", IEEE RAM 17(3), 2010) with the PD altitude and
// attitude inner loop of the paper ("the red box" of Fig. quad_controller), integrated with
// classical RK4 plus additive process noise.
//
// State x = [r (3), v (3), φ θ ψ (roll, pitch, yaw; Z-X-Y Euler angles), p q r (body rates)]:
//   ṙ = v,
//   v̇ = −g e₃ + (u₁ / m) [cψ sθ + cθ sφ sψ,  sψ sθ − cψ cθ sφ,  cφ cθ]ᵀ,
//   [φ̇ θ̇ ψ̇]ᵀ = W⁻¹ [p q r]ᵀ,  W = [[cθ, 0, −cφ sθ], [0, 1, sφ], [sθ, 0, cφ cθ]]  (det W = cφ),
//   [ṗ q̇ ṙ]ᵀ = I⁻¹ (u₂ − ω × I ω).
// The paper prints v̇ = −g e₃ + R e₃ u₁; we divide by m as Michael et al. do (m r̈ = −m g e₃ +
// R e₃ u₁), which is what makes u₁ = m g + T_d hover.
//
// Inner loop (paper, below eq. dyn_quad_full):
//   u₁ = m g + T_d,  T_d = k_{p,z} (z₀ − z) − k_{d,z} v_z,
//   u₂ = I [k_{p,φ}(φ_d − φ) − k_{d,φ} p,  k_{p,θ}(θ_d − θ) − k_{d,θ} q,  k_{p,ψ}(ψ_d − ψ) −
//   k_{d,ψ} r].
// Near hover the attitude loops are φ̈ ≈ k_p (φ_d − φ) − k_d φ̇ and x, y follow
// ẍ ≈ g θ, ÿ ≈ −g φ: the reduced model of reduced_quadrotor.hpp with θ_d, φ_d as inputs.
//
// Noise: after each RK4 step of length dt, v += σ_v √dt ξ and ω += σ_ω √dt ξ' (ξ, ξ' standard
// normal 3-vectors; Euler–Maruyama splitting of dv = … dt + σ_v dW, dω = … dt + σ_ω dW). The
// generator is owned and seeded by the simulator (std::mt19937_64): a run is reproducible.
#include <Eigen/Core>

#include <cstdint>
#include <random>

namespace dwplan {

using QuadrotorState = Eigen::Matrix<double, 12, 1>;

/// Indices into QuadrotorState.
struct QuadrotorIndex {
  static constexpr int x = 0, y = 1, z = 2, vx = 3, vy = 4, vz = 5;
  static constexpr int roll = 6, pitch = 7, yaw = 8, p = 9, q = 10, r = 11;
};

/// Physical parameters; defaults are the GRASP testbed's (Michael et al. 2010, Table 1 / text).
struct QuadrotorParameters {
  double mass = 0.5;     ///< m, kg (> 0)
  double arm = 0.175;    ///< L, m: rotor axis to centre (> 0); used by rotor_forces_to_inputs
  double moment = 0.01;  ///< μ, moment-to-force coefficient of a rotor, m (≥ 0)
  Eigen::Vector3d inertia = Eigen::Vector3d(2.32e-3, 2.32e-3, 4.00e-3);  ///< diag I, kg m² (> 0)
  double g = 9.81;                                                       ///< m/s² (> 0)
  /// Throws InputError naming the field, its value and the bound.
  void validate() const;
};

/// PD gains of the inner loop. Defaults: attitude ω_n = 20 rad/s, ζ = 0.8 (k_p = ω_n², k_d =
/// 2ζω_n: the angular-acceleration loops settle in ≈ 0.3 s), yaw the same; altitude ω_n = 4
/// rad/s, ζ = 0.8 on the force (k_{p,z} = m ω_n², k_{d,z} = 2 m ζ ω_n for m = 0.5 kg).
struct InnerLoopGains {
  double kp_z = 8.0, kd_z = 3.2;           ///< N/m, N s/m
  double kp_roll = 400.0, kd_roll = 32.0;  ///< 1/s², 1/s
  double kp_pitch = 400.0, kd_pitch = 32.0;
  double kp_yaw = 400.0, kd_yaw = 32.0;
  void validate() const;  ///< all finite and ≥ 0, else InputError naming the field
};

/// What the outer loop sends to the inner loop: desired roll φ_d and pitch θ_d (the inputs of
/// the reduced model), yaw ψ_d and the altitude set-point z₀.
struct AttitudeCommand {
  double roll = 0, pitch = 0, yaw = 0;  ///< rad
  double altitude = 0;                  ///< z₀, m
};

/// Total thrust u₁ (N) and body moments u₂ (N m).
struct QuadrotorInputs {
  double thrust = 0;
  Eigen::Vector3d moments = Eigen::Vector3d::Zero();
};

/// u₁ = Σ F_i, u₂ = L [[0, 1, 0, −1], [−1, 0, 1, 0], [μ, −μ, μ, −μ]] F (paper, before
/// eq. dyn_quad_full).
QuadrotorInputs rotor_forces_to_inputs(const QuadrotorParameters& params,
                                       const Eigen::Vector4d& forces);

/// ẋ = f(x, u) of eq. dyn_quad_full. Throws InputError if cos φ = 0 within 1e-9 (W singular) or
/// the state is not finite.
QuadrotorState quadrotor_derivative(const QuadrotorParameters& params, const QuadrotorState& x,
                                    const QuadrotorInputs& u);

/// The PD inner loop above.
QuadrotorInputs inner_loop(const QuadrotorParameters& params, const InnerLoopGains& gains,
                           const QuadrotorState& x, const AttitudeCommand& command);

struct QuadrotorSimOptions {
  double dt = 1e-3;             ///< RK4 step, s (> 0, ≤ 0.01)
  double sigma_velocity = 0.0;  ///< σ_v, m/s/√s (≥ 0)
  double sigma_rate = 0.0;      ///< σ_ω, rad/s/√s (≥ 0)
  std::uint64_t seed = 1;
  void validate() const;  ///< InputError naming the field, its value and the bound
};

/// A closed inner loop: holds the 12-D state, integrates it under a held AttitudeCommand.
class QuadrotorSimulator {
 public:
  /// Throws InputError for invalid parameters, gains, options or a non-finite initial state.
  QuadrotorSimulator(QuadrotorParameters params, InnerLoopGains gains, QuadrotorSimOptions options,
                     const QuadrotorState& initial);
  /// Advances by `duration` (≥ 0) in RK4 steps of dt (the last one shortened to land exactly)
  /// of the continuous closed loop ẋ = f(x, inner_loop(x, command)) (the inner loop is evaluated
  /// at every RK4 stage, so without noise the result converges at 4th order in dt), each step
  /// followed by the process noise. Throws InputError for a negative or non-finite duration, or if
  /// the state leaves the domain of the model (|φ| ≥ π/2, non-finite).
  void advance(const AttitudeCommand& command, double duration);
  const QuadrotorState& state() const { return x_; }
  double time() const { return t_; }
  /// (x, v_x, y, v_y): the state of the planar reduced model.
  Eigen::Vector4d planar_state() const;

 private:
  QuadrotorParameters params_;
  InnerLoopGains gains_;
  QuadrotorSimOptions options_;
  QuadrotorState x_;
  double t_ = 0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

}  // namespace dwplan
