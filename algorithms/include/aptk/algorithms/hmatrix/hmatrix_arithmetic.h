// Sums and products of H-matrices in H-arithmetic (Hackbusch 2015, ch. 7; Grasedyck and
// Hackbusch 2003). The result keeps a given block structure, and every block sum is
// truncated back to it at the relative tolerance eps (low-rank blocks by QR + SVD
// recompression, dense blocks exactly):
//
//   add_scaled(alpha, A, C)       C += alpha A      A on C's cluster trees
//   add_product(alpha, A, B, C)   C += alpha A B    A's rows and C's on one tree, B's columns
//                                                   and C's on one, A's columns and B's rows
//   add(alpha, A, beta, B)        alpha A + beta B, on A's blocks
//   multiply(A, B)                A B, on A's blocks (A's columns and B's on one tree)
//
// Blocks of any of them may be partitioned differently: a leaf facing a split block is split
// for the duration of the sum and merged back (truncated) after it. The block trees must
// split rows and columns together, as HMatrix::from_oracle builds them; InputError otherwise.
//
// Error: each truncation discards at most eps of the block sum it truncates, so a sum's
// error is at most eps of the result's blocks; a product's accumulates over the levels of the
// recursion (about depth x eps relative, the usual bound of H-arithmetic).
#pragma once

#include "aptk/algorithms/hmatrix/hmatrix.h"

namespace aptk {

struct HArithmeticOptions {
  double eps = 1e-6;  ///< Relative Frobenius tolerance of every truncated block sum, 0 < eps < 1.
  int threads = 0;    ///< Threads of the dense kernels (0: the default).

  void validate() const;
  OptionValues describe() const;
};

/// C += alpha A. Returns the summary (time; C's storage in its message).
Summary add_scaled(double alpha, const HMatrix& A, HMatrix& C, const HArithmeticOptions& options = {});
/// C += alpha A B.
Summary add_product(double alpha, const HMatrix& A, const HMatrix& B, HMatrix& C,
                    const HArithmeticOptions& options = {});
/// alpha A + beta B on A's block structure.
HMatrix add(double alpha, const HMatrix& A, double beta, const HMatrix& B, const HArithmeticOptions& options = {});
/// A B on A's block structure (A's column tree must be B's column tree as well as its row tree).
HMatrix multiply(const HMatrix& A, const HMatrix& B, const HArithmeticOptions& options = {});

}  // namespace aptk
