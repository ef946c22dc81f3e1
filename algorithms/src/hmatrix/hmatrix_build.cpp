// H-matrix construction: the block cluster tree is walked once, depth first; admissible
// leaves are compressed by cross approximation (or the method asked for) as they are
// reached, and four sibling leaves are merged into one low-rank leaf on the way back up
// whenever that stores fewer numbers (Grasedyck 2005). So the blocks are never all held
// uncoarsened, and peak memory stays near the final storage.
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <map>
#include <optional>
#include <set>

#include <omp.h>

#include <Eigen/QR>

#include "aptk/algorithms/factorization.h"
#include "aptk/algorithms/hmatrix/hmatrix.h"
#include "aptk/core/error.h"
#include "aptk/core/parallel.h"
#include "../lapack.h"

namespace aptk {

using detail::concat;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

bool same_tree(const ClusterTree& a, const ClusterTree& b) {
  return a.size() == b.size() && a.nodes().size() == b.nodes().size() && a.perm() == b.perm();
}

std::vector<int> parents(const ClusterTree& t) {
  std::vector<int> p(t.nodes().size(), -1);
  for (std::size_t i = 0; i < t.nodes().size(); ++i)
    if (!t.node(int(i)).leaf()) {
      p[std::size_t(t.node(int(i)).left)] = int(i);
      p[std::size_t(t.node(int(i)).right)] = int(i);
    }
  return p;
}

/// Parents with dense children up to this many entries are assembled to be merged.
constexpr Index kAssembledMerge = 256 * 256;

/// Q R of [A B] (side by side), Q applied later: the row (or column) half of a merge.
struct HalfQr {
  Eigen::HouseholderQR<MatrixXd> qr;
  Index rank = 0;  ///< Rows of R kept: min(rows, columns).
  MatrixXd R() const { return qr.matrixQR().topRows(rank).triangularView<Eigen::Upper>(); }
};

HalfQr half_qr(const MatrixXd& A, const MatrixXd& B) {
  MatrixXd P(A.rows(), A.cols() + B.cols());
  P << A, B;
  HalfQr h;
  h.rank = std::min(P.rows(), P.cols());
  h.qr.compute(P);
  return h;
}

/// Four low-rank siblings [U0 V0^T, U1 V1^T; U2 V2^T, U3 V3^T] as one low-rank block to eps.
/// The joint factors are block diagonal ([U0 U1] over the first row half, [U2 U3] over the
/// second), so each half gets its own QR, and only the small core (at most 4k x 4k) an SVD:
/// half the work and memory of a QR of the zero-padded joint factors.
LowRank merge_low_rank(const std::array<const HBlock*, 4>& k, double eps) {
  const LowRank &a = k[0]->lr, &b = k[1]->lr, &c = k[2]->lr, &d = k[3]->lr;
  const HalfQr r1 = half_qr(a.U, b.U), r2 = half_qr(c.U, d.U);  // rows: (U0 U1), (U2 U3)
  const HalfQr c1 = half_qr(a.V, c.V), c2 = half_qr(b.V, d.V);  // columns: (V0 V2), (V1 V3)
  const MatrixXd R1 = r1.R(), R2 = r2.R(), S1 = c1.R(), S2 = c2.R();
  const Index ka = a.rank(), kb = b.rank(), kc = c.rank();
  MatrixXd M(r1.rank + r2.rank, c1.rank + c2.rank);
  M.topLeftCorner(r1.rank, c1.rank) = R1.leftCols(ka) * S1.leftCols(ka).transpose();
  M.topRightCorner(r1.rank, c2.rank) = R1.rightCols(kb) * S2.leftCols(kb).transpose();
  M.bottomLeftCorner(r2.rank, c1.rank) = R2.leftCols(kc) * S1.rightCols(kc).transpose();
  M.bottomRightCorner(r2.rank, c2.rank) = R2.rightCols(d.rank()) * S2.rightCols(d.rank()).transpose();
  MatrixXd W, Z;
  VectorXd S;
  detail::thin_svd(M, W, S, Z);
  Index r = S.size();
  {
    const double total = S.squaredNorm();
    double tail = 0;
    while (r > 0 && tail + S(r - 1) * S(r - 1) <= eps * eps * total) tail += S(r - 1) * S(r - 1), --r;
  }
  const Index m1 = a.rows(), m2 = c.rows(), n1 = a.cols(), n2 = b.cols();
  LowRank out{MatrixXd(m1 + m2, r), MatrixXd(n1 + n2, r)};
  auto expand = [&](const HalfQr& h, const MatrixXd& small, auto&& dest, Index rows) {
    MatrixXd X = MatrixXd::Zero(rows, small.cols());
    X.topRows(h.rank) = small;
    X.applyOnTheLeft(h.qr.householderQ());
    dest = X;
  };
  const MatrixXd WS = W.leftCols(r) * S.head(r).asDiagonal();
  expand(r1, WS.topRows(r1.rank), out.U.topRows(m1), m1);
  expand(r2, WS.bottomRows(r2.rank), out.U.bottomRows(m2), m2);
  expand(c1, Z.leftCols(r).topRows(c1.rank), out.V.topRows(n1), n1);
  expand(c2, Z.leftCols(r).bottomRows(c2.rank), out.V.bottomRows(n2), n2);
  return out;
}

/// The four sibling leaves under (R, C) as one low-rank leaf to eps, when that stores fewer
/// numbers than they do and stays below the dense crossover.
std::optional<LowRank> merged_leaf(const std::array<const HBlock*, 4>& kids, const ClusterTree& rows,
                                   const ClusterTree& cols, int R, int C, double eps) {
  const ClusterNode& Rn = rows.node(R);
  const ClusterNode& Cn = cols.node(C);
  std::size_t before = 0;
  Index k = 0;
  for (const HBlock* h : kids) {
    before += h->storage();
    k += h->low_rank ? h->lr.rank() : std::min(h->dense.rows(), h->dense.cols());
  }
  LowRank merged;
  const bool all_low_rank = kids[0]->low_rank && kids[1]->low_rank && kids[2]->low_rank && kids[3]->low_rank;
  if (all_low_rank && k == 0) {
    merged = LowRank{MatrixXd(Rn.size(), 0), MatrixXd(Cn.size(), 0)};
  } else if (all_low_rank && k < std::min(Rn.size(), Cn.size())) {
    merged = merge_low_rank(kids, eps);
  } else if (Rn.size() * Cn.size() <= kAssembledMerge) {
    // Dense leaves among them (the near field, small): assemble the parent block and cross
    // approximate it with full pivoting, giving up once the rank cannot pay.
    MatrixXd D(Rn.size(), Cn.size());
    for (const HBlock* h : kids) {
      const ClusterNode& rn = rows.node(h->row_node);
      const ClusterNode& cn = cols.node(h->col_node);
      D.block(rn.begin - Rn.begin, cn.begin - Cn.begin, rn.size(), cn.size()) = h->low_rank ? h->lr.dense() : h->dense;
    }
    const Index pays = Index(before) / (Rn.size() + Cn.size());  // ranks below this store fewer numbers
    merged = aca_full_pivoting(std::move(D), eps, pays + pays / 2 + 2);
    if (!merged.converged) return std::nullopt;
  } else {
    // A large block with a dense leaf (past the storage crossover): the children's joint
    // low-rank form on the parent block, then recompression.
    LowRank joint{MatrixXd::Zero(Rn.size(), k), MatrixXd::Zero(Cn.size(), k)};
    Index at = 0;
    for (const HBlock* h : kids) {
      const LowRank part = h->low_rank ? h->lr : svd_truncate(h->dense, 1e-15);
      const ClusterNode& rn = rows.node(h->row_node);
      const ClusterNode& cn = cols.node(h->col_node);
      joint.U.block(rn.begin - Rn.begin, at, rn.size(), part.rank()) = part.U;
      joint.V.block(cn.begin - Cn.begin, at, cn.size(), part.rank()) = part.V;
      at += part.rank();
    }
    joint.U.conservativeResize(Eigen::NoChange, at);
    joint.V.conservativeResize(Eigen::NoChange, at);
    merged = recompress(std::move(joint), eps);
  }
  const std::size_t after = std::size_t(merged.U.size() + merged.V.size());
  if (after < before && merged.rank() * (Rn.size() + Cn.size()) < Rn.size() * Cn.size()) return merged;
  return std::nullopt;
}

/// A well-mixed seed per block, so a block's cross approximation does not depend on the
/// order blocks are built in (or the thread that builds it).
std::uint64_t block_seed(std::uint64_t seed, int r, int c) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (std::uint64_t(r) * 0x100000001B3ULL + std::uint64_t(c) + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

/// Blocks with more entries than this are split into tasks; below, one thread builds the subtree.
constexpr Index kTaskEntries = 256 * 256;

class Builder {
 public:
  Builder(const MatrixOracle& A, const ClusterTree& rows, const ClusterTree& cols, const HMatrixOptions& o)
      : A_(A), rows_(rows), cols_(cols), o_(o), same_(same_tree(rows, cols)),
        eps_block_(o.coarsen ? o.eps / std::sqrt(2.0) : o.eps), progress_(o.progress, "H-matrix rows", std::size_t(rows.size())) {}

  /// The leaves of the block tree under (r, c), built and coarsened.
  std::vector<HBlock> build(int r, int c) {
    const ClusterNode& rn = rows_.node(r);
    const ClusterNode& cn = cols_.node(c);
    if (admissible(r, c)) return {compress(r, c)};
    if (rn.leaf() || cn.leaf()) return {dense(r, c)};
    const std::array<std::array<int, 2>, 4> kids{{{rn.left, cn.left}, {rn.left, cn.right}, {rn.right, cn.left}, {rn.right, cn.right}}};
    std::array<std::vector<HBlock>, 4> parts;
    if (rn.size() * cn.size() > kTaskEntries) {
      for (std::size_t q = 0; q < 4; ++q) {
#pragma omp task default(shared) firstprivate(q)
        errors_.run([&, q] { parts[q] = build(kids[q][0], kids[q][1]); });
      }
#pragma omp taskwait
    } else {
      for (std::size_t q = 0; q < 4; ++q) parts[q] = build(kids[q][0], kids[q][1]);
    }
    if (o_.coarsen && !stopped()) {
      bool leaves = true;
      for (std::size_t q = 0; q < 4; ++q)
        leaves = leaves && parts[q].size() == 1 && parts[q][0].row_node == kids[q][0] && parts[q][0].col_node == kids[q][1];
      if (leaves) {
        const std::array<const HBlock*, 4> four{&parts[0][0], &parts[1][0], &parts[2][0], &parts[3][0]};
        if (std::optional<LowRank> m = merged_leaf(four, rows_, cols_, r, c, eps_block_)) {
          return {HBlock{.row_node = r, .col_node = c, .low_rank = true, .lr = std::move(*m), .dense = {}}};
        }
      }
    }
    std::vector<HBlock> out;
    std::size_t total = 0;
    for (const auto& p : parts) total += p.size();
    out.reserve(total);
    for (auto& p : parts)
      for (HBlock& h : p) out.push_back(std::move(h));
    return out;
  }

  bool cancelled() const { return cancelled_.load(); }
  /// Runs the whole build, keeping the first exception of any task (OpenMP regions must not
  /// throw); rethrows it afterwards.
  std::vector<HBlock> build_all(int r, int c) {
    std::vector<HBlock> out;
#pragma omp parallel
#pragma omp master
    errors_.run([&] { out = build(r, c); });
    errors_.rethrow();
    if (!cancelled() && o_.progress) progress_.update(std::size_t(rows_.size()));
    return out;
  }

 private:
  bool admissible(int r, int c) const {
    const ClusterNode& ra = rows_.node(r);
    const ClusterNode& cb = cols_.node(c);
    const double dist = box_distance(ra, cb);
    if (o_.admissibility == Admissibility::Standard)
      return dist > 0 && std::min(ra.diameter(), cb.diameter()) <= o_.eta * dist;
    return same_ ? r != c : dist > 0;
  }

  std::vector<Index> indices(const ClusterTree& t, int node) const {
    const ClusterNode& n = t.node(node);
    return std::vector<Index>(t.perm().begin() + n.begin, t.perm().begin() + n.end);
  }

  MatrixXd assemble(const std::vector<Index>& ri, const std::vector<Index>& ci) const {
    MatrixXd D(Index(ri.size()), Index(ci.size()));
    VectorXd v;
    for (std::size_t j = 0; j < ci.size(); ++j) {
      A_.column(ci[j], ri, v);
      D.col(Index(j)) = v;
    }
    return D;
  }

  HBlock dense(int r, int c) {
    HBlock h{.row_node = r, .col_node = c, .low_rank = false, .lr = {}, .dense = {}};
    if (stopped()) return h;
    h.dense = assemble(indices(rows_, r), indices(cols_, c));
    finished(r, c);
    return h;
  }

  HBlock compress(int r, int c) {
    HBlock h{.row_node = r, .col_node = c, .low_rank = false, .lr = {}, .dense = {}};
    if (stopped()) return h;
    const std::vector<Index> ri = indices(rows_, r), ci = indices(cols_, c);
    BlockAccess access;
    access.rows = Index(ri.size());
    access.cols = Index(ci.size());
    access.row = [&](Index i, VectorXd& out) { A_.row(ri[std::size_t(i)], ci, out); };
    access.column = [&](Index j, VectorXd& out) { A_.column(ci[std::size_t(j)], ri, out); };
    LowRank lr;
    switch (o_.method) {
      case LowRankMethod::AcaPlus: lr = aca_plus(access, eps_block_, o_.max_rank, block_seed(o_.seed, r, c)); break;
      case LowRankMethod::Aca: lr = aca(access, eps_block_, o_.max_rank); break;
      case LowRankMethod::Svd: lr = svd_truncate(assemble(ri, ci), eps_block_, o_.max_rank); break;
      case LowRankMethod::Randomized: {
        const MatrixXd D = assemble(ri, ci);
        lr = randomized_low_rank(
            D.rows(), D.cols(), [&](const MatrixXd& X) { return MatrixXd(D * X); },
            [&](const MatrixXd& X) { return MatrixXd(D.transpose() * X); }, eps_block_, o_.max_rank,
            block_seed(o_.seed, r, c));
        break;
      }
    }
    const Index m = access.rows, n = access.cols;
    if (!lr.converged || lr.rank() * (m + n) >= m * n) {
      h.dense = assemble(ri, ci);  // past the storage crossover, or the cross approximation gave up
    } else {
      h.low_rank = true;
      h.lr = std::move(lr);
    }
    finished(r, c);
    return h;
  }

  /// Counts a finished leaf; the calling thread (OpenMP thread 0) reports progress.
  void finished(int r, int c) {
    const std::size_t entries = std::size_t(rows_.node(r).size()) * std::size_t(cols_.node(c).size());
    const std::size_t done = done_entries_.fetch_add(entries, std::memory_order_relaxed) + entries;
    if (omp_get_thread_num() == 0 && o_.progress &&
        !progress_.update(done / std::max<std::size_t>(1, std::size_t(cols_.size()))))
      cancelled_.store(true);
  }

  bool stopped() const { return cancelled_.load(std::memory_order_relaxed) || errors_.failed(); }

  const MatrixOracle& A_;
  const ClusterTree& rows_;
  const ClusterTree& cols_;
  const HMatrixOptions& o_;
  const bool same_;
  const double eps_block_;
  ProgressReporter progress_;
  std::atomic<std::size_t> done_entries_{0};
  std::atomic<bool> cancelled_{false};
  FirstError errors_;
};

}  // namespace

HMatrix HMatrix::from_dense(const MatrixXd& A, ClusterTree rows, ClusterTree cols, const HMatrixOptions& o) {
  if (A.rows() != rows.size() || A.cols() != cols.size())
    throw InputError(concat("matrix of ", A.rows(), "x", A.cols(), " for cluster trees over ", rows.size(), " rows and ",
                            cols.size(), " columns"));
  require_finite(A, "H-matrix input");
  const EntryOracle oracle(A.rows(), A.cols(), [&A](Index i, Index j) { return A(i, j); });
  return from_oracle(oracle, std::move(rows), std::move(cols), o);
}

HMatrix HMatrix::from_oracle(const MatrixOracle& A, ClusterTree rows, ClusterTree cols, const HMatrixOptions& o) {
  o.validate();
  if (A.rows() != rows.size() || A.cols() != cols.size())
    throw InputError(concat("matrix of ", A.rows(), "x", A.cols(), " for cluster trees over ", rows.size(), " rows and ",
                            cols.size(), " columns"));
  ThreadScope threads(o.threads);
  Stopwatch clock;
  HMatrix H(std::move(rows), std::move(cols), o);
  if (H.rows() > 0 && H.cols() > 0) {
    Builder builder(A, H.rows_, H.cols_, o);
    H.blocks_ = builder.build_all(H.rows_.root(), H.cols_.root());
    if (builder.cancelled()) throw Cancelled("H-matrix construction cancelled");
  }
  H.sort_blocks();
  H.index_blocks();
  Summary& s = H.summary_;
  s.method = "hmatrix-" + std::string(to_string(o.method));
  s.iterations = int(H.blocks_.size());
  s.total_seconds = clock.seconds();
  s.threads_requested = o.threads;
  s.threads_used = ThreadScope::current();
  const HMatrixStats st = H.stats();
  s.message = concat(st.low_rank_blocks, " low-rank and ", st.dense_blocks, " dense blocks, compression ", st.compression);
  return H;
}

void HMatrix::sort_blocks() {
  std::sort(blocks_.begin(), blocks_.end(), [&](const HBlock& a, const HBlock& b) {
    const auto ka = std::make_pair(rows_.node(a.row_node).begin, cols_.node(a.col_node).begin);
    const auto kb = std::make_pair(rows_.node(b.row_node).begin, cols_.node(b.col_node).begin);
    return ka < kb;
  });
}

void HMatrix::coarsen(double eps) {
  const std::vector<int> prow = parents(rows_), pcol = parents(cols_);
  std::set<std::pair<int, int>> failed;  // parents whose merge did not pay; their children never change
  bool changed = true;
  while (changed) {
    changed = false;
    std::map<std::pair<int, int>, std::size_t> where;
    for (std::size_t b = 0; b < blocks_.size(); ++b) where[{blocks_[b].row_node, blocks_[b].col_node}] = b;
    // Candidate groups: four sibling leaves under a parent not tried before.
    struct Candidate {
      int pr, pc;
      std::array<std::size_t, 4> kids;
      std::optional<LowRank> merged;
    };
    std::vector<Candidate> candidates;
    std::set<std::pair<int, int>> seen;
    for (std::size_t b = 0; b < blocks_.size(); ++b) {
      const int pr = prow[std::size_t(blocks_[b].row_node)], pc = pcol[std::size_t(blocks_[b].col_node)];
      if (pr < 0 || pc < 0 || failed.count({pr, pc}) || !seen.insert({pr, pc}).second) continue;
      const ClusterNode& R = rows_.node(pr);
      const ClusterNode& C = cols_.node(pc);
      Candidate cand{pr, pc, {}, std::nullopt};
      std::size_t found = 0;
      for (int r : {R.left, R.right})
        for (int c : {C.left, C.right}) {
          auto it = where.find({r, c});
          if (it != where.end()) cand.kids[found++] = it->second;
        }
      if (found == 4) candidates.push_back(std::move(cand));
    }
    // Each candidate is independent: merge them in parallel, apply in order.
    FirstError errors;
#pragma omp parallel for schedule(dynamic)
    for (std::size_t q = 0; q < candidates.size(); ++q)
      errors.run([&] {
        Candidate& cand = candidates[q];
        const std::array<const HBlock*, 4> four{&blocks_[cand.kids[0]], &blocks_[cand.kids[1]], &blocks_[cand.kids[2]],
                                                &blocks_[cand.kids[3]]};
        cand.merged = merged_leaf(four, rows_, cols_, cand.pr, cand.pc, eps);
      });
    errors.rethrow();
    std::vector<char> removed(blocks_.size(), 0);
    std::vector<HBlock> added;
    for (auto& cand : candidates) {
      if (!cand.merged) {
        failed.insert({cand.pr, cand.pc});
        continue;
      }
      for (std::size_t kb : cand.kids) removed[kb] = 1;
      added.push_back(HBlock{.row_node = cand.pr, .col_node = cand.pc, .low_rank = true, .lr = std::move(*cand.merged), .dense = {}});
      changed = true;
    }
    if (!changed) break;
    std::vector<HBlock> next;
    for (std::size_t b = 0; b < blocks_.size(); ++b)
      if (!removed[b]) next.push_back(std::move(blocks_[b]));
    for (auto& h : added) next.push_back(std::move(h));
    blocks_ = std::move(next);
  }
  sort_blocks();  // a canonical order: by row range, then column range
  index_blocks();
}

}  // namespace aptk
