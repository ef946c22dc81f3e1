#include "aptk/algorithms/rti_io.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "aptk/core/atomic_file.h"
#include "aptk/core/error.h"

namespace aptk {

using detail::concat;
using Eigen::Index;

void write_rti(h5::File& f, const RtiFit& fit, const Eigen::Matrix3Xd& normals) {
  const Rti& r = fit.rti;
  r.validate();
  const std::size_t h = std::size_t(r.height), w = std::size_t(r.width), P = h * w;
  const std::size_t planes = std::size_t(r.planes()), T = std::size_t(r.terms());
  Tensor<double> coef({h, w, planes, T}, {"y", "x", "plane", "term"}), error({h, w}, {"y", "x"}),
      nrm({h, w, 3}, {"y", "x", "component"});
  Tensor<std::int64_t> mask({h, w}, {"y", "x"});
  for (std::size_t p = 0; p < P; ++p) {
    for (std::size_t k = 0; k < planes * T; ++k) coef[p * planes * T + k] = r.coefficients(Index(p), Index(k));
    error[p] = fit.error.size() == Index(P) ? fit.error(Index(p)) : 0.0;
    if (normals.cols() == Index(P))
      for (int c = 0; c < 3; ++c) nrm[p * 3 + std::size_t(c)] = normals(c, Index(p));
    mask[p] = r.mask[p] ? 1 : 0;
  }
  f.write("/rti/coefficients", coef);
  f.write("/rti/error", error);
  f.write("/rti/mask", mask);
  if (normals.cols() == Index(P)) f.write("/rti/normals", nrm);
  if (r.colour == RtiColour::Lrgb) {
    Tensor<double> colour({h, w, 3}, {"y", "x", "channel"});
    for (std::size_t p = 0; p < P; ++p)
      for (int c = 0; c < 3; ++c) colour[p * 3 + std::size_t(c)] = r.pixel_colour(Index(p), c);
    f.write("/rti/colour", colour);
  }
  if (r.lights.cols() > 0) f.write_matrix("/rti/lights", r.lights.transpose());
  f.set_attribute("/rti", "basis", to_string(r.basis));
  f.set_attribute("/rti", "order", r.order);
  f.set_attribute("/rti", "colour", to_string(r.colour));
  f.set_attribute("/rti", "rms_error", fit.rms_error);
  f.set_attribute("/rti", "encoding", r.srgb_encoded ? "srgb" : "linear");
  write_summary(f, "/rti", fit.summary);
}

Rti read_rti(const h5::File& f) {
  if (!f.exists("/rti/coefficients"))
    throw InputError(concat(f.where("/rti/coefficients"), ": missing; not an RTI file (made by aptk ptm fit)"));
  Rti r;
  r.basis = parse_rti_basis(f.string_attribute("/rti", "basis").value_or("ptm"));
  r.colour = parse_rti_colour(f.string_attribute("/rti", "colour").value_or("lrgb"));
  r.order = int(f.integer_attribute("/rti", "order", 0, 4).value_or(0));
  r.srgb_encoded = f.string_attribute("/rti", "encoding").value_or("srgb") != "linear";
  const Tensor<double> coef = f.read<double>("/rti/coefficients");
  const std::size_t T = std::size_t(r.terms()), planes = std::size_t(r.planes());
  if (coef.order() != 4 || coef.dim(2) != planes || coef.dim(3) != T)
    throw InputError(concat(f.where("/rti/coefficients"), ": shape ", coef.shape_string(), ", expected H x W x ", planes,
                            " x ", T, " for ", to_string(r.basis), " ", to_string(r.colour)));
  r.height = int(coef.dim(0));
  r.width = int(coef.dim(1));
  const std::size_t P = coef.dim(0) * coef.dim(1);
  r.coefficients.resize(Index(P), Index(planes * T));
  for (std::size_t p = 0; p < P; ++p)
    for (std::size_t k = 0; k < planes * T; ++k) r.coefficients(Index(p), Index(k)) = coef[p * planes * T + k];
  if (f.exists("/rti/lights")) {
    const Eigen::MatrixXd l = f.read_matrix("/rti/lights");
    if (l.cols() != 3) throw InputError(concat(f.where("/rti/lights"), ": ", l.cols(), " columns, expected 3 (x, y, z)"));
    r.lights = l.transpose();
  }
  r.mask.assign(P, 1);
  if (f.exists("/rti/mask")) {
    const Tensor<double> m = f.read<double>("/rti/mask");
    if (m.size() != P) throw InputError(concat(f.where("/rti/mask"), ": ", m.size(), " pixels, expected ", P));
    for (std::size_t p = 0; p < P; ++p) r.mask[p] = m[p] != 0;
  }
  if (r.colour == RtiColour::Lrgb) {
    const Tensor<double> c = f.read<double>("/rti/colour");
    if (c.size() != 3 * P) throw InputError(concat(f.where("/rti/colour"), ": ", c.size() / 3, " pixels, expected ", P));
    r.pixel_colour.resize(Index(P), 3);
    for (std::size_t p = 0; p < P; ++p)
      for (int k = 0; k < 3; ++k) r.pixel_colour(Index(p), k) = c[p * 3 + std::size_t(k)];
  }
  r.validate();
  return r;
}

namespace {

// Bytes of one coefficient: q = round(x / scale + bias) for PTM, round((x - bias) / scale * 255)
// for .rti, clamped to a byte.
std::uint8_t to_byte(double q) { return std::uint8_t(std::clamp(std::lround(q), 0L, 255L)); }

// Each term's range over the masked pixels (and planes).
void term_ranges(const Rti& r, double unit, std::vector<double>& lo, std::vector<double>& hi) {
  const int T = r.terms();
  lo.assign(std::size_t(T), 0.0);
  hi.assign(std::size_t(T), 0.0);
  for (int t = 0; t < T; ++t) {
    bool any = false;
    for (Index p = 0; p < r.pixels(); ++p)
      for (int k = 0; k < r.planes() && r.mask[std::size_t(p)]; ++k) {
        const double a = unit * r.coefficients(p, k * T + t);
        if (!any) lo[std::size_t(t)] = hi[std::size_t(t)] = a, any = true;
        lo[std::size_t(t)] = std::min(lo[std::size_t(t)], a);
        hi[std::size_t(t)] = std::max(hi[std::size_t(t)], a);
      }
  }
}

// The header's text lines, read byte by byte (the binary part follows the last newline).
class HeaderReader {
 public:
  HeaderReader(std::istream& in, std::string path) : in_(in), path_(std::move(path)) {}
  std::string line() {
    std::string s;
    char c;
    while (in_.get(c)) {
      if (c == '\n') return s;
      if (c != '\r') s += c;
      if (s.size() > 4096) fail("a header line longer than 4096 characters");
    }
    fail("the header ends early");
  }
  [[noreturn]] void fail(const std::string& what) const {
    throw InputError(concat("'", path_, "': ", what));
  }

 private:
  std::istream& in_;
  std::string path_;
};

std::vector<double> numbers(const std::string& text) {
  std::istringstream s(text);
  std::vector<double> v;
  double x;
  while (s >> x) v.push_back(x);
  return v;
}

std::ifstream open_binary(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(concat("cannot open '", path, "'"));
  return in;
}

void read_bytes(std::istream& in, std::vector<std::uint8_t>& bytes, std::size_t count, const std::string& path,
                const std::string& what) {
  bytes.resize(count);
  in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(count));
  if (std::size_t(in.gcount()) != count)
    throw InputError(concat("'", path, "': ", what, " cut off: ", in.gcount(), " of ", count, " bytes"));
}

// Width and height from the header; the file must be big enough for `bytes_per_pixel` before
// anything is allocated.
void check_size(const std::string& path, double width, double height, double bytes_per_pixel) {
  if (!(width >= 1 && height >= 1 && width <= 65536 && height <= 65536 && width == std::floor(width) &&
        height == std::floor(height)))
    throw InputError(concat("'", path, "': image size ", width, " x ", height, ", expected whole numbers in [1, 65536]"));
  const double need = width * height * bytes_per_pixel;
  std::error_code ec;
  const double have = double(std::filesystem::file_size(path, ec));
  if (ec) throw InputError(concat("'", path, "': cannot tell its size (", ec.message(), "); a regular file is expected"));
  if (need > have) throw InputError(concat("'", path, "': ", width, " x ", height, " pixels need ", need, " bytes, the file has ", have));
}

// Viewer files show the values as they are.
void require_display_values(const std::string& path, const Rti& r) {
  if (!r.srgb_encoded)
    throw InputError(concat("'", path, "': the RTI holds linear values; PTM and .rti files are display-encoded "
                            "(fit with --space display)"));
}

}  // namespace

void write_ptm(const std::string& path, const Rti& r) {
  r.validate();
  if (r.basis != RtiBasis::Ptm) throw InputError(concat("'", path, "': a .ptm file holds a PTM, not ", to_string(r.basis)));
  require_display_values(path, r);
  constexpr double unit = 255;  // PTM coefficients are in 0-255 display units
  std::vector<double> lo, hi;
  term_ranges(r, unit, lo, hi);
  // Each range includes 0 so that every bias is a byte (0-255), which every reader accepts.
  std::vector<double> scale(6);
  std::vector<int> bias(6);
  for (int t = 0; t < 6; ++t) {
    const double a = std::min(lo[std::size_t(t)], 0.0), b = std::max(hi[std::size_t(t)], 0.0);
    scale[std::size_t(t)] = b > a ? (b - a) / 254 : 1.0;
    bias[std::size_t(t)] = std::clamp(int(std::ceil(-a / scale[std::size_t(t)])), 0, 255);
  }
  const int H = r.height, W = r.width;
  write_file_atomically(path, [&](std::ostream& out) {
    out << "PTM_1.2\n" << (r.colour == RtiColour::Lrgb ? "PTM_FORMAT_LRGB" : "PTM_FORMAT_RGB") << "\n";
    out << W << "\n" << H << "\n";
    out.precision(9);
    for (int t = 0; t < 6; ++t) out << scale[std::size_t(t)] << (t < 5 ? " " : "\n");
    for (int t = 0; t < 6; ++t) out << bias[std::size_t(t)] << (t < 5 ? " " : "\n");
    std::vector<std::uint8_t> row(std::size_t(W) * 6);
    for (int k = 0; k < r.planes(); ++k)
      for (int y = H - 1; y >= 0; --y) {  // bottom row first
        for (int x = 0; x < W; ++x)
          for (int t = 0; t < 6; ++t)
            row[std::size_t(x) * 6 + std::size_t(t)] =
                to_byte(unit * r.coefficients(Index(y) * W + x, k * 6 + t) / scale[std::size_t(t)] + bias[std::size_t(t)]);
        out.write(reinterpret_cast<const char*>(row.data()), std::streamsize(row.size()));
      }
    if (r.colour == RtiColour::Lrgb)
      for (int y = H - 1; y >= 0; --y) {
        for (int x = 0; x < W; ++x)
          for (int c = 0; c < 3; ++c) row[std::size_t(x) * 3 + std::size_t(c)] = to_byte(255 * r.pixel_colour(Index(y) * W + x, c));
        out.write(reinterpret_cast<const char*>(row.data()), std::streamsize(W) * 3);
      }
  });
}

Rti read_ptm(const std::string& path) {
  std::ifstream in = open_binary(path);
  HeaderReader header(in, path);
  const std::string version = header.line();
  if (version != "PTM_1.2") header.fail(concat("first line '", version.substr(0, 40), "', expected PTM_1.2"));
  const std::string format = header.line();
  Rti r;
  r.basis = RtiBasis::Ptm;
  if (format == "PTM_FORMAT_LRGB") {
    r.colour = RtiColour::Lrgb;
  } else if (format == "PTM_FORMAT_RGB") {
    r.colour = RtiColour::Rgb;
  } else {
    header.fail(concat("format '", format.substr(0, 40), "' is not read (PTM_FORMAT_LRGB and PTM_FORMAT_RGB are)"));
  }
  // Width and height on one line or two.
  std::vector<double> size = numbers(header.line());
  if (size.size() == 1) {
    const std::vector<double> next = numbers(header.line());
    size.push_back(next.empty() ? -1 : next.front());
  }
  if (size.size() < 2) header.fail("no image size after the format line");
  const std::vector<double> scale = numbers(header.line()), bias = numbers(header.line());
  if (scale.size() != 6 || bias.size() != 6)
    header.fail(concat("expected 6 scales and 6 biases, found ", scale.size(), " and ", bias.size()));
  for (double s : scale)
    if (!std::isfinite(s)) header.fail("a scale is not a finite number");
  check_size(path, size[0], size[1], r.colour == RtiColour::Lrgb ? 9 : 18);
  r.width = int(size[0]);
  r.height = int(size[1]);
  const Index P = r.pixels();
  r.coefficients.resize(P, r.planes() * 6);
  std::vector<std::uint8_t> bytes;
  for (int k = 0; k < r.planes(); ++k) {
    read_bytes(in, bytes, std::size_t(P) * 6, path, "coefficients");
    for (Index i = 0; i < P; ++i) {
      const Index y = r.height - 1 - i / r.width, x = i % r.width;
      for (int t = 0; t < 6; ++t)
        r.coefficients(y * r.width + x, k * 6 + t) = (bytes[std::size_t(i) * 6 + std::size_t(t)] - bias[std::size_t(t)]) * scale[std::size_t(t)] / 255;
    }
  }
  if (r.colour == RtiColour::Lrgb) {
    read_bytes(in, bytes, std::size_t(P) * 3, path, "colours");
    r.pixel_colour.resize(P, 3);
    for (Index i = 0; i < P; ++i) {
      const Index y = r.height - 1 - i / r.width, x = i % r.width;
      for (int c = 0; c < 3; ++c) r.pixel_colour(y * r.width + x, c) = bytes[std::size_t(i) * 3 + std::size_t(c)] / 255.0;
    }
  }
  r.mask.assign(std::size_t(P), 1);
  return r;
}

void write_hsh_rti(const std::string& path, const Rti& r) {
  r.validate();
  if (r.basis != RtiBasis::Hsh) throw InputError(concat("'", path, "': a .rti file holds HSH here, not ", to_string(r.basis)));
  require_display_values(path, r);
  const int T = r.terms(), H = r.height, W = r.width;
  std::vector<double> lo, hi;
  term_ranges(r, 1.0, lo, hi);
  const std::size_t nt = std::size_t(T);
  std::vector<float> scale(nt), bias(nt);
  for (int t = 0; t < T; ++t) {
    bias[std::size_t(t)] = float(lo[std::size_t(t)]);
    scale[std::size_t(t)] = hi[std::size_t(t)] > lo[std::size_t(t)] ? float(hi[std::size_t(t)] - lo[std::size_t(t)]) : 1.0f;
  }
  auto put_float = [](std::ostream& out, float v) {
    std::uint32_t u;
    std::memcpy(&u, &v, 4);
    const unsigned char b[4] = {std::uint8_t(u), std::uint8_t(u >> 8), std::uint8_t(u >> 16), std::uint8_t(u >> 24)};
    out.write(reinterpret_cast<const char*>(b), 4);  // little-endian whatever the host
  };
  write_file_atomically(path, [&](std::ostream& out) {
    out << "#HSH1.2\n3\n" << W << " " << H << " 3\n" << T << " 2 1\n";
    for (float s : scale) put_float(out, s);
    for (float b : bias) put_float(out, b);
    std::vector<std::uint8_t> row(std::size_t(W) * 3 * std::size_t(T));
    for (int y = H - 1; y >= 0; --y) {
      std::size_t i = 0;
      for (int x = 0; x < W; ++x)
        for (int c = 0; c < 3; ++c)
          for (int t = 0; t < T; ++t)
            row[i++] = to_byte((r.coefficients(Index(y) * W + x, c * T + t) - bias[std::size_t(t)]) / scale[std::size_t(t)] * 255);
      out.write(reinterpret_cast<const char*>(row.data()), std::streamsize(row.size()));
    }
  });
}

Rti read_hsh_rti(const std::string& path) {
  std::ifstream in = open_binary(path);
  HeaderReader header(in, path);
  std::string line = header.line();
  while (!line.empty() && line[0] == '#') line = header.line();
  const std::vector<double> type = numbers(line);
  if (type.size() != 1 || type[0] != 3) header.fail(concat("file type '", line.substr(0, 40), "', expected 3 (HSH)"));
  const std::vector<double> size = numbers(header.line()), basis = numbers(header.line());
  if (size.size() != 3 || size[2] != 3) header.fail("expected 'width height 3' (three colour bands)");
  if (basis.size() != 3 || basis[1] != 2 || basis[2] != 1)
    header.fail("expected 'terms 2 1' (hemispherical harmonics, one byte per coefficient)");
  if (basis[0] != 4 && basis[0] != 9 && basis[0] != 16)
    header.fail(concat(basis[0], " terms: expected 4, 9 or 16 (HSH order 2, 3 or 4)"));
  const int T = int(basis[0]);
  check_size(path, size[0], size[1], 3.0 * T);
  Rti r;
  r.basis = RtiBasis::Hsh;
  r.colour = RtiColour::Rgb;
  r.order = int(std::lround(std::sqrt(double(T))));
  r.width = int(size[0]);
  r.height = int(size[1]);
  std::vector<std::uint8_t> bytes;
  read_bytes(in, bytes, std::size_t(8) * std::size_t(T), path, "scales and biases");
  auto get_float = [&](std::size_t at) {
    const std::uint32_t u = std::uint32_t(bytes[at]) | std::uint32_t(bytes[at + 1]) << 8 |
                            std::uint32_t(bytes[at + 2]) << 16 | std::uint32_t(bytes[at + 3]) << 24;
    float v;
    std::memcpy(&v, &u, 4);
    return double(v);
  };
  const std::size_t nt = std::size_t(T);
  std::vector<double> scale(nt), bias(nt);
  for (int t = 0; t < T; ++t) {
    scale[std::size_t(t)] = get_float(std::size_t(t) * 4);
    bias[std::size_t(t)] = get_float(std::size_t(T + t) * 4);
    if (!std::isfinite(scale[std::size_t(t)]) || !std::isfinite(bias[std::size_t(t)]))
      header.fail(concat("scale or bias of term ", t, " is not a finite number"));
  }
  const Index P = r.pixels();
  read_bytes(in, bytes, std::size_t(P) * 3 * std::size_t(T), path, "coefficients");
  r.coefficients.resize(P, 3 * T);
  std::size_t i = 0;
  for (int row = 0; row < r.height; ++row) {
    const Index y = r.height - 1 - row;
    for (int x = 0; x < r.width; ++x)
      for (int c = 0; c < 3; ++c)
        for (int t = 0; t < T; ++t)
          r.coefficients(y * r.width + x, c * T + t) = bytes[i++] / 255.0 * scale[std::size_t(t)] + bias[std::size_t(t)];
  }
  r.mask.assign(std::size_t(P), 1);
  return r;
}

void save_rti(const std::string& path, const Rti& rti) {
  require_display_values(path, rti);
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".ptm" || ext == ".PTM") write_ptm(path, rti);
  else if (ext == ".rti" || ext == ".RTI") write_hsh_rti(path, rti);
  else throw InputError(concat("'", path, "': RTI viewer files are .ptm (PTM 1.2) or .rti (HSH)"));
}

Rti load_rti(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".ptm" || ext == ".PTM") return read_ptm(path);
  if (ext == ".rti" || ext == ".RTI") return read_hsh_rti(path);
  return read_rti(h5::File::open(path));
}

}  // namespace aptk
