#include <unsupported/Eigen/KroneckerProduct>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "dwplan/error.hpp"
#include "dwplan/kernels/parallel.hpp"
#include "dwplan/quadrotor/kronecker.hpp"

namespace dwplan {
namespace {

// Width of a column block of the right-hand index in one mode product: the n × kBlock input
// slice of a task (≤ 1000 × 256 doubles = 2 MB) stays in cache while all m output rows of that
// slice are accumulated.
constexpr std::int64_t kBlock = 256;
// Target floating-point work per parallel task.
constexpr std::int64_t kTaskWork = 1 << 16;

template <class Matrix>
void require_finite(const Matrix& values, Eigen::Index rows, Eigen::Index cols) {
  DWPLAN_REQUIRE(rows >= 1 && cols >= 1, "KroneckerFactor: the matrix is "
                                             << rows << " x " << cols << ", must be non-empty");
  for (Eigen::Index k = 0; k < values.size(); ++k)
    DWPLAN_REQUIRE(std::isfinite(values.data()[k]), "KroneckerFactor: stored entry "
                                                        << k << " = " << values.data()[k]
                                                        << " is not finite");
}

// out(l, i, r) = Σ_j F(i, j) in(l, j, r) for l < L, i < m = F.rows(), j < n = F.cols(), r < R,
// with index (l·m + i)·R + r (out) and (l·n + j)·R + r (in). The task partition depends only on
// the sizes (fixed grain, simple partitioner), never on the thread count, and each output entry
// is written by one task with a fixed operation sequence:
//  - sparse F: a zero followed by the terms in storage order;
//  - dense F: Eigen's GEMM on fixed-size blocks (Out_l = F · In_l per column block of r, or
//    Out = In · Fᵀ over a range of l when R = 1).
// With a non-null `scale`, every output entry is then multiplied by scale[its index] (the
// weights Q of the last stage, fused to save a pass over the vector).
void mode_product(const KroneckerFactor& F, std::int64_t L, std::int64_t R, const double* in,
                  double* out, const double* scale, int threads) {
  using Stride = Eigen::OuterStride<>;
  using RowMap = Eigen::Map<RowMajorMatrixD, 0, Stride>;
  using ConstRowMap = Eigen::Map<const RowMajorMatrixD, 0, Stride>;
  const std::int64_t m = F.rows(), n = F.cols();
  const bool dense = F.is_dense();
  const TransitionMatrix& S = F.sparse();
  const RowMajorMatrixD& D = F.dense();
  if (R == 1) {
    // Rows l of an L × n input; each task a range of l.
    const std::int64_t grain =
        std::max<std::int64_t>(1, kTaskWork / std::max<std::int64_t>(1, F.nonzeros()));
    kernels::parallel_for_chunks(L, grain, threads, [&](std::int64_t b, std::int64_t e) {
      if (dense) {
        ConstRowMap x(in + b * n, e - b, n, Stride(n));
        RowMap y(out + b * m, e - b, m, Stride(m));
        y.noalias() = x * D.transpose();
        if (scale != nullptr)
          for (std::int64_t k = b * m; k < e * m; ++k) out[k] *= scale[k];
        return;
      }
      const auto* outer = S.outerIndexPtr();
      const auto* inner = S.innerIndexPtr();
      const double* values = S.valuePtr();
      for (std::int64_t l = b; l < e; ++l) {
        const double* x = in + l * n;
        double* y = out + l * m;
        for (std::int64_t i = 0; i < m; ++i) {
          double sum = 0;
          for (auto k = outer[i]; k < outer[i + 1]; ++k) sum += values[k] * x[inner[k]];
          y[i] = scale != nullptr ? sum * scale[l * m + i] : sum;
        }
      }
    });
    return;
  }
  const std::int64_t width = std::min<std::int64_t>(R, kBlock);
  const std::int64_t blocks = (R + width - 1) / width;
  const std::int64_t work_per_task = std::max<std::int64_t>(1, F.nonzeros() * width);
  const std::int64_t grain = std::max<std::int64_t>(1, kTaskWork / work_per_task);
  kernels::parallel_for_chunks(L * blocks, grain, threads, [&](std::int64_t b, std::int64_t e) {
    for (std::int64_t t = b; t < e; ++t) {
      const std::int64_t l = t / blocks;
      const std::int64_t r0 = (t % blocks) * width;
      const std::int64_t w = std::min(width, R - r0);
      const double* in_l = in + l * n * R + r0;
      if (dense) {
        ConstRowMap x(in_l, n, w, Stride(R));
        RowMap y(out + l * m * R + r0, m, w, Stride(R));
        y.noalias() = D * x;
      } else {
        for (std::int64_t i = 0; i < m; ++i) {
          double* o = out + (l * m + i) * R + r0;
          std::fill(o, o + w, 0.0);
          for (TransitionMatrix::InnerIterator it(S, i); it; ++it) {
            const double a = it.value();
            const double* src = in_l + static_cast<std::int64_t>(it.col()) * R;
            for (std::int64_t r = 0; r < w; ++r) o[r] += a * src[r];
          }
        }
      }
      if (scale != nullptr) {
        for (std::int64_t i = 0; i < m; ++i) {
          double* o = out + (l * m + i) * R + r0;
          const double* q = scale + (l * m + i) * R + r0;
          for (std::int64_t r = 0; r < w; ++r) o[r] *= q[r];
        }
      }
    }
  });
}

std::int64_t checked_product(const std::vector<KroneckerFactor>& factors, bool rows) {
  DWPLAN_REQUIRE(!factors.empty(), "Kronecker product: the factor list is empty");
  std::int64_t size = 1;
  for (std::size_t f = 0; f < factors.size(); ++f) {
    const std::int64_t s = rows ? factors[f].rows() : factors[f].cols();
    DWPLAN_REQUIRE(s >= 1, "Kronecker product: factor " << f << " is empty");
    DWPLAN_REQUIRE(size <= (std::int64_t{1} << 62) / s,
                   "Kronecker product: more than 2^62 " << (rows ? "rows" : "columns"));
    size *= s;
  }
  return size;
}

// Output size of every stage of kronecker_apply: stage s applies mode f = K−1−s; after it the
// shape is (n_0 … n_{f−1}, m_f … m_{K−1}).
std::vector<std::int64_t> stage_sizes(const std::vector<KroneckerFactor>& factors) {
  const std::size_t K = factors.size();
  std::vector<std::int64_t> sizes(K);
  for (std::size_t s = 0; s < K; ++s) {
    const std::size_t f = K - 1 - s;
    std::int64_t n = 1;
    for (std::size_t g = 0; g < K; ++g) n *= g < f ? factors[g].cols() : factors[g].rows();
    sizes[s] = n;
  }
  return sizes;
}

// Scratch layout: intermediates alternate so that the last stage writes y. When y (rows values)
// can hold every intermediate assigned to it, one scratch vector suffices (square products, e.g.
// Q P̄ ⊗ P̃ ⊗ P̂); otherwise two are used. Returns {size of scratch 1, size of scratch 2}.
std::pair<std::int64_t, std::int64_t> scratch_sizes(const std::vector<KroneckerFactor>& factors) {
  const std::vector<std::int64_t> sizes = stage_sizes(factors);
  const std::size_t K = sizes.size();
  const std::int64_t rows = sizes[K - 1];
  bool y_fits = true;
  std::int64_t first = 0, all = 0;
  for (std::size_t s = 0; s + 1 < K; ++s) {
    all = std::max(all, sizes[s]);
    if ((K - 1 - s) % 2 == 0) {
      y_fits = y_fits && sizes[s] <= rows;
    } else {
      first = std::max(first, sizes[s]);
    }
  }
  if (y_fits) return {first, 0};
  return {all, all};
}

void apply_with_scratch(const std::vector<KroneckerFactor>& factors, const double* x, double* y,
                        double* scratch1, double* scratch2, const double* scale, int threads) {
  const std::size_t K = factors.size();
  const double* in = x;
  for (std::size_t s = 0; s < K; ++s) {
    const std::size_t f = K - 1 - s;  // the mode applied at stage s
    std::int64_t L = 1, R = 1;
    for (std::size_t g = 0; g < f; ++g) L *= factors[g].cols();
    for (std::size_t g = f + 1; g < K; ++g) R *= factors[g].rows();
    double* out;
    if (s + 1 == K) {
      out = y;
    } else if (scratch2 == nullptr) {
      out = (K - 1 - s) % 2 == 0 ? y : scratch1;
    } else {
      out = (K - 1 - s) % 2 == 0 ? scratch2 : scratch1;
    }
    mode_product(factors[f], L, R, in, out, s + 1 == K ? scale : nullptr, threads);
    in = out;
  }
}

}  // namespace

KroneckerFactor::KroneckerFactor(TransitionMatrix sparse) : dense_(false) {
  sparse.makeCompressed();
  require_finite(Eigen::Map<const Eigen::VectorXd>(sparse.valuePtr(), sparse.nonZeros()),
                 sparse.rows(), sparse.cols());
  sparse_matrix_.swap(sparse);
}

KroneckerFactor::KroneckerFactor(const Eigen::SparseMatrix<double>& sparse_column_major)
    : KroneckerFactor(TransitionMatrix(sparse_column_major)) {}

KroneckerFactor::KroneckerFactor(RowMajorMatrixD dense) : dense_(true) {
  require_finite(dense, dense.rows(), dense.cols());
  dense_matrix_ = std::move(dense);
}

KroneckerFactor::KroneckerFactor(const Eigen::MatrixXd& dense)
    : KroneckerFactor(RowMajorMatrixD(dense)) {}

std::int64_t KroneckerFactor::nonzeros() const {
  return dense_ ? static_cast<std::int64_t>(dense_matrix_.size()) : sparse_matrix_.nonZeros();
}

KroneckerFactor KroneckerFactor::transposed() const {
  if (dense_) return KroneckerFactor(RowMajorMatrixD(dense_matrix_.transpose()));
  return KroneckerFactor(TransitionMatrix(sparse_matrix_.transpose()));
}

TransitionMatrix KroneckerFactor::to_sparse() const {
  if (!dense_) return sparse_matrix_;
  TransitionMatrix s = dense_matrix_.sparseView(0.0, 0.0);
  s.makeCompressed();
  return s;
}

std::int64_t kronecker_rows(const std::vector<KroneckerFactor>& factors) {
  return checked_product(factors, true);
}

std::int64_t kronecker_cols(const std::vector<KroneckerFactor>& factors) {
  return checked_product(factors, false);
}

void kronecker_apply(const std::vector<KroneckerFactor>& factors, const double* x, double* y,
                     int threads) {
  kronecker_rows(factors);
  kronecker_cols(factors);
  DWPLAN_REQUIRE(threads >= 0, "kronecker_apply: threads = " << threads << " must be >= 0");
  const auto [n1, n2] = scratch_sizes(factors);
  std::vector<double> s1(static_cast<std::size_t>(n1)), s2(static_cast<std::size_t>(n2));
  apply_with_scratch(factors, x, y, s1.data(), n2 > 0 ? s2.data() : nullptr, nullptr, threads);
}

Eigen::VectorXd kronecker_apply(const std::vector<KroneckerFactor>& factors,
                                const Eigen::VectorXd& x, int threads) {
  const std::int64_t n = kronecker_cols(factors);
  DWPLAN_REQUIRE(x.size() == n, "kronecker_apply: x has " << x.size() << " values, the product has "
                                                          << n << " columns");
  Eigen::VectorXd y(kronecker_rows(factors));
  kronecker_apply(factors, x.data(), y.data(), threads);
  return y;
}

TransitionMatrix kronecker_matrix(const std::vector<KroneckerFactor>& factors,
                                  std::int64_t max_nonzeros) {
  kronecker_rows(factors);
  kronecker_cols(factors);
  double nnz = 1;
  for (const KroneckerFactor& f : factors) nnz *= static_cast<double>(f.to_sparse().nonZeros());
  DWPLAN_REQUIRE(nnz <= static_cast<double>(max_nonzeros),
                 "kronecker_matrix: the explicit product would store "
                     << nnz << " entries, above max_nonzeros = " << max_nonzeros);
  TransitionMatrix product = factors[0].to_sparse();
  for (std::size_t f = 1; f < factors.size(); ++f) {
    const TransitionMatrix next = factors[f].to_sparse();
    TransitionMatrix k;
    k = Eigen::kroneckerProduct(product, next);
    k.makeCompressed();
    product.swap(k);
  }
  return product;
}

KroneckerOperator::KroneckerOperator(std::vector<KroneckerFactor> factors, Eigen::VectorXd weights,
                                     int threads)
    : factors_(std::move(factors)), weights_(std::move(weights)), threads_(threads) {
  const std::int64_t rows = kronecker_rows(factors_);
  const std::int64_t cols = kronecker_cols(factors_);
  DWPLAN_REQUIRE(rows == cols, "KroneckerOperator: the product is " << rows << " x " << cols
                                                                    << ", must be square");
  DWPLAN_REQUIRE(weights_.size() == 0 || weights_.size() == rows,
                 "KroneckerOperator: " << weights_.size() << " weights for " << rows
                                       << " states (give none or one per state)");
  for (Eigen::Index n = 0; n < weights_.size(); ++n)
    DWPLAN_REQUIRE(
        std::isfinite(weights_[n]) && weights_[n] >= 0,
        "KroneckerOperator: weight[" << n << "] = " << weights_[n] << " must be finite and >= 0");
  DWPLAN_REQUIRE(threads >= 0, "KroneckerOperator: threads = " << threads << " must be >= 0");
  rows_ = rows;
}

void KroneckerOperator::perform_op(const double* x, double* y) const {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto [n1, n2] = scratch_sizes(factors_);
  if (scratch_.size() < static_cast<std::size_t>(n1 + n2))
    scratch_.resize(static_cast<std::size_t>(n1 + n2));
  apply_with_scratch(factors_, x, y, scratch_.data(), n2 > 0 ? scratch_.data() + n1 : nullptr,
                     weights_.size() > 0 ? weights_.data() : nullptr, threads_);
}

Eigen::VectorXd kronecker_vector(const std::vector<Eigen::VectorXd>& vectors) {
  DWPLAN_REQUIRE(!vectors.empty(), "kronecker_vector: the list is empty");
  Eigen::VectorXd out = Eigen::VectorXd::Ones(1);
  for (std::size_t f = 0; f < vectors.size(); ++f) {
    const Eigen::VectorXd& v = vectors[f];
    DWPLAN_REQUIRE(v.size() >= 1, "kronecker_vector: vector " << f << " is empty");
    Eigen::VectorXd next(out.size() * v.size());
    for (Eigen::Index i = 0; i < out.size(); ++i) next.segment(i * v.size(), v.size()) = out[i] * v;
    out.swap(next);
  }
  return out;
}

}  // namespace dwplan

namespace dwplan {

StateSet kronecker_states(const std::vector<StateSet>& sets) {
  DWPLAN_REQUIRE(!sets.empty(), "kronecker_states: the list is empty");
  std::int64_t rows = 1;
  Eigen::Index dim = 0;
  for (std::size_t f = 0; f < sets.size(); ++f) {
    DWPLAN_REQUIRE(sets[f].rows() >= 1 && sets[f].cols() >= 1,
                   "kronecker_states: set " << f << " is empty");
    rows *= sets[f].rows();
    dim += sets[f].cols();
    DWPLAN_REQUIRE(rows <= (std::int64_t{1} << 31),
                   "kronecker_states: more than 2^31 product states");
  }
  DWPLAN_REQUIRE(dim <= kMaxStateDim,
                 "kronecker_states: total dimension " << dim << " above " << kMaxStateDim);
  StateSet out(rows, dim);
  for (std::int64_t I = 0; I < rows; ++I) {
    std::int64_t rest = I;
    Eigen::Index col = dim;
    for (std::size_t f = sets.size(); f-- > 0;) {
      const std::int64_t n = sets[f].rows();
      const std::int64_t i = rest % n;
      rest /= n;
      col -= sets[f].cols();
      out.row(I).segment(col, sets[f].cols()) = sets[f].row(i);
    }
  }
  return out;
}

}  // namespace dwplan
