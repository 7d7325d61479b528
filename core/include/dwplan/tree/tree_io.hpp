#pragma once
// Saving and loading a diffusion wavelet tree (built once per chain, reused for every task).
//
// File format "DWPTREE" version 2 (little-endian): magic "DWPTREE\0", u32 version, u64 payload
// size, u64 chain fingerprint, u64 FNV-1a checksum of the payload, then the payload (options,
// summary, dims, and per level the CSC arrays of basis_change, wavelets, operator, unpacked Φ and
// the pivots). Every failure is an InputError naming the file and what is wrong: missing file,
// wrong magic, unsupported version, truncated file, checksum mismatch (corruption), or a chain
// fingerprint different from the expected one.
#include <cstdint>
#include <string>

#include "dwplan/chain/markov_chain.hpp"
#include "dwplan/tree/diffusion_wavelet_tree.hpp"

namespace dwplan {

/// Version 2 added TreeOptions::count_rank_first and TreeLevelSummary::rank_count; a version-1
/// file is refused with an error that says to rebuild the tree.
inline constexpr std::uint32_t kTreeFileVersion = 2;

/// FNV-1a 64-bit hash of P's size, pattern and values (bitwise): equal chains, equal fingerprints.
std::uint64_t chain_fingerprint(const TransitionMatrix& P);

/// Writes the tree to `path` atomically (temporary file + rename). InputError if it cannot write.
void save_tree(const DiffusionWaveletTree& tree, const std::string& path);

/// Reads a tree. With expected_fingerprint ≠ 0, a tree of another chain is an InputError that
/// gives both fingerprints.
DiffusionWaveletTree load_tree(const std::string& path, std::uint64_t expected_fingerprint = 0);

/// load_tree(path, chain_fingerprint(P)).
DiffusionWaveletTree load_tree_for(const std::string& path, const TransitionMatrix& P);

}  // namespace dwplan
