#pragma once
// Saving and loading a diffusion wavelet tree — the orthonormal one (DiffusionWaveletTree) or the
// localized one (LocalizedTree) — built once per chain, reused for every task.
//
// File format "DWPTREE" version 3 (little-endian): magic "DWPTREE\0", u32 version, u64 payload
// size, u64 chain fingerprint, u64 FNV-1a checksum of the payload, then the payload. Its first
// byte is the basis kind (0 = orthonormal, 1 = localized), then:
//   orthonormal  options, summary, dims, and per level the CSC arrays of basis_change, wavelets,
//                operator, unpacked Φ and the pivots (version 2's payload, unchanged);
//   localized    options, summary (every field), then per level j the anchors S_j, R_j, G_j, the
//                unpacked Φ_j and, for j < J, C_j, X_j and the wavelet indices.
// Every stored matrix is sparse, so the file grows linearly with the states when the tree does
// (the localized tree; the orthonormal tree's unpacked Φ_j are dense from the first compressing
// levels on: 205 MB at 2,500 states).
// Every failure is an InputError naming the file and what is wrong: missing file, wrong magic,
// unsupported version (versions 1 and 2: "rebuild the tree with this dwplan"), truncated file,
// checksum mismatch (corruption), a malformed payload (sizes, indices, a NaN or Inf in a stored
// matrix), the other basis kind (naming the kind the file holds and the
// `dwplan tree --basis` option that builds the wanted one), or a chain fingerprint different from
// the expected one.
#include <cstdint>
#include <string>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"
#include "dwplan/tree/localized_tree.hpp"

namespace dwplan {

/// Version 2 added TreeOptions::count_rank_first and TreeLevelSummary::rank_count; version 3 the
/// basis kind and the localized tree. Older files are refused with an error that says to rebuild.
inline constexpr std::uint32_t kTreeFileVersion = 3;

/// The two kinds of tree a file can hold.
enum class TreeBasis : std::uint8_t {
  orthonormal = 0,  ///< DiffusionWaveletTree: the paper's exact construction (Algorithm 1)
  localized = 1,    ///< LocalizedTree: nested, localized, not orthonormal (issue 13)
};

/// "orthonormal" or "localized" (the `dwplan tree --basis` values).
const char* to_string(TreeBasis basis);

/// The inverse of to_string; anything else is an InputError naming the value and both choices.
TreeBasis parse_tree_basis(const std::string& name);

/// FNV-1a 64-bit hash of P's size, pattern and values (bitwise): equal chains, equal fingerprints.
std::uint64_t chain_fingerprint(const TransitionMatrix& P);

/// The kind of tree in `path`, from its header and first payload byte only (cheap: the payload is
/// not read, so its checksum is not verified — the loaders do that). InputError like the loaders
/// for a missing file, bad magic, an old version or a file shorter than the header.
TreeBasis tree_file_basis(const std::string& path);

/// Writes the tree to `path` atomically (temporary file + rename). InputError if it cannot write.
void save_tree(const DiffusionWaveletTree& tree, const std::string& path);
void save_tree(const LocalizedTree& tree, const std::string& path);

/// Reads an orthonormal tree. With expected_fingerprint ≠ 0, a tree of another chain is an
/// InputError that gives both fingerprints; a localized tree file is an InputError too.
DiffusionWaveletTree load_tree(const std::string& path, std::uint64_t expected_fingerprint = 0);

/// load_tree(path, chain_fingerprint(P)).
DiffusionWaveletTree load_tree_for(const std::string& path, const TransitionMatrix& P);

/// Reads a localized tree (the same checks; an orthonormal tree file is an InputError).
LocalizedTree load_localized_tree(const std::string& path, std::uint64_t expected_fingerprint = 0);

/// load_localized_tree(path, chain_fingerprint(P)).
LocalizedTree load_localized_tree_for(const std::string& path, const TransitionMatrix& P);

}  // namespace dwplan
