// Projector pattern generators and their decoders: the full pattern, quadtree
// blocks, Gray-code and plain binary stripes, shifted checkerboards for the
// direct/global separation of Nayar et al. (2006), and Hadamard S-matrix
// multiplexing (Schechner, Nayar and Belhumeur 2003) with demultiplexing.
#pragma once

#include "aptk/core/eigen.h"
#include <string>
#include <utility>
#include <vector>

#include "aptk/acquisition/device.h"

namespace aptk::acquisition {

/// One projector view of the pattern as a 16-bit gray PNG at the projector's size (value x
/// 65535), written to a temporary and renamed: what the folder device and `aptk patterns`
/// hand to other software.
void write_pattern_png(const std::string& path, const Pattern& pattern, const ProjectorDescription& projector,
                       int view = 0);

/// Every pixel at `value`.
Pattern full_pattern(const ProjectorDescription& p, double value = 1.0);

/// The projector cut into 2^level x 2^level blocks (the last row and column take the
/// remainder); pattern b lights block b (row-major) alone.
std::vector<Pattern> block_patterns(const ProjectorDescription& p, int level);

/// Stripes encoding x then y, most significant bit first; Gray code or plain binary.
/// With `inverse`, each plane is followed by its complement (robust decoding).
std::vector<Pattern> stripe_patterns(const ProjectorDescription& p, bool gray = true, bool inverse = true);

/// Per camera pixel, the projector (x, y) from the linearized frames of
/// stripe_patterns(p, gray, true): a bit is set where the plane outshines its
/// complement; pixels whose smallest |plane - complement| is below `min_contrast`
/// are marked invalid (shadowed, or lit only indirectly).
struct StripeDecoding {
  std::vector<int> x, y;
  std::vector<char> valid;
};
StripeDecoding decode_stripes(const std::vector<Eigen::VectorXd>& radiance, const ProjectorDescription& p,
                              bool gray = true, double min_contrast = 0.0);

/// Checkerboards of `square` x `square` pixels shifted by `step` along x and y:
/// (square / step)^2 patterns, every projector pixel lit in half of them.
std::vector<Pattern> checkerboard_patterns(const ProjectorDescription& p, int square, int step);

/// Direct and global components from frames under shifted high-frequency patterns
/// (Nayar et al. 2006): per pixel L+ = max, L- = min over the frames, and with the
/// projector's black level b, L_d = (L+ - L-) / (1 - b), L_g = 2 (L- - b L_d) / (1 + b).
struct DirectGlobal {
  Eigen::VectorXd direct, global;
};
DirectGlobal separate_direct_global(const std::vector<Eigen::VectorXd>& radiance, double black_level = 0);

/// The n x n S-matrix (n = 2^k - 1): the Sylvester Hadamard matrix of order n + 1 without
/// its first row and column, +1 -> 0 and -1 -> 1; each row holds (n + 1) / 2 ones.
Eigen::MatrixXd hadamard_s_matrix(int n);
/// Multiplexed patterns for `sources` (each a set of projector pixels lit together): n = the
/// smallest 2^k - 1 >= sources, pattern i lights source j where S(i, j) = 1 (extra columns unlit).
std::vector<Pattern> hadamard_patterns(const ProjectorDescription& p, const std::vector<std::vector<Eigen::Index>>& sources);
/// The image of each source alone from the n multiplexed images: x = S^-1 m, with
/// S^-1 = 2 / (n + 1) (2 S^T - J). Returns `sources` images.
std::vector<Eigen::VectorXd> hadamard_demultiplex(const std::vector<Eigen::VectorXd>& radiance, std::size_t sources);

}  // namespace aptk::acquisition
