// The localized tree's payload in the tree file (dwplan/tree/tree_io.hpp, version 3, basis kind
// 1): options, summary (every field), then per level j the anchors S_j, R_j, G_j, the unpacked
// Φ_j and, for j < J, C_j, X_j and the wavelet indices. Only sparse matrices and index lists are
// stored, so the file follows the tree's nnz (linear in the states). On load every size is checked
// against the level dimensions, and the anchors and wavelet indices must be ascending and in
// range, so a crafted file cannot give a tree whose accessors index out of bounds.
#include <cstdint>
#include <string>
#include <vector>

#include "dwplan/error.hpp"
#include "dwplan/tree/localized_tree.hpp"
#include "dwplan/tree/tree_io.hpp"
#include "tree_file_codec.hpp"

namespace dwplan {
namespace {

void put_options(detail::TreeFileWriter& w, const LocalizedTreeOptions& o) {
  w.put(o.precision);
  w.put<std::int32_t>(o.max_levels);
  w.put<std::int64_t>(o.stop_dim);
  w.put(o.operator_drop);
  w.put(o.basis_drop);
  w.put(o.identity_ratio);
  w.put<std::int64_t>(o.leaf_size);
  w.put<std::int64_t>(o.merge_candidates);
  w.put<std::int32_t>(o.max_stalled_levels);
  w.put<std::int32_t>(o.precision_probes);
  w.put<std::int64_t>(o.dense_condition_max);
  w.put<std::int32_t>(o.threads);
}

LocalizedTreeOptions get_options(detail::TreeFileReader& r) {
  LocalizedTreeOptions o;
  o.precision = r.get<double>();
  o.max_levels = r.get<std::int32_t>();
  o.stop_dim = r.get<std::int64_t>();
  o.operator_drop = r.get<double>();
  o.basis_drop = r.get<double>();
  o.identity_ratio = r.get<double>();
  o.leaf_size = r.get<std::int64_t>();
  o.merge_candidates = r.get<std::int64_t>();
  o.max_stalled_levels = r.get<std::int32_t>();
  o.precision_probes = r.get<std::int32_t>();
  o.dense_condition_max = r.get<std::int64_t>();
  o.threads = r.get<std::int32_t>();
  return o;
}

void put_level(detail::TreeFileWriter& w, const LocalizedLevelSummary& s) {
  w.put<std::int32_t>(s.level);
  w.put<std::uint8_t>(s.identity_basis ? 1 : 0);
  w.put<std::uint8_t>(s.gram_condition_dense ? 1 : 0);
  for (std::int64_t v :
       {s.dim, s.next_dim, s.wavelet_dim, s.nnz_basis_change, s.nnz_interpolation, s.nnz_operator,
        s.nnz_gram, s.nnz_scaling, s.support_median, s.support_p95, s.leaf_blocks, s.final_blocks})
    w.put(v);
  for (double v : {s.tolerance, s.span_precision, s.gram_condition, s.id_seconds, s.product_seconds,
                   s.check_seconds, s.seconds, s.peak_rss_mib})
    w.put(v);
}

LocalizedLevelSummary get_level(detail::TreeFileReader& r) {
  LocalizedLevelSummary s;
  s.level = r.get<std::int32_t>();
  s.identity_basis = r.get<std::uint8_t>() != 0;
  s.gram_condition_dense = r.get<std::uint8_t>() != 0;
  for (std::int64_t* v : {&s.dim, &s.next_dim, &s.wavelet_dim, &s.nnz_basis_change,
                          &s.nnz_interpolation, &s.nnz_operator, &s.nnz_gram, &s.nnz_scaling,
                          &s.support_median, &s.support_p95, &s.leaf_blocks, &s.final_blocks})
    *v = r.get<std::int64_t>();
  for (double* v : {&s.tolerance, &s.span_precision, &s.gram_condition, &s.id_seconds,
                    &s.product_seconds, &s.check_seconds, &s.seconds, &s.peak_rss_mib})
    *v = r.get<double>();
  return s;
}

/// Entries strictly ascending, each in [0, bound) (anchors and wavelet indices).
void require_ascending(const detail::TreeFileReader& r, const std::vector<std::int64_t>& v,
                       std::int64_t bound, int level, const char* what) {
  for (std::size_t k = 0; k < v.size(); ++k)
    DWPLAN_REQUIRE(v[k] >= 0 && v[k] < bound && (k == 0 || v[k] > v[k - 1]),
                   "tree file " << r.path() << ": level " << level << " " << what
                                << " are not ascending in [0, " << bound << ")");
}

void require_size(const detail::TreeFileReader& r, const SparseMatrixD& M, std::int64_t rows,
                  std::int64_t cols, int level, const char* what) {
  DWPLAN_REQUIRE(M.rows() == rows && M.cols() == cols,
                 "tree file " << r.path() << ": level " << level << " " << what << " is "
                              << M.rows() << " x " << M.cols() << ", expected " << rows << " x "
                              << cols);
}

}  // namespace

/// Serialization access to LocalizedTree's private members.
struct LocalizedTreeAccess {
  static void payload(const LocalizedTree& t, detail::TreeFileWriter& w) {
    w.put<std::uint8_t>(static_cast<std::uint8_t>(TreeBasis::localized));
    put_options(w, t.options_);
    const LocalizedTreeSummary& s = t.summary_;
    w.put_string(s.stop_reason);
    w.put<std::int32_t>(s.threads);
    for (double v : {s.precision, s.operator_drop, s.basis_drop, s.max_span_precision,
                     s.max_gram_condition, s.seconds})
      w.put(v);
    const int J = t.levels();
    DWPLAN_DEMAND(s.levels.size() == static_cast<std::size_t>(J) + 1,
                  s.levels.size() << " level summaries for " << J << " levels");
    w.put<std::uint64_t>(s.levels.size());
    for (const LocalizedLevelSummary& l : s.levels) put_level(w, l);
    for (int j = 0; j <= J; ++j) {
      w.put_vector(t.anchors_[j]);
      w.put_matrix(t.operators_[j]);
      w.put_matrix(t.gram_[j]);
      w.put_matrix(t.scaling_[j]);
      if (j < J) {
        w.put_matrix(t.basis_change_[j]);
        w.put_matrix(t.interpolation_[j]);
        w.put_vector(t.wavelet_indices_[j]);
      }
    }
  }

  static LocalizedTree from_payload(detail::TreeFileReader& r, std::uint64_t fingerprint) {
    const std::string& path = r.path();
    LocalizedTree t;
    t.fingerprint_ = fingerprint;
    t.options_ = get_options(r);
    LocalizedTreeSummary& s = t.summary_;
    s.stop_reason = r.get_string();
    s.threads = r.get<std::int32_t>();
    for (double* v : {&s.precision, &s.operator_drop, &s.basis_drop, &s.max_span_precision,
                      &s.max_gram_condition, &s.seconds})
      *v = r.get<double>();
    const auto nlev = r.get<std::uint64_t>();
    DWPLAN_REQUIRE(nlev >= 1 && nlev <= 65,
                   "tree file " << path << ": malformed level count " << nlev);
    for (std::uint64_t i = 0; i < nlev; ++i) s.levels.push_back(get_level(r));
    const int J = static_cast<int>(nlev) - 1;
    // Reserved: a reallocation would copy every matrix (Eigen 3.4's SparseMatrix cannot move).
    for (auto* v : {&t.operators_, &t.gram_, &t.scaling_, &t.basis_change_, &t.interpolation_})
      v->reserve(nlev);
    std::int64_t states = 0;
    for (int j = 0; j <= J; ++j) {
      // n_j is read from R_j (anchors come first, so their length is checked once R_j is known).
      std::vector<std::int64_t> anchors = r.get_array<std::int64_t>();
      r.append_matrix(t.operators_);
      const std::int64_t nj = t.operators_[j].rows();
      if (j == 0) states = nj;
      DWPLAN_REQUIRE(static_cast<std::int64_t>(anchors.size()) == nj,
                     "tree file " << path << ": level " << j << " has " << anchors.size()
                                  << " anchors for " << nj << " functions");
      require_ascending(r, anchors, states, j, "anchors");
      t.anchors_.push_back(std::move(anchors));
      require_size(r, t.operators_[j], nj, nj, j, "operator R_j");
      r.append_matrix(t.gram_);
      require_size(r, t.gram_[j], nj, nj, j, "Gram matrix G_j");
      r.append_matrix(t.scaling_);
      require_size(r, t.scaling_[j], states, nj, j, "unpacked Phi_j");
      if (j > 0) {
        require_size(r, t.basis_change_[j - 1], t.operators_[j - 1].rows(), nj, j - 1,
                     "basis change C_j");
        require_size(r, t.interpolation_[j - 1], nj, t.operators_[j - 1].rows(), j - 1,
                     "interpolation X_j");
        const std::int64_t wavelets = t.operators_[j - 1].rows() - nj;
        DWPLAN_REQUIRE(static_cast<std::int64_t>(t.wavelet_indices_[j - 1].size()) == wavelets,
                       "tree file " << path << ": level " << j - 1 << " has "
                                    << t.wavelet_indices_[j - 1].size() << " wavelets, expected "
                                    << wavelets);
      }
      if (j < J) {
        r.append_matrix(t.basis_change_);
        r.append_matrix(t.interpolation_);
        t.wavelet_indices_.push_back(r.get_array<std::int64_t>());
        require_ascending(r, t.wavelet_indices_[j], nj, j, "wavelet indices");
      }
    }
    DWPLAN_REQUIRE(r.at_end(), "tree file " << path << ": trailing bytes after the payload");
    return t;
  }
};

void save_tree(const LocalizedTree& tree, const std::string& path) {
  detail::write_tree_file(
      path, [&](detail::TreeFileWriter& w) { LocalizedTreeAccess::payload(tree, w); },
      tree.chain_fingerprint());
}

LocalizedTree load_localized_tree(const std::string& path, std::uint64_t expected_fingerprint) {
  const detail::TreeFileContents file =
      detail::read_tree_file(path, TreeBasis::localized, expected_fingerprint);
  detail::TreeFileReader reader = file.reader(path);
  return LocalizedTreeAccess::from_payload(reader, file.fingerprint);
}

LocalizedTree load_localized_tree_for(const std::string& path, const TransitionMatrix& P) {
  return load_localized_tree(path, chain_fingerprint(P));
}

}  // namespace dwplan
