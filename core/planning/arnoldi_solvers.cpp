#include <Spectra/GenEigsSolver.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <mutex>
#include <sstream>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/planning/perron_solvers.hpp"
#include "perron_common.hpp"

// ARPACK (libarpack2), Fortran 77 with gfortran's calling convention: every argument by
// reference, LOGICAL as int, and the hidden lengths of CHARACTER arguments appended as size_t.
extern "C" {
void dnaupd_(int* ido, const char* bmat, const int* n, const char* which, const int* nev,
             const double* tol, double* resid, const int* ncv, double* v, const int* ldv,
             int* iparam, int* ipntr, double* workd, double* workl, const int* lworkl, int* info,
             std::size_t bmat_len, std::size_t which_len);
void dneupd_(const int* rvec, const char* howmny, int* select, double* dr, double* di, double* z,
             const int* ldz, const double* sigmar, const double* sigmai, double* workev,
             const char* bmat, const int* n, const char* which, const int* nev, const double* tol,
             double* resid, const int* ncv, double* v, const int* ldv, int* iparam, int* ipntr,
             double* workd, double* workl, const int* lworkl, int* info, std::size_t howmny_len,
             std::size_t bmat_len, std::size_t which_len);
}

namespace dwplan {
namespace {

// Spectra's OpType concept over dwplan's LinearOperator.
class SpectraOp {
 public:
  using Scalar = double;
  explicit SpectraOp(const LinearOperator& A) : A_(A) {}
  Eigen::Index rows() const { return A_.rows(); }
  Eigen::Index cols() const { return A_.rows(); }
  void perform_op(const double* x, double* y) const { A_.perform_op(x, y); }

 private:
  const LinearOperator& A_;
};

std::mutex& arpack_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace

EigenResult arnoldi_spectra(const LinearOperator& A, const EigenOptions& options) {
  detail::WallTimer timer;
  const Eigen::Index n = A.rows();
  options.validate(n);
  DWPLAN_REQUIRE(n >= 3, "arnoldi_spectra: needs n >= 3 (n = " << n << ")");
  const int ncv = detail::krylov_dimension(options, n);
  EigenResult result;
  SpectraOp op(A);
  Spectra::GenEigsSolver<SpectraOp> eigs(op, 1, ncv);
  Eigen::VectorXd start = detail::start_vector(options, n);
  eigs.init(start.data());
  bool claimed = false;
  std::string detail;
  try {
    eigs.compute(Spectra::SortRule::LargestReal, options.max_iterations, options.tolerance);
    claimed = eigs.info() == Spectra::CompInfo::Successful;
  } catch (const std::exception& e) {
    detail = std::string("Spectra threw: ") + e.what();
  }
  result.iterations = eigs.num_iterations();
  result.matvecs = eigs.num_operations();
  if (claimed) {
    const Eigen::VectorXcd values = eigs.eigenvalues();
    const Eigen::MatrixXcd vectors = eigs.eigenvectors();
    if (values.size() >= 1 && vectors.cols() >= 1) {
      if (std::abs(values[0].imag()) > 1e-8 * std::abs(values[0])) {
        std::ostringstream why;
        why << "top Ritz value is complex: " << values[0];
        result.status = EigenStatus::numerical_issue;
        result.message = why.str();
        result.lambda = values[0].real();
        result.residual = std::numeric_limits<double>::infinity();
        result.seconds = timer.seconds();
        return result;
      }
      // A real eigenvector is determined up to a complex phase: rotate the largest entry real.
      Eigen::Index imax = 0;
      vectors.col(0).cwiseAbs().maxCoeff(&imax);
      const std::complex<double> phase = std::conj(vectors(imax, 0)) / std::abs(vectors(imax, 0));
      result.z = (vectors.col(0) * phase).real();
    }
  } else if (detail.empty()) {
    detail = "Spectra: NotConverging";
  }
  detail::finalize(A, options, claimed, false, detail, result);
  result.seconds = timer.seconds();
  return result;
}

EigenResult arnoldi_arpack(const LinearOperator& A, const EigenOptions& options) {
  detail::WallTimer timer;
  const Eigen::Index n_index = A.rows();
  options.validate(n_index);
  DWPLAN_REQUIRE(n_index >= 3, "arnoldi_arpack: needs n >= 3 (n = " << n_index << ")");
  DWPLAN_REQUIRE(n_index < (1 << 30), "arnoldi_arpack: n = " << n_index << " is too large");
  const int n = static_cast<int>(n_index);
  const int nev = 1;
  const int ncv = detail::krylov_dimension(options, n_index);
  const int ldv = n;
  const int lworkl = 3 * ncv * ncv + 6 * ncv;
  const double tol = options.tolerance;
  EigenResult result;

  Eigen::VectorXd resid = detail::start_vector(options, n_index);
  std::vector<double> v(static_cast<std::size_t>(n) * ncv), workd(3 * static_cast<std::size_t>(n)),
      workl(lworkl);
  int iparam[11] = {0}, ipntr[14] = {0};
  iparam[0] = 1;                       // exact shifts
  iparam[2] = options.max_iterations;  // maximum Arnoldi update iterations
  iparam[6] = 1;                       // mode 1: A x = λ x
  int ido = 0, info = 1;               // info = 1: resid holds the start vector
  const char bmat[] = "I", which[] = "LR";

  std::lock_guard<std::mutex> lock(arpack_mutex());
  while (true) {
    dnaupd_(&ido, bmat, &n, which, &nev, &tol, resid.data(), &ncv, v.data(), &ldv, iparam, ipntr,
            workd.data(), workl.data(), &lworkl, &info, 1, 2);
    if (ido == -1 || ido == 1) {
      A.perform_op(workd.data() + ipntr[0] - 1, workd.data() + ipntr[1] - 1);
      ++result.matvecs;
      continue;
    }
    break;
  }
  result.iterations = iparam[2];
  std::ostringstream detail;
  bool claimed = false, issue = false;
  if (info < 0) {
    issue = true;
    detail << "ARPACK dnaupd error info = " << info;
  } else {
    if (info == 1) detail << "ARPACK: maximum number of iterations reached";
    if (info == 3) {
      issue = true;
      detail << "ARPACK: no shifts could be applied (try a larger krylov_dimension)";
    }
    const int nconv = iparam[4];
    if (nconv >= 1) {
      const int rvec = 1;
      const char howmny[] = "A";
      std::vector<int> select(ncv, 0);
      std::vector<double> dr(nev + 1), di(nev + 1), zbuf(static_cast<std::size_t>(n) * (nev + 1)),
          workev(3 * ncv);
      const double sigmar = 0, sigmai = 0;
      int ierr = 0;
      dneupd_(&rvec, howmny, select.data(), dr.data(), di.data(), zbuf.data(), &n, &sigmar, &sigmai,
              workev.data(), bmat, &n, which, &nev, &tol, resid.data(), &ncv, v.data(), &ldv,
              iparam, ipntr, workd.data(), workl.data(), &lworkl, &ierr, 1, 1, 2);
      if (ierr != 0) {
        issue = true;
        detail << "ARPACK dneupd error info = " << ierr;
      } else if (std::abs(di[0]) > 1e-8 * std::hypot(dr[0], di[0])) {
        issue = true;
        detail << "top Ritz value is complex: " << dr[0] << " + " << di[0] << "i";
      } else {
        claimed = true;
        result.z = Eigen::Map<Eigen::VectorXd>(zbuf.data(), n);
      }
    }
  }
  detail::finalize(A, options, claimed, false, detail.str(), result);
  if (issue) result.status = EigenStatus::numerical_issue;
  result.seconds = timer.seconds();
  return result;
}

}  // namespace dwplan
