#pragma once
// The free-space queries of the transition assembly (paper eq. approx_Gaussian removes the
// transitions that would cross a wall), as an interface: the kernels sit below the world phase.
namespace dwplan::kernels {

/// The free-space queries the assembly needs, implemented by dwplan::World (the kernels sit
/// below the world phase and know it only through this interface). Both are thread-safe.
class FreeSpace {
 public:
  virtual ~FreeSpace() = default;
  virtual int dim() const = 0;
  /// True when the closed segment [a, b] stays in free space.
  virtual bool segment_free(const double* a, const double* b) const = 0;
  /// A lower bound on the distance from x to the nearest point that is not free.
  virtual double clearance(const double* x) const = 0;
};

}  // namespace dwplan::kernels
