// Symmetric photography (Garg, Talvala, Levoy and Lensch 2006): the transport of
// a coaxial rig is symmetric (Helmholtz reciprocity) and data-sparse, so its
// blocks are nearly rank 1 and two images give one: lighting a block's columns
// C gives its column sums c = M 1, and by symmetry lighting its rows R gives its
// row sums r = M^T 1; M ~ c r^T / s with s = 1^T c = 1^T r (exact for rank 1).
//
// The planner, as the notes reconstruct the paper:
//  1. The floodlit image gives the root's rank-1 model.
//  2. Every unresolved block (R, C) is split into its 4 x 4 children: lighting each
//     quadrant of C (and of R) gives all 16 children's column and row sums, 4
//     patterns for a diagonal block.
//  3. A block is accepted as rank 1 when its model predicts its children's measured
//     sums to the relative error eps, beyond what the noise explains. A block that
//     fails is replaced by its children; one whose children are single pixels is
//     stored densely. Beyond the paper, two rules keep the light that test cannot see:
//     - a block whose light lies in one child passes whatever that child holds (the
//       model's predicted sums for it are its measured ones), so where the other
//       children's light is within the test's allowance, the block is not accepted: its
//       brightest child descends alone, and the others become quiet leaves;
//     - a quiet block (total below the noise, or within the allowance beside such a
//       dominant child) is not dropped: its measured total, spread as its parent's
//       model spreads it, is its leaf. Many such blocks add up to a visible part of the
//       light (interreflection far from the diagonal).
//  4. Accepted blocks are subtracted from every later image, which isolates the
//     unresolved ones: quadrants whose unresolved neighbourhoods do not meet, or meet
//     only through negligible couplings, are lit in the same pattern (a DSatur
//     colouring of that conflict graph). A negligible coupling's rank-1 prediction is
//     subtracted too (see `crosstalk`).
//  5. Until no block is unresolved (or max_level).
// The two estimates of each off-diagonal block's total come from different images:
// between the root's children (quadrants, or views), measured before anything is
// subtracted, their mismatch measures how symmetric the rig really is, and a mismatch
// beyond symmetry_tolerance (of those blocks' light) stops the run with an error naming it.
//
// The noise model is fitted as in dual photography: two black and two full frames.
// The result is an H-matrix over the rig's pixel quadtree (rank-1 leaves, dense
// leaves at pixel level, rank-0 leaves for zero blocks).
//
// Colour (beyond the paper): a camera of 3 channels under white patterns sees one symmetric
// transport per channel (reciprocity holds at every wavelength). The planner measures them
// together with the same patterns: every sum above holds one column per channel, a block's
// tests add its channels' misfits, signals and noise (one decision, one schedule), and each
// channel gets its own models. The result then has a row per camera value (channel planes,
// as every colour transport in aptk) over the rig's pixels. The paper's own acceptance
// test is not in the sources available to us: step 3 is a reconstruction.
// `flood_share`, `crosstalk` and `max_rank` go beyond the paper; docs/performance.md
// measures them.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <vector>

#include "aptk/acquisition/planner.h"
#include "aptk/algorithms/hmatrix/hmatrix.h"

namespace aptk::acquisition {

namespace internal {
struct PixelHierarchy;
}

struct SymmetricPhotographyOptions {
  double eps = 0.01;                 ///< Relative error a block's rank-1 model may make on its children's sums.
  /// Beyond the paper: a block's misfit is also allowed eps^2 x flood_share of the light its
  /// pixels receive under the flood, split by the share of the other side's pixels
  /// (sum over children of |flood[R_a]|^2 |C_b| / n + |flood[C_b]|^2 |R_a| / n): weak couplings
  /// then need not be exact relative to themselves, only to the light they add to. The errors
  /// of all blocks sum to about eps^2 (signal + 2 flood_share |flood|^2). 0: each block against
  /// its own sums only.
  double flood_share = 1.0;
  double noise_sigmas = 3;           ///< Allowance for noise, in standard deviations of the residual's norm.
  /// Mismatch of the two totals tolerated, as a share of the light of the blocks between the
  /// root's children (sum of |c - r| over sum of (c + r) / 2; 0: no check).
  double symmetry_tolerance = 0.05;
  int max_level = -1;                ///< Deepest level (-1: down to pixels); blocks left there stay rank 1.
  /// Scheduling: an unresolved coupling between nodes lit together has its rank-1 prediction
  /// subtracted, taken to be off by up to `crosstalk` of itself (1: no trust in it). It is
  /// negligible, and its nodes may share a pattern, when that error stays within eps of the
  /// readings it touches (their own signal and their share of the flood, as the acceptance test
  /// counts them), or below their noise; never above a tenth of a reading, the largest share
  /// measured safe. 0.2: on a path-traced coaxial scene (bench/rendered_coaxial.py) the
  /// predictions are off by more than a tenth, and the errors of couplings read together add
  /// up: at 0.1, 1.4-2.4% relighting error over five noise seeds, at 0.2, 1.2-1.3% (with
  /// 8-14% more patterns on the analytic scenes, at the same error there).
  double crosstalk = 0.2;
  /// 1: rank-1 leaves, as published. 2..4: the low-rank variant (beyond the paper): an
  /// off-diagonal block that fails the rank-1 test gets the rank <= max_rank model that its
  /// children's sums determine (generalized Nystrom: Y (Psi^T Y)^+ Z^T with Y = M 1_{C_b}
  /// and Z = M^T 1_{R_a}, of which c r^T / s is the rank-1 case); if that model predicts its
  /// grandchildren's sums, measured at the next level anyway, it becomes the leaf and its
  /// children stop descending.
  int max_rank = 1;  ///< (Only 1 with a colour camera.)
  /// Beyond the paper: an accepted block's children's sums, measured to test its model, also
  /// refine it. Each child whose sums the rank-1 model misses by more than their own noise gets
  /// the rank-1 model of its own sums (the block is stored as its children); no pattern is added.
  /// false: the accepted block's rank-1 model, as published.
  bool refine_leaves = true;
  /// Black frames averaged for the black level (>= 2). Their mean is subtracted from every
  /// frame, so its noise is common to all of them and adds up over the blocks of a row; per-level
  /// HDR does not reduce it. The published method takes two.
  int black_frames = 8;

  void validate() const;
};

struct SymmetricPhotographyStats {
  std::vector<std::size_t> accepted_per_level;  ///< Rank-1 leaves accepted at each level.
  /// Blocks whose light is below the noise, or within the allowance beside a concentrated
  /// block's dominant child: leaves of their measured total, spread as their parent's model
  /// spreads it (rank 0 when the total is not positive).
  std::vector<std::size_t> quiet_per_level;
  /// Blocks whose children other than the brightest held no more light than the acceptance test
  /// allows, so that it could not fail: the brightest child descended alone (beyond the paper).
  std::vector<std::size_t> concentrated_per_level;
  std::vector<std::size_t> dense_per_level;     ///< Dense leaves (children were pixels).
  /// Accepted blocks stored as their children, where some children's own sums beat the block's
  /// model (refine_leaves; counted in accepted_per_level too).
  std::vector<std::size_t> refined_per_level;
  std::vector<std::size_t> low_rank_per_level;  ///< Rank-k leaves of the low-rank variant (max_rank > 1).
  std::vector<std::size_t> nodes_in_parallel;   ///< Most unresolved nodes lit together, per level.
  std::vector<double> longest_exposure;         ///< Longest exposure of each level's frames, over the calibration one.
  std::vector<double> symmetry_mismatch;        ///< Mismatch of the two totals, per level, as symmetry_tolerance counts it (-1: none;
                                                ///< measured between the root's children only).
};

class SymmetricPhotographyPlanner final : public Planner {
 public:
  /// Throws InputError unless the device is coaxial (equal projector and camera views). A camera
  /// of 3 channels gives a colour transport (3 planes of rows).
  SymmetricPhotographyPlanner(const Device& device, SymmetricPhotographyOptions options = {});
  ~SymmetricPhotographyPlanner() override;

  std::vector<Pattern> next() override;
  void observe(const std::vector<Eigen::VectorXd>& radiance) override;
  void observe(const std::vector<Eigen::VectorXd>& radiance, const std::vector<double>& relative_exposure) override;
  /// Each pattern's image as the blocks measured so far predict it (accepted leaves, and the
  /// unresolved blocks' rank-1 models): fine levels light little, so their frames may be
  /// exposed longer (per-level HDR, beyond the paper).
  std::vector<double> predicted_peaks() const override;
  bool done() const override { return phase_ == 2; }
  const PlannerStats& stats() const override { return stats_; }
  std::string name() const override { return "symmetric-photography"; }

  const SymmetricPhotographyStats& symmetric_stats() const noexcept { return sym_; }
  /// The acquired transport (valid once done(); before, the blocks accepted so far).
  HMatrix hmatrix() const;

 private:
  // Every per-pixel quantity holds one column per camera channel.
  struct Candidate {  // an unresolved block (r <= c), with its measured sums
    int r, c;
    Eigen::MatrixXd col, col_var;  // over r's pixels: M 1
    Eigen::MatrixXd row, row_var;  // over c's pixels: M^T 1
  };
  struct Leaf {  // an accepted block (r <= c); (c, r) is its transpose
    int r, c;
    bool dense;
    // Low rank: channel k's block is U_k V_k^T, with U_k, V_k the k-th of `channels_` equal
    // column ranges of U and V (no columns: a zero block).
    Eigen::MatrixXd U, V;
    Eigen::MatrixXd M;  // dense: channel k's block in columns [k n, (k + 1) n)
  };
  // A dense leaf's response when a pattern lights all of its c (all of its r): the block's
  // row sums at r's pixels (column sums at c's), a column per channel. Most of the leaves a
  // pattern lights, it lights whole; a low-rank leaf's product costs as little without them.
  struct WholeSideSums {
    Eigen::MatrixXd c_lit, r_lit;
  };
  struct Pending {  // a block whose rank-k model awaits its grandchildren's sums
    int r, c;
    Eigen::MatrixXd U, V;
    std::vector<std::pair<int, int>> children;  // its children, candidates of the level being measured
  };
  struct Fit {
    double residual = 0, signal = 0, noise = 0, flood = 0;
    Eigen::Index entries = 0;
    bool passes(double eps, double sigmas, double flood_share) const;
  };
  /// Adds the misfit of the model U V^T of block (r, c) on the measured sums of the parts
  /// of its sub-block (r2, c2) (a candidate of this level).
  void add_fit(int r, int c, const Eigen::MatrixXd& U, const Eigen::MatrixXd& V, int r2, int c2, Fit& fit) const;
  struct Reading {
    Eigen::MatrixXd value, var;
  };
  void plan_level();
  struct Totals {  // of a block between the root's children: from its column sums, from its row sums
    double col, row;
  };
  void evaluate(const Candidate& cand, std::vector<Candidate>& next, std::vector<Totals>& mismatch);
  void add_child(int r, int c, Eigen::MatrixXd col, Eigen::MatrixXd col_var, Eigen::MatrixXd row,
                 Eigen::MatrixXd row_var, Eigen::MatrixXd shape_col, Eigen::MatrixXd shape_col_var,
                 Eigen::MatrixXd shape_row, Eigen::MatrixXd shape_row_var, bool quiet, std::vector<Candidate>& next,
                 std::vector<Totals>& mismatch);
  /// Per channel, the block's total s of its column and row sums, or 0 for a channel whose
  /// total is within its noise (its model is then not c r^T / s).
  Eigen::RowVectorXd model_totals(const Eigen::MatrixXd& col, const Eigen::MatrixXd& col_var,
                                  const Eigen::MatrixXd& row, const Eigen::MatrixXd& row_var) const;
  /// Whether a block's own measured sums estimate them better than a model that misses them by
  /// `misfit` (squared), given their noise `measured` and the model's own `predicted`, over `dof` values.
  bool own_sums_fit_better(double misfit, double measured, double predicted, double dof) const;
  /// model_totals of the unresolved block (read, lit).
  Eigen::RowVectorXd model_totals(int read, int lit) const;
  /// Sums as weights that add to 1 (negatives as 0), or even weights where they are noise.
  Eigen::VectorXd shape(const Eigen::VectorXd& sums, const Eigen::VectorXd& var) const;
  /// The rank-1 model of a block's measured sums, channel by channel: c r^T / s, or, for a
  /// channel whose total is within its noise, that total spread as the sums spread it.
  Leaf rank_one(int r, int c, const Eigen::MatrixXd& col, const Eigen::MatrixXd& col_var, const Eigen::MatrixXd& row,
                const Eigen::MatrixXd& row_var) const;
  /// The known leaves' response to the pattern that lights these quadtree nodes (tree order;
  /// pixels x channels), subtracted from its image.
  Eigen::MatrixXd known_response(const std::vector<int>& lit_nodes) const;
  /// Appends a resolved leaf and indexes it by its row and column nodes.
  void add_leaf(Leaf leaf);
  const Reading& reading(int lit, int read) const;
  /// Of a reading of `channel` at `radiance`, taken at `relative` times the calibration
  /// exposure, less the black frames (taken at the calibration exposure).
  double variance(double radiance, double relative, int channel) const;
  /// The brightest radiance of each pattern of the batch, predicted (before capture).
  std::vector<double> predict_peaks() const;
  /// Column sums of the unresolved block (read, lit) over read's pixels, and its row sums over lit's.
  std::pair<const Eigen::MatrixXd*, const Eigen::MatrixXd*> sums(int read, int lit) const;

  ProjectorDescription projector_;
  SymmetricPhotographyOptions options_;
  std::unique_ptr<internal::PixelHierarchy> h_;
  int channels_ = 1;
  int phase_ = 0;  // 0: calibration frames next, 1: levels, 2: done
  Eigen::MatrixXd black_;
  Eigen::MatrixXd flood_;  // the floodlit image (tree order), the scale of the flood_share allowance
  Eigen::VectorXd noise_a_, noise_b_;  // per channel
  std::vector<Candidate> candidates_;
  std::vector<Leaf> leaves_;
  // Per quadtree node, the leaves (ascending) with it as row or column node: a pattern's known
  // response visits only the leaves it lights, a few percent of them at the fine levels.
  std::vector<std::vector<int>> leaves_at_;
  std::vector<WholeSideSums> whole_sums_;  // per leaf (empty unless dense)
  std::vector<Pending> pending_;
  std::vector<std::vector<int>> lit_;          // quadtree nodes lit by each pattern of the batch
  std::map<int, std::vector<int>> reads_;      // lit node -> nodes whose pixels are read
  std::map<std::pair<int, int>, std::size_t> candidate_at_;  // (r, c), r <= c -> index in candidates_
  std::map<int, std::vector<int>> partners_;   // node -> nodes it shares an unresolved block with
  std::vector<std::map<int, int>> lit_parent_; // per pattern: parent node -> its part lit
  std::map<std::pair<int, int>, Reading> readings_;
  mutable std::optional<std::vector<double>> peaks_;  // predicted_peaks() of the batch, once asked
  PlannerStats stats_;
  SymmetricPhotographyStats sym_;
};

}  // namespace aptk::acquisition
